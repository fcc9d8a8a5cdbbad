#include "liwo/tools/plot.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <utility>

namespace liwo::plot {

namespace {

struct Glyph {
  char c;
  uint8_t rows[kGlyphHeight];
};

// Our own 5x7 font; rows top to bottom, bit 4 = leftmost pixel. Sorted by character for binary search. The
// letters g p q y are drawn glyphDrop() rows lower so that their tails hang below the baseline.
constexpr Glyph kFont[] = {
    {' ', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}},  {'!', {0x04, 0x04, 0x04, 0x04, 0x04, 0x00, 0x04}},
    {'"', {0x0A, 0x0A, 0x0A, 0x00, 0x00, 0x00, 0x00}},  {'#', {0x0A, 0x0A, 0x1F, 0x0A, 0x1F, 0x0A, 0x0A}},
    {'%', {0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03}},  {'&', {0x0C, 0x12, 0x14, 0x08, 0x15, 0x12, 0x0D}},
    {'\'', {0x04, 0x04, 0x08, 0x00, 0x00, 0x00, 0x00}}, {'(', {0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02}},
    {')', {0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08}},  {'*', {0x00, 0x04, 0x15, 0x0E, 0x15, 0x04, 0x00}},
    {'+', {0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00}},  {',', {0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08}},
    {'-', {0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00}},  {'.', {0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C}},
    {'/', {0x01, 0x01, 0x02, 0x04, 0x08, 0x10, 0x10}},  {'0', {0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E}},
    {'1', {0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E}},  {'2', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F}},
    {'3', {0x1E, 0x01, 0x01, 0x0E, 0x01, 0x01, 0x1E}},  {'4', {0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02}},
    {'5', {0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E}},  {'6', {0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E}},
    {'7', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08}},  {'8', {0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E}},
    {'9', {0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C}},  {':', {0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00}},
    {'<', {0x02, 0x04, 0x08, 0x10, 0x08, 0x04, 0x02}},  {'=', {0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00}},
    {'>', {0x08, 0x04, 0x02, 0x01, 0x02, 0x04, 0x08}},  {'?', {0x0E, 0x11, 0x01, 0x02, 0x04, 0x00, 0x04}},
    {'A', {0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},  {'B', {0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E}},
    {'C', {0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E}},  {'D', {0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C}},
    {'E', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F}},  {'F', {0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10}},
    {'G', {0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F}},  {'H', {0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11}},
    {'I', {0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},  {'J', {0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C}},
    {'K', {0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11}},  {'L', {0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F}},
    {'M', {0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11}},  {'N', {0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11}},
    {'O', {0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},  {'P', {0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10}},
    {'Q', {0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D}},  {'R', {0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11}},
    {'S', {0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E}},  {'T', {0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04}},
    {'U', {0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E}},  {'V', {0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04}},
    {'W', {0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A}},  {'X', {0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11}},
    {'Y', {0x11, 0x11, 0x0A, 0x04, 0x04, 0x04, 0x04}},  {'Z', {0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F}},
    {'[', {0x0E, 0x08, 0x08, 0x08, 0x08, 0x08, 0x0E}},  {']', {0x0E, 0x02, 0x02, 0x02, 0x02, 0x02, 0x0E}},
    {'_', {0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F}},  {'a', {0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F}},
    {'b', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x1E}},  {'c', {0x00, 0x00, 0x0E, 0x10, 0x10, 0x11, 0x0E}},
    {'d', {0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F}},  {'e', {0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E}},
    {'f', {0x06, 0x09, 0x08, 0x1C, 0x08, 0x08, 0x08}},  {'g', {0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x0E}},
    {'h', {0x10, 0x10, 0x16, 0x19, 0x11, 0x11, 0x11}},  {'i', {0x04, 0x00, 0x0C, 0x04, 0x04, 0x04, 0x0E}},
    {'j', {0x02, 0x00, 0x06, 0x02, 0x02, 0x12, 0x0C}},  {'k', {0x10, 0x10, 0x12, 0x14, 0x18, 0x14, 0x12}},
    {'l', {0x0C, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E}},  {'m', {0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11}},
    {'n', {0x00, 0x00, 0x16, 0x19, 0x11, 0x11, 0x11}},  {'o', {0x00, 0x00, 0x0E, 0x11, 0x11, 0x11, 0x0E}},
    {'p', {0x1E, 0x11, 0x11, 0x11, 0x1E, 0x10, 0x10}},  {'q', {0x0F, 0x11, 0x11, 0x11, 0x0F, 0x01, 0x01}},
    {'r', {0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10}},  {'s', {0x00, 0x00, 0x0F, 0x10, 0x0E, 0x01, 0x1E}},
    {'t', {0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06}},  {'u', {0x00, 0x00, 0x11, 0x11, 0x11, 0x13, 0x0D}},
    {'v', {0x00, 0x00, 0x11, 0x11, 0x11, 0x0A, 0x04}},  {'w', {0x00, 0x00, 0x11, 0x11, 0x15, 0x15, 0x0A}},
    {'x', {0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11}},  {'y', {0x11, 0x11, 0x11, 0x13, 0x0D, 0x01, 0x0E}},
    {'z', {0x00, 0x00, 0x1F, 0x02, 0x04, 0x08, 0x1F}},
};

