// The raster plotter: font, primitives, nice ticks, panel layout, PNG and SVG figures.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "liwo/tools/plot.hpp"

namespace liwo::plot {
namespace {

int countColor(const Image& img, Rgb c, int x0 = 0, int y0 = 0, int x1 = -1, int y1 = -1) {
  if (x1 < 0) x1 = img.width;
  if (y1 < 0) y1 = img.height;
  int n = 0;
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) n += img.at(x, y) == c;
  return n;
}

TEST(Font, GlyphsExistAndAreDistinct) {
  std::set<std::string> seen;
  for (char c : std::string("0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz.-+:/%()=_&\"")) {
    const uint8_t* g = glyphRows(c);
    ASSERT_NE(g, nullptr) << c;
    const std::string rows(reinterpret_cast<const char*>(g), kGlyphHeight);
    for (int r = 0; r < kGlyphHeight; ++r) EXPECT_LT(g[r], 32) << c;  // 5 columns only
    EXPECT_TRUE(seen.insert(rows).second) << "duplicate glyph " << c;
  }
  EXPECT_NE(glyphRows('m'), glyphRows('M'));
  EXPECT_EQ(glyphRows('\x01'), nullptr);
  EXPECT_EQ(textWidth("", 2), 0);
  EXPECT_EQ(textWidth("AB", 1), 11);
  EXPECT_EQ(textWidth("AB", 2), 22);
}

TEST(Font, DrawTextSetsExactlyTheGlyphPixels) {
  const Rgb red{255, 0, 0};
  for (int scale : {1, 3}) {
    Image img(40, 40);
    drawText(img, 5, 5, "8", red, scale);
    int bits = 0;
    for (int r = 0; r < kGlyphHeight; ++r) bits += std::popcount(static_cast<unsigned>(glyphRows('8')[r]));
    EXPECT_EQ(countColor(img, red), bits * scale * scale);
    EXPECT_EQ(countColor(img, red, 0, 0, 5, 40), 0);  // nothing left of the origin
    // Top-left pixel of '8' is blank (row 0 = 01110), the next one is set.
    EXPECT_NE(img.at(5, 5), red);
    EXPECT_EQ(img.at(5 + scale, 5), red);
  }
  Image up(40, 40);
  drawTextUp(up, 5, 30, "1", red);
  int bits = 0;
  for (int r = 0; r < kGlyphHeight; ++r) bits += std::popcount(static_cast<unsigned>(glyphRows('1')[r]));
  EXPECT_EQ(countColor(up, red), bits);
  EXPECT_EQ(countColor(up, red, 0, 31, 40, 40), 0);  // rotated text lies above its baseline point
}

TEST(Primitives, LinesAreDrawnAndClipped) {
  const Rgb blue{0, 0, 255};
  Image img(50, 20);
  drawLine(img, 2, 10, 40, 10, blue);
  EXPECT_EQ(countColor(img, blue), 39);
  EXPECT_EQ(img.at(2, 10), blue);
  EXPECT_EQ(img.at(40, 10), blue);
  Image d(20, 20);
  drawLine(d, 0, 0, 19, 19, blue, 3);
  EXPECT_EQ(d.at(10, 10), blue);
  EXPECT_EQ(d.at(11, 10), blue);
  EXPECT_NE(d.at(19, 0), blue);
  Image far(20, 20);
  drawLine(far, -1e12, -5e11, 1e12, 5e11, blue);  // huge coordinates: clipped first, so this is quick
  EXPECT_GT(countColor(far, blue), 0);
  drawLine(far, NAN, 0, 5, 5, blue);
  Image none(20, 20);
  drawLine(none, 100, 100, 200, 300, blue);
  EXPECT_EQ(countColor(none, blue), 0);
  double x0 = -10, y0 = 5, x1 = 30, y1 = 5;
  ASSERT_TRUE(clipSegment(x0, y0, x1, y1, 0, 0, 20, 10));
  EXPECT_DOUBLE_EQ(x0, 0);
  EXPECT_DOUBLE_EQ(x1, 20);
  x0 = -10, y0 = 20, x1 = 30, y1 = 20;
  EXPECT_FALSE(clipSegment(x0, y0, x1, y1, 0, 0, 20, 10));
  Image r(10, 10);
  fillRect(r, -5, -5, 8, 8, blue);
  EXPECT_EQ(countColor(r, blue), 9);
}

TEST(Axes, NiceTicks) {
  EXPECT_EQ(niceTicks(0, 10, 7), (std::vector<double>{0, 2, 4, 6, 8, 10}));
  EXPECT_EQ(niceTicks(-3, 7.5, 3), (std::vector<double>{0, 5}));
  const auto t = niceTicks(-0.31, 0.72, 6);
  ASSERT_GE(t.size(), 2u);
  EXPECT_LE(t.size(), 6u);
  EXPECT_GE(t.front(), -0.31);
  EXPECT_LE(t.back(), 0.72);
  EXPECT_NEAR(t[1] - t[0], 0.2, 1e-12);  // -0.2 .. 0.6: five ticks, the densest 1/2/5 step within six
  for (double lo : {1e6, -42.0, 0.0}) {  // degenerate ranges still give two or more ticks
    const auto d = niceTicks(lo, lo, 5);
    EXPECT_GE(d.size(), 2u) << lo;
    EXPECT_LE(d.size(), 5u) << lo;
  }
  EXPECT_EQ(formatTick(0.25, 0.05), "0.25");
  EXPECT_EQ(formatTick(-100, 50), "-100");
  EXPECT_EQ(formatTick(-1e-17, 0.1), "0.0");
  EXPECT_EQ(formatTick(3, 0.5), "3.0");
}

Panel samplePanel(bool equal_aspect) {
  Panel p;
  p.title = "Top view";
  p.x_label = "x [m]";
  p.y_label = "y [m]";
  p.equal_aspect = equal_aspect;
  Series s;
  s.label = "estimate";
  s.color = {0, 90, 200};
  for (int i = 0; i <= 100; ++i) s.xy.emplace_back(i, 0.1 * i);  // 100 m by 10 m
  p.series.push_back(s);
  return p;
}

TEST(Panel, EqualAspectGivesTheSameScaleOnBothAxes) {
  const Frame f = layout(samplePanel(true), 0, 0, 800, 600);
  EXPECT_NEAR((f.x_max - f.x_min) / f.width, (f.y_max - f.y_min) / f.height, 1e-12);
  EXPECT_LE(f.x_min, 0.0);
  EXPECT_GE(f.x_max, 100.0);
  const Frame g = layout(samplePanel(false), 0, 0, 800, 600);
  EXPECT_LT(g.y_max - g.y_min, 12.0);  // free aspect: y zoomed to the data
  EXPECT_GE(g.x_ticks.size(), 2u);
  EXPECT_NEAR(g.px(g.x_min), g.left, 1e-9);
  EXPECT_NEAR(g.py(g.y_min), g.top + g.height, 1e-9);
}

TEST(Panel, DataIsDrawnOnlyInsideThePlotArea) {
  Panel p = samplePanel(false);
  p.series[0].xy.emplace_back(NAN, 1.0);  // a break in the line
  p.series[0].xy.emplace_back(50.0, 5.0);
  Series pts;
  pts.points = true;
  pts.color = {200, 0, 0};
  pts.xy = {{50.0, 5.0}, {0.0, 10.0}};
  p.series.push_back(pts);
  Image img(800, 600);
  render(img, p, 0, 0, 800, 600);
  const Frame f = layout(p, 0, 0, 800, 600);
  const int inside = countColor(img, {0, 90, 200}, f.left, f.top, f.left + f.width + 1, f.top + f.height + 1);
  EXPECT_GT(inside, 500);
  EXPECT_EQ(countColor(img, {0, 90, 200}), inside);
  EXPECT_GT(countColor(img, {200, 0, 0}), 0);
  // Nothing of the series colour below the x axis (the legend sits inside the plot area).
  EXPECT_EQ(countColor(img, {0, 90, 200}, 0, f.top + f.height + 2, 800, 600), 0);
  EXPECT_EQ(countColor(img, {0, 90, 200}, 0, 0, f.left, 600), 0);
}

TEST(Figure, PngAndSvgFiles) {
  const auto dir = std::filesystem::temp_directory_path();
  Panel p = samplePanel(true);
  p.title = "a < b & \"c\"";
  const std::vector<Panel> panels = {p, samplePanel(false)};
  writeFigure(dir / "liwo_plot_test.png", panels, 640, {480, 240});
  writeFigure(dir / "liwo_plot_test.svg", panels, 640, {480, 240});
  std::ifstream png(dir / "liwo_plot_test.png", std::ios::binary);
  char sig[8] = {};
  png.read(sig, 8);
  EXPECT_EQ(std::string(sig + 1, 3), "PNG");
  EXPECT_EQ(renderStack(panels, 640, {480, 240}).height, 720);
  std::ifstream svg_in(dir / "liwo_plot_test.svg");
  const std::string svg((std::istreambuf_iterator<char>(svg_in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("a &lt; b &amp; &quot;c&quot;"), std::string::npos);
  EXPECT_NE(svg.find("<polyline"), std::string::npos);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_THROW(renderStack(panels, 640, {480}), std::invalid_argument);
}

}  // namespace
}  // namespace liwo::plot
