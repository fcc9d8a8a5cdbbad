#pragma once
// A small plotter without external libraries: lines, points and text (a built-in 5x7 bitmap font) on a png::Image,
// and line/scatter panels with nice-number axes, rendered to a raster image or to SVG from the same layout.
#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "liwo/tools/png.hpp"

namespace liwo::plot {

using png::Image;
using png::Rgb;

// --- raster primitives -------------------------------------------------------------------------------------
constexpr int kGlyphWidth = 5;
constexpr int kGlyphHeight = 7;
constexpr int kGlyphAdvance = 6;  // one blank column between characters

// The 7 rows of a glyph, bit 4 = leftmost column: printable ASCII letters, digits and common punctuation;
// characters without a glyph return nullptr (drawn as '?').
const uint8_t* glyphRows(char c);
// Rows a glyph is drawn below its cell top: 2 for the descenders g p q y, else 0.
int glyphDrop(char c);
int textWidth(std::string_view s, int scale = 1);
// Text with its top-left corner at (x, y); each font pixel becomes scale x scale image pixels.
void drawText(Image& img, int x, int y, std::string_view s, Rgb color, int scale = 1);
// Text rotated 90 degrees counter-clockwise (reading bottom to top), its bottom-left corner at (x, y).
void drawTextUp(Image& img, int x, int y, std::string_view s, Rgb color, int scale = 1);

void fillRect(Image& img, int x, int y, int w, int h, Rgb color);
// A straight line of the given width, clipped to the image; non-finite end points draw nothing.
void drawLine(Image& img, double x0, double y0, double x1, double y1, Rgb color, int width = 1);

// Liang-Barsky: clips the segment to [xmin, xmax] x [ymin, ymax] in place; false when nothing is left.
bool clipSegment(double& x0, double& y0, double& x1, double& y1, double xmin, double ymin, double xmax,
                 double ymax);

// --- axes ----------------------------------------------------------------------------------------------------
// Ticks at multiples of a 1/2/5 x 10^k step inside [lo, hi], at most max_ticks of them (at least two for
// lo < hi). A degenerate range is widened around its value first.
std::vector<double> niceTicks(double lo, double hi, int max_ticks = 7);
// A tick value with as many decimals as the step needs ("0.25", "-100", "0").
std::string formatTick(double value, double step);

// --- panels --------------------------------------------------------------------------------------------------
struct Series {
  std::string label;
  std::vector<Eigen::Vector2d> xy;
  Rgb color{0, 0, 0};
  bool points = false;  // markers instead of a polyline
  int width = 1;
};

struct Panel {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  bool equal_aspect = false;  // same metres per pixel on both axes (top views)
};

// Where a panel's plot area lies in pixels, its data ranges and ticks.
struct Frame {
  int left = 0, top = 0, width = 1, height = 1;  // the plot area (inside the axes)
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  std::vector<double> x_ticks, y_ticks;
  double px(double x) const { return left + (x - x_min) / (x_max - x_min) * width; }
  double py(double y) const { return top + height - (y - y_min) / (y_max - y_min) * height; }
};
// The layout of a panel drawn into the w x h box at (x, y), margins for labels included.
Frame layout(const Panel& panel, int x, int y, int w, int h);

void render(Image& img, const Panel& panel, int x, int y, int w, int h);
// Panels stacked top to bottom, panel i with height heights[i].
Image renderStack(const std::vector<Panel>& panels, int width, const std::vector<int>& heights);
// The same figure as SVG text (vector lines, monospace text).
std::string renderSvg(const std::vector<Panel>& panels, int width, const std::vector<int>& heights);

// Writes the figure as PNG, or as SVG when the path ends in ".svg". Throws std::runtime_error on write failure.
void writeFigure(const std::filesystem::path& path, const std::vector<Panel>& panels, int width,
                 const std::vector<int>& heights);

}  // namespace liwo::plot