constexpr int kTextScale = 2;  // 14-pixel-high text: readable at 100 % zoom
const Rgb kAxis{60, 60, 60};
const Rgb kGrid{225, 225, 225};
const Rgb kText{20, 20, 20};

std::pair<double, double> widen(double lo, double hi) {
  if (!(hi > lo)) {
    const double d = std::max(1e-9, std::abs(lo) * 1e-3);
    return {lo - d, hi + d};
  }
  return {lo, hi};
}

int maxLabelWidth(const std::vector<double>& ticks) {
  int w = 0;
  const double step = ticks.size() >= 2 ? ticks[1] - ticks[0] : 1.0;
  for (double t : ticks) w = std::max(w, textWidth(formatTick(t, step), kTextScale));
  return w;
}

std::string xmlEscape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string svgColor(Rgb c) {
  return fmt::format("#{:02x}{:02x}{:02x}", c.r, c.g, c.b);
}

}  // namespace

const uint8_t* glyphRows(char c) {
  const auto* end = std::end(kFont);
  const auto* it = std::lower_bound(std::begin(kFont), end, c, [](const Glyph& g, char k) { return g.c < k; });
  return (it != end && it->c == c) ? it->rows : nullptr;
}

int glyphDrop(char c) {
  return (c == 'g' || c == 'p' || c == 'q' || c == 'y') ? 2 : 0;
}

int textWidth(std::string_view s, int scale) {
  return s.empty() ? 0 : (static_cast<int>(s.size()) * kGlyphAdvance - 1) * scale;
}

void drawText(Image& img, int x, int y, std::string_view s, Rgb color, int scale) {
  for (char ch : s) {
    const uint8_t* rows = glyphRows(ch);
    if (rows == nullptr) rows = glyphRows('?');
    for (int r = 0; r < kGlyphHeight; ++r)
      for (int col = 0; col < kGlyphWidth; ++col)
        if (rows[r] & (1u << (kGlyphWidth - 1 - col)))
          fillRect(img, x + col * scale, y + (r + glyphDrop(ch)) * scale, scale, scale, color);
    x += kGlyphAdvance * scale;
  }
}

void drawTextUp(Image& img, int x, int y, std::string_view s, Rgb color, int scale) {
  for (char ch : s) {
    const uint8_t* rows = glyphRows(ch);
    if (rows == nullptr) rows = glyphRows('?');
    // Font pixel (col, row) of the upright glyph goes to (x + row, y - col) after a quarter turn left.
    for (int r = 0; r < kGlyphHeight; ++r)
      for (int col = 0; col < kGlyphWidth; ++col)
        if (rows[r] & (1u << (kGlyphWidth - 1 - col)))
          fillRect(img, x + (r + glyphDrop(ch)) * scale, y - (col + 1) * scale, scale, scale, color);
    y -= kGlyphAdvance * scale;
  }
}

