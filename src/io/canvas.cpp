// Canvas drawing: pixels, rectangles, Bresenham lines, bitmap text.
#include "io/canvas.h"

#include <cmath>
#include <cstdlib>

#include "core/check.h"
#include "io/font5x7.h"

namespace pixood {

int text_width(std::string_view text, int scale) {
  return text.empty() ? 0 : static_cast<int>(text.size()) * (kGlyphWidth + 1) * scale - scale;
}

Canvas::Canvas(int width, int height, Rgb background)
    : w_(width), h_(height), px_(static_cast<size_t>(width) * static_cast<size_t>(height) * 3) {
  PIXOOD_CHECK(width > 0 && height > 0, "canvas: size {}x{}", width, height);
  for (size_t i = 0; i < px_.size(); ++i) px_[i] = background[i % 3];
}

void Canvas::set(int x, int y, const Rgb& c) {
  if (x < cx0_ || y < cy0_ || x > cx1_ || y > cy1_ || x < 0 || y < 0 || x >= w_ || y >= h_) return;
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(w_) + static_cast<size_t>(x)) * 3;
  px_[i] = c[0];
  px_[i + 1] = c[1];
  px_[i + 2] = c[2];
}

void Canvas::fill(int x0, int y0, int x1, int y1, const Rgb& c) {
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) set(x, y, c);
}

void Canvas::rect(int x0, int y0, int x1, int y1, const Rgb& c) {
  fill(x0, y0, x1, y0, c);
  fill(x0, y1, x1, y1, c);
  fill(x0, y0, x0, y1, c);
  fill(x1, y0, x1, y1, c);
}

void Canvas::line(double fx0, double fy0, double fx1, double fy1, const Rgb& c, int thick) {
  auto x0 = static_cast<long>(std::lround(fx0)), y0 = static_cast<long>(std::lround(fy0));
  const auto x1 = static_cast<long>(std::lround(fx1)), y1 = static_cast<long>(std::lround(fy1));
  const long dx = std::labs(x1 - x0), dy = -std::labs(y1 - y0), sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  long err = dx + dy;
  const int lo = -(thick - 1) / 2, hi = thick / 2;
  for (;;) {
    for (int a = lo; a <= hi; ++a)
      for (int b = lo; b <= hi; ++b) set(static_cast<int>(x0) + a, static_cast<int>(y0) + b, c);
    if (x0 == x1 && y0 == y1) break;
    const long e2 = 2 * err;
    if (e2 >= dy) err += dy, x0 += sx;
    if (e2 <= dx) err += dx, y0 += sy;
  }
}

void Canvas::text(int x, int y, std::string_view s, int scale, const Rgb& c, bool vertical) {
  for (size_t k = 0; k < s.size(); ++k) {
    const auto ch = static_cast<unsigned char>(s[k]);
    const auto& g = kFont5x7[ch >= 0x20 && ch <= 0x7e ? ch - 0x20 : '?' - 0x20];
    const int advance = static_cast<int>(k) * (kGlyphWidth + 1) * scale;
    for (int gx = 0; gx < kGlyphWidth; ++gx)
      for (int gy = 0; gy < kGlyphHeight; ++gy) {
        if (!((g[static_cast<size_t>(gx)] >> gy) & 1)) continue;
        for (int a = 0; a < scale; ++a)
          for (int b = 0; b < scale; ++b) {
            if (vertical) set(x + gy * scale + b, y - advance - gx * scale - a, c);
            else set(x + advance + gx * scale + a, y + gy * scale + b, c);
          }
      }
  }
}

void Canvas::paste(const RawImage& img, int x, int y) {
  PIXOOD_CHECK(img.channels == 3 && img.bit_depth == 8, "canvas: paste needs an 8-bit RGB image");
  for (int yy = 0; yy < img.height; ++yy)
    for (int xx = 0; xx < img.width; ++xx) {
      const size_t i = (static_cast<size_t>(yy) * static_cast<size_t>(img.width) + static_cast<size_t>(xx)) * 3;
      set(x + xx, y + yy,
          {static_cast<uint8_t>(img.samples[i]), static_cast<uint8_t>(img.samples[i + 1]),
           static_cast<uint8_t>(img.samples[i + 2])});
    }
}

RawImage Canvas::image() const {
  RawImage r;
  r.width = w_;
  r.height = h_;
  r.channels = 3;
  r.bit_depth = 8;
  r.samples.assign(px_.begin(), px_.end());
  return r;
}

}  // namespace pixood
