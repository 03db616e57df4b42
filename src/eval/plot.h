// A small self-contained line-plot renderer (axes, ticks, grid, legend, one coloured curve per series) for PR/ROC PNGs.
#pragma once
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "io/canvas.h"  // text_width
#include "pixood/image.h"

namespace pixood::eval {

struct PlotSeries {
  std::string label;
  std::vector<double> x, y;  // a polyline in data coordinates
};

enum class LegendCorner : uint8_t { TopRight, BottomRight, BottomLeft, TopLeft };

struct PlotOptions {
  std::string title, x_label, y_label;
  int width = 800, height = 600;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  int ticks = 5;                    // intervals per axis
  std::optional<double> y_marker;   // a dashed horizontal line (TPR 0.95 on a ROC plot)
  LegendCorner legend = LegendCorner::BottomRight;
};

inline constexpr std::array<uint8_t, 3> kPlotBackground = {255, 255, 255};

// 8-bit RGB. Series are clipped to the axes; labels use a 5x7 bitmap font (printable ASCII, '?' otherwise).
RawImage render_plot(const PlotOptions& options, std::span<const PlotSeries> series);

// The colour of series i (a 10-colour qualitative palette, repeated).
std::array<uint8_t, 3> series_color(size_t i);

// Keeps the first and last point and every point at least 1/`max_points` (per axis, in [0, 1] units) away from
// the last kept one, so a monotone curve keeps at most about 2·max_points points.
void decimate(std::vector<double>& x, std::vector<double>& y, size_t max_points);

}  // namespace pixood::eval