void fillRect(Image& img, int x, int y, int w, int h, Rgb color) {
  const int x0 = std::max(0, x), y0 = std::max(0, y);
  const int x1 = std::min(img.width, x + w), y1 = std::min(img.height, y + h);
  for (int yy = y0; yy < y1; ++yy)
    for (int xx = x0; xx < x1; ++xx) img.set(xx, yy, color);
}

bool clipSegment(double& x0, double& y0, double& x1, double& y1, double xmin, double ymin, double xmax,
                 double ymax) {
  const double dx = x1 - x0, dy = y1 - y0;
  double t0 = 0.0, t1 = 1.0;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {x0 - xmin, xmax - x0, y0 - ymin, ymax - y0};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0.0) return false;  // parallel to this edge and outside it
      continue;
    }
    const double r = q[i] / p[i];
    if (p[i] < 0.0)
      t0 = std::max(t0, r);
    else
      t1 = std::min(t1, r);
    if (t0 > t1) return false;
  }
  const double nx0 = x0 + t0 * dx, ny0 = y0 + t0 * dy;
  x1 = x0 + t1 * dx;
  y1 = y0 + t1 * dy;
  x0 = nx0;
  y0 = ny0;
  return true;
}

void drawLine(Image& img, double x0, double y0, double x1, double y1, Rgb color, int width) {
  if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) || !std::isfinite(y1)) return;
  const double m = width + 1.0;
  if (!clipSegment(x0, y0, x1, y1, -m, -m, img.width + m, img.height + m)) return;
  const int steps = static_cast<int>(std::ceil(std::max(std::abs(x1 - x0), std::abs(y1 - y0)))) + 1;
  const int half = (width - 1) / 2;
  for (int i = 0; i <= steps; ++i) {
    const double a = static_cast<double>(i) / steps;
    const int x = static_cast<int>(std::lround(x0 + a * (x1 - x0)));
    const int y = static_cast<int>(std::lround(y0 + a * (y1 - y0)));
    fillRect(img, x - half, y - half, width, width, color);
  }
}

std::vector<double> niceTicks(double lo, double hi, int max_ticks) {
  std::tie(lo, hi) = widen(lo, hi);
  max_ticks = std::max(2, max_ticks);
  auto ticksFor = [&](double step) {
    std::vector<double> t;
    const double first = std::ceil(lo / step - 1e-9) * step;
    for (int k = 0; t.size() < 1000; ++k) {
      const double v = first + k * step;
      if (v > hi + 1e-9 * step) break;
      t.push_back(std::abs(v) < 1e-9 * step ? 0.0 : v);
    }
    return t;
  };
  // Walk the 1-2-5 steps upwards from one below span/max_ticks; keep the first that gives few enough ticks.
  const double span = hi - lo;
  double p = std::pow(10.0, std::floor(std::log10(span / max_ticks)));
  std::vector<double> prev;
  for (int i = 0; i < 12; ++i) {
    const double step = p * (i % 3 == 0 ? 1.0 : i % 3 == 1 ? 2.0 : 5.0) * std::pow(10.0, i / 3);
    std::vector<double> t = ticksFor(step);
    if (static_cast<int>(t.size()) <= max_ticks) return t.size() >= 2 || prev.empty() ? t : prev;
    prev = std::move(t);
  }
  return prev;
}

std::string formatTick(double value, double step) {
  int decimals = 0;
  if (step > 0.0 && std::isfinite(step))
    decimals = std::clamp(static_cast<int>(std::ceil(-std::log10(step) - 1e-9)), 0, 9);
  if (std::abs(value) < 0.5 * std::pow(10.0, -decimals)) value = 0.0;  // no "-0"
  return fmt::format("{:.{}f}", value, decimals);
}

