// An 8-bit RGB raster with the little drawing that pictures need: filled and outlined rectangles, thick lines,
// 5x7 bitmap text (printable ASCII), pasted images. Used by the plots and by the legends of overlays.
#pragma once
#include <array>
#include <cstdint>
#include <string_view>
#include <vector>

#include "pixood/image.h"

namespace pixood {

using Rgb = std::array<uint8_t, 3>;

// Width in pixels of `text` drawn at `scale` (glyph 5·scale wide, 1·scale apart).
int text_width(std::string_view text, int scale);
// Height in pixels of one line of text at `scale`.
inline int text_height(int scale) { return 7 * scale; }

class Canvas {
 public:
  Canvas(int width, int height, Rgb background);
  int width() const { return w_; }
  int height() const { return h_; }
  // Drawing outside [x0, x1] × [y0, y1] (inclusive) is dropped.
  void clip(int x0, int y0, int x1, int y1) { cx0_ = x0, cy0_ = y0, cx1_ = x1, cy1_ = y1; }
  void unclip() { cx0_ = 0, cy0_ = 0, cx1_ = w_ - 1, cy1_ = h_ - 1; }
  void set(int x, int y, const Rgb& c);
  void fill(int x0, int y0, int x1, int y1, const Rgb& c);
  void rect(int x0, int y0, int x1, int y1, const Rgb& c);
  // Bresenham with a square pen of `thick` pixels.
  void line(double x0, double y0, double x1, double y1, const Rgb& c, int thick);
  // Text with its top-left corner at (x, y); vertical text runs upwards from (x, y) = its bottom-left corner.
  void text(int x, int y, std::string_view s, int scale, const Rgb& c, bool vertical = false);
  // An 8-bit RGB image with its top-left corner at (x, y).
  void paste(const RawImage& rgb8, int x, int y);
  RawImage image() const;

 private:
  int w_, h_;
  std::vector<uint8_t> px_;
  int cx0_ = 0, cy0_ = 0, cx1_ = w_ - 1, cy1_ = h_ - 1;
};

}  // namespace pixood
