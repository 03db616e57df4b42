// Line-plot rendering into an RGB raster: frame, grid, ticks, bitmap-font labels, clipped thick polylines, legend.
#include "eval/plot.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "io/canvas.h"
#include "io/font5x7.h"

namespace pixood::eval {

namespace {

constexpr std::array<Rgb, 10> kPalette = {{{31, 119, 180},
                                           {255, 127, 14},
                                           {44, 160, 44},
                                           {214, 39, 40},
                                           {148, 103, 189},
                                           {140, 86, 75},
                                           {227, 119, 194},
                                           {127, 127, 127},
                                           {188, 189, 34},
                                           {23, 190, 207}}};
constexpr Rgb kBlack = {0, 0, 0}, kGrid = {225, 225, 225}, kMarker = {150, 150, 150}, kBorder = {170, 170, 170};

std::string tick_label(double v, double step) {
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  return fmt::format("{:.{}f}", v, std::max(decimals, 0));
}

}  // namespace

std::array<uint8_t, 3> series_color(size_t i) { return kPalette[i % kPalette.size()]; }

void decimate(std::vector<double>& x, std::vector<double>& y, size_t max_points) {
  PIXOOD_CHECK(x.size() == y.size(), "decimate: {} x values, {} y values", x.size(), y.size());
  if (x.size() <= 2 || max_points == 0) return;
  const double step = 1.0 / static_cast<double>(max_points);
  size_t kept = 1;
  for (size_t i = 1; i + 1 < x.size(); ++i) {
    if (std::abs(x[i] - x[kept - 1]) >= step || std::abs(y[i] - y[kept - 1]) >= step) {
      x[kept] = x[i];
      y[kept] = y[i];
      ++kept;
    }
  }
  x[kept] = x.back();
  y[kept] = y.back();
  x.resize(kept + 1);
  y.resize(kept + 1);
}

RawImage render_plot(const PlotOptions& o, std::span<const PlotSeries> series) {
  PIXOOD_CHECK(o.width >= 200 && o.height >= 150 && o.width <= 8192 && o.height <= 8192,
               "plot: size {}x{} (200x150 to 8192x8192)", o.width, o.height);
  PIXOOD_CHECK(o.x_max > o.x_min && o.y_max > o.y_min && o.ticks > 0, "plot: empty axis range");
  Canvas c(o.width, o.height, kPlotBackground);
  const int scale = 2;
  const int left = 34 + text_width("0.00", scale), right = 24, top = 44, bottom = 70;
  const int x0 = left, x1 = o.width - right, y0 = top, y1 = o.height - bottom;
  auto px = [&](double x) { return x0 + (x - o.x_min) / (o.x_max - o.x_min) * (x1 - x0); };
  auto py = [&](double y) { return y1 - (y - o.y_min) / (o.y_max - o.y_min) * (y1 - y0); };

  const double xs = (o.x_max - o.x_min) / o.ticks, ys = (o.y_max - o.y_min) / o.ticks;
  for (int t = 0; t <= o.ticks; ++t) {
    const int gx = static_cast<int>(std::lround(px(o.x_min + t * xs)));
    const int gy = static_cast<int>(std::lround(py(o.y_min + t * ys)));
    c.fill(gx, y0, gx, y1, kGrid);
    c.fill(x0, gy, x1, gy, kGrid);
    c.fill(gx, y1, gx, y1 + 5, kBlack);
    c.fill(x0 - 5, gy, x0, gy, kBlack);
    const std::string lx = tick_label(o.x_min + t * xs, xs), ly = tick_label(o.y_min + t * ys, ys);
    c.text(gx - text_width(lx, scale) / 2, y1 + 10, lx, scale, kBlack);
    c.text(x0 - 10 - text_width(ly, scale), gy - kGlyphHeight * scale / 2, ly, scale, kBlack);
  }
  if (o.y_marker && *o.y_marker >= o.y_min && *o.y_marker <= o.y_max) {
    const int my = static_cast<int>(std::lround(py(*o.y_marker)));
    for (int x = x0; x <= x1; x += 8) c.fill(x, my, std::min(x + 3, x1), my, kMarker);
  }
  c.clip(x0 + 1, y0, x1, y1 - 1);
  for (size_t s = 0; s < series.size(); ++s) {
    const PlotSeries& p = series[s];
    PIXOOD_CHECK(p.x.size() == p.y.size(), "plot: series '{}' has {} x and {} y values", p.label, p.x.size(),
                 p.y.size());
    for (size_t i = 0; i + 1 < p.x.size(); ++i) c.line(px(p.x[i]), py(p.y[i]), px(p.x[i + 1]), py(p.y[i + 1]),
                                                      series_color(s), 2);
    if (p.x.size() == 1) c.line(px(p.x[0]), py(p.y[0]), px(p.x[0]), py(p.y[0]), series_color(s), 5);
  }
  c.unclip();
  c.rect(x0, y0, x1, y1, kBlack);

  const int title_scale = text_width(o.title, scale) <= o.width - 20 ? scale : 1;
  c.text((o.width - text_width(o.title, title_scale)) / 2, 14, o.title, title_scale, kBlack);
  c.text((x0 + x1 - text_width(o.x_label, scale)) / 2, y1 + 36, o.x_label, scale, kBlack);
  c.text(8, (y0 + y1 + text_width(o.y_label, scale)) / 2, o.y_label, scale, kBlack, true);

  if (!series.empty()) {
    int label_w = 0;
    for (const PlotSeries& p : series) label_w = std::max(label_w, text_width(p.label, scale));
    const int row = kGlyphHeight * scale + 8, box_w = 12 + 24 + 8 + label_w + 12;
    const int box_h = 8 + row * static_cast<int>(series.size());
    const bool at_right = o.legend == LegendCorner::TopRight || o.legend == LegendCorner::BottomRight;
    const bool at_bottom = o.legend == LegendCorner::BottomRight || o.legend == LegendCorner::BottomLeft;
    const int bx = at_right ? x1 - 10 - box_w : x0 + 10, by = at_bottom ? y1 - 10 - box_h : y0 + 10;
    c.fill(bx, by, bx + box_w, by + box_h, kPlotBackground);
    c.rect(bx, by, bx + box_w, by + box_h, kBorder);
    for (size_t s = 0; s < series.size(); ++s) {
      const int ry = by + 8 + row * static_cast<int>(s);
      const int mid = ry + kGlyphHeight * scale / 2;
      c.line(bx + 12, mid, bx + 36, mid, series_color(s), 3);
      c.text(bx + 44, ry, series[s].label, scale, kBlack);
    }
  }
  return c.image();
}

}  // namespace pixood::eval