Frame layout(const Panel& panel, int x, int y, int w, int h) {
  double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY;
  for (const auto& s : panel.series)
    for (const auto& p : s.xy) {
      if (!p.allFinite()) continue;
      xmin = std::min(xmin, p.x());
      xmax = std::max(xmax, p.x());
      ymin = std::min(ymin, p.y());
      ymax = std::max(ymax, p.y());
    }
  if (!(xmax >= xmin)) xmin = 0, xmax = 1;
  if (!(ymax >= ymin)) ymin = 0, ymax = 1;
  std::tie(xmin, xmax) = widen(xmin, xmax);
  std::tie(ymin, ymax) = widen(ymin, ymax);
  const double padx = 0.04 * (xmax - xmin), pady = 0.04 * (ymax - ymin);
  xmin -= padx, xmax += padx, ymin -= pady, ymax += pady;

  const int line_h = kGlyphHeight * kTextScale;
  Frame f;
  const int top_margin = panel.title.empty() ? 10 : line_h + 16;
  const int bottom_margin = line_h + 14 + (panel.x_label.empty() ? 0 : line_h + 8);
  const int y_label_w = panel.y_label.empty() ? 0 : line_h + 10;
  f.top = y + top_margin;
  f.height = std::max(1, h - top_margin - bottom_margin);
  f.x_min = xmin, f.x_max = xmax, f.y_min = ymin, f.y_max = ymax;
  for (int iter = 0; iter < 3; ++iter) {  // margins depend on tick labels, which depend on the aspect fix
    f.y_ticks = niceTicks(f.y_min, f.y_max, std::max(2, f.height / 60));
    const int left_margin = 10 + y_label_w + maxLabelWidth(f.y_ticks) + 8;
    f.left = x + left_margin;
    f.width = std::max(1, w - left_margin - 20);
    if (panel.equal_aspect) {
      const double upp = std::max((xmax - xmin) / f.width, (ymax - ymin) / f.height);  // units per pixel
      const double cx = 0.5 * (xmin + xmax), cy = 0.5 * (ymin + ymax);
      f.x_min = cx - 0.5 * upp * f.width, f.x_max = cx + 0.5 * upp * f.width;
      f.y_min = cy - 0.5 * upp * f.height, f.y_max = cy + 0.5 * upp * f.height;
    }
  }
  f.y_ticks = niceTicks(f.y_min, f.y_max, std::max(2, f.height / 60));
  f.x_ticks = niceTicks(f.x_min, f.x_max, std::max(2, f.width / 110));
  return f;
}

void render(Image& img, const Panel& panel, int x, int y, int w, int h) {
  const Frame f = layout(panel, x, y, w, h);
  const int line_h = kGlyphHeight * kTextScale;
  const int right = f.left + f.width, bottom = f.top + f.height;
  const double xstep = f.x_ticks.size() >= 2 ? f.x_ticks[1] - f.x_ticks[0] : 1.0;
  const double ystep = f.y_ticks.size() >= 2 ? f.y_ticks[1] - f.y_ticks[0] : 1.0;
  for (double t : f.x_ticks) {  // grid and tick labels
    const int px = static_cast<int>(std::lround(f.px(t)));
    drawLine(img, px, f.top, px, bottom, kGrid);
    drawLine(img, px, bottom, px, bottom + 5, kAxis);
    const std::string s = formatTick(t, xstep);
    drawText(img, px - textWidth(s, kTextScale) / 2, bottom + 8, s, kText, kTextScale);
  }
  for (double t : f.y_ticks) {
    const int py = static_cast<int>(std::lround(f.py(t)));
    drawLine(img, f.left, py, right, py, kGrid);
    drawLine(img, f.left - 5, py, f.left, py, kAxis);
    const std::string s = formatTick(t, ystep);
    drawText(img, f.left - 8 - textWidth(s, kTextScale), py - line_h / 2, s, kText, kTextScale);
  }
  for (const auto& s : panel.series) {  // data, clipped to the plot area
    for (std::size_t i = 0; i < s.xy.size(); ++i) {
      const Eigen::Vector2d& p = s.xy[i];
      if (!p.allFinite()) continue;
      if (s.points) {
        const double px = f.px(p.x()), py = f.py(p.y());
        if (px >= f.left && px <= right && py >= f.top && py <= bottom) {
          const int r = s.width + 2;
          fillRect(img, static_cast<int>(px) - r / 2, static_cast<int>(py) - r / 2, r, r, s.color);
        }
        continue;
      }
      if (i == 0 || !s.xy[i - 1].allFinite()) continue;
      double x0 = f.px(s.xy[i - 1].x()), y0 = f.py(s.xy[i - 1].y()), x1 = f.px(p.x()), y1 = f.py(p.y());
      if (clipSegment(x0, y0, x1, y1, f.left, f.top, right, bottom))
        drawLine(img, x0, y0, x1, y1, s.color, s.width);
    }
  }
  drawLine(img, f.left, f.top, right, f.top, kAxis);  // frame, title, axis labels, legend
  drawLine(img, f.left, bottom, right, bottom, kAxis);
  drawLine(img, f.left, f.top, f.left, bottom, kAxis);
  drawLine(img, right, f.top, right, bottom, kAxis);
  if (!panel.title.empty())
    drawText(img, f.left + (f.width - textWidth(panel.title, kTextScale)) / 2, y + 8, panel.title, kText,
             kTextScale);
  if (!panel.x_label.empty())
    drawText(img, f.left + (f.width - textWidth(panel.x_label, kTextScale)) / 2, bottom + line_h + 16,
             panel.x_label, kText, kTextScale);
  if (!panel.y_label.empty())
    drawTextUp(img, x + 10, f.top + (f.height + textWidth(panel.y_label, kTextScale)) / 2, panel.y_label, kText,
               kTextScale);
  int legend_w = 0, n_labels = 0;
  for (const auto& s : panel.series) {
    if (s.label.empty()) continue;
    legend_w = std::max(legend_w, textWidth(s.label, kTextScale));
    ++n_labels;
  }
  if (n_labels == 0) return;
  fillRect(img, f.left + 6, f.top + 4, legend_w + 44, n_labels * (line_h + 6) + 6, Rgb{255, 255, 255});
  int ly = f.top + 8;
  for (const auto& s : panel.series) {
    if (s.label.empty()) continue;
    drawLine(img, f.left + 12, ly + line_h / 2, f.left + 32, ly + line_h / 2, s.color, std::max(2, s.width));
    drawText(img, f.left + 38, ly, s.label, kText, kTextScale);
    ly += line_h + 6;
  }
}

namespace {
int totalHeight(const std::vector<Panel>& panels, const std::vector<int>& heights) {
  if (panels.size() != heights.size() || panels.empty()) throw std::invalid_argument("plot: bad figure layout");
  int total = 0;
  for (int h : heights) {
    if (h <= 0) throw std::invalid_argument("plot: panel height must be positive");
    total += h;
  }
  return total;
}
}  // namespace

Image renderStack(const std::vector<Panel>& panels, int width, const std::vector<int>& heights) {
  Image img(width, totalHeight(panels, heights));
  int y = 0;
  for (std::size_t i = 0; i < panels.size(); ++i) {
    render(img, panels[i], 0, y, width, heights[i]);
    y += heights[i];
  }
  return img;
}

std::string renderSvg(const std::vector<Panel>& panels, int width, const std::vector<int>& heights) {
  const int total = totalHeight(panels, heights);
  const int fs = kGlyphHeight * kTextScale;
  std::string o = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{0}\" height=\"{1}\" viewBox=\"0 0 {0} {1}\">\n"
      "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      width, total);
  const std::string text_attr =
      fmt::format("font-family=\"monospace\" font-size=\"{}\" fill=\"{}\"", fs, svgColor(kText));
  int y = 0;
  for (std::size_t k = 0; k < panels.size(); ++k) {
    const Panel& panel = panels[k];
    const Frame f = layout(panel, 0, y, width, heights[k]);
    const int right = f.left + f.width, bottom = f.top + f.height;
    o += fmt::format("<clipPath id=\"c{}\"><rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/></clipPath>\n", k,
                     f.left, f.top, f.width, f.height);
    const double xstep = f.x_ticks.size() >= 2 ? f.x_ticks[1] - f.x_ticks[0] : 1.0;
    const double ystep = f.y_ticks.size() >= 2 ? f.y_ticks[1] - f.y_ticks[0] : 1.0;
    for (double t : f.x_ticks)
      o += fmt::format(
          "<line x1=\"{0:.1f}\" y1=\"{1}\" x2=\"{0:.1f}\" y2=\"{2}\" stroke=\"{3}\"/>"
          "<text x=\"{0:.1f}\" y=\"{4}\" text-anchor=\"middle\" {5}>{6}</text>\n",
          f.px(t), f.top, bottom, svgColor(kGrid), bottom + 8 + fs, text_attr, formatTick(t, xstep));
    for (double t : f.y_ticks)
      o += fmt::format(
          "<line x1=\"{0}\" y1=\"{1:.1f}\" x2=\"{2}\" y2=\"{1:.1f}\" stroke=\"{3}\"/>"
          "<text x=\"{4}\" y=\"{5:.1f}\" text-anchor=\"end\" {6}>{7}</text>\n",
          f.left, f.py(t), right, svgColor(kGrid), f.left - 8, f.py(t) + fs / 2.0 - 2, text_attr,
          formatTick(t, ystep));
    for (const auto& s : panel.series) {
      if (s.points) {
        o += fmt::format("<g fill=\"{}\" clip-path=\"url(#c{})\">", svgColor(s.color), k);
        for (const auto& p : s.xy)
          if (p.allFinite())
            o += fmt::format("<circle cx=\"{:.2f}\" cy=\"{:.2f}\" r=\"{}\"/>", f.px(p.x()), f.py(p.y()),
                             s.width + 1);
        o += "</g>\n";
        continue;
      }
      std::string pts;
      auto flush = [&] {  // a non-finite point breaks the polyline, as in the raster renderer
        if (!pts.empty())
          o += fmt::format(
              "<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"{}\" clip-path=\"url(#c{})\" "
              "points=\"{}\"/>\n",
              svgColor(s.color), s.width, k, pts);
        pts.clear();
      };
      for (const auto& p : s.xy) {
        if (!p.allFinite()) {
          flush();
          continue;
        }
        pts += fmt::format("{:.2f},{:.2f} ", f.px(p.x()), f.py(p.y()));
      }
      flush();
    }
    o += fmt::format("<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"{}\"/>\n", f.left,
                     f.top, f.width, f.height, svgColor(kAxis));
    if (!panel.title.empty())
      o += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" {}>{}</text>\n", f.left + f.width / 2,
                       y + 8 + fs, text_attr, xmlEscape(panel.title));
    if (!panel.x_label.empty())
      o += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\" {}>{}</text>\n", f.left + f.width / 2,
                       bottom + 2 * fs + 16, text_attr, xmlEscape(panel.x_label));
    if (!panel.y_label.empty())
      o += fmt::format("<text transform=\"translate({},{}) rotate(-90)\" text-anchor=\"middle\" {}>{}</text>\n",
                       10 + fs, f.top + f.height / 2, text_attr, xmlEscape(panel.y_label));
    int ly = f.top + 8;
    for (const auto& s : panel.series) {
      if (s.label.empty()) continue;
      o += fmt::format(
          "<line x1=\"{0}\" y1=\"{1}\" x2=\"{2}\" y2=\"{1}\" stroke=\"{3}\" stroke-width=\"2\"/>"
          "<text x=\"{4}\" y=\"{5}\" {6}>{7}</text>\n",
          f.left + 12, ly + fs / 2, f.left + 32, svgColor(s.color), f.left + 38, ly + fs - 2, text_attr,
          xmlEscape(s.label));
      ly += fs + 6;
    }
    y += heights[k];
  }
  o += "</svg>\n";
  return o;
}

void writeFigure(const std::filesystem::path& path, const std::vector<Panel>& panels, int width,
                 const std::vector<int>& heights) {
  if (path.extension() == ".svg") {
    const std::string svg = renderSvg(panels, width, heights);
    std::ofstream f(path, std::ios::binary);
    if (!f) throw std::runtime_error(path.string() + ": cannot open for writing");
    f << svg;
    f.close();
    if (!f) throw std::runtime_error(path.string() + ": write failed");
    return;
  }
  png::write(path, renderStack(panels, width, heights));
}

}  // namespace liwo::plot
