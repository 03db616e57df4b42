// ImageView constructors.
#include "pixood/image.h"

#include <algorithm>

#include "core/check.h"

namespace pixood {

ImageView::ImageView(const Image& image)
    : width(image.width), height(image.height), format(PixelFormat::PlanarF32), data(image.planes.data()) {
  PIXOOD_CHECK(image.planes.size() == 3 * static_cast<size_t>(std::max(image.width, 0)) * static_cast<size_t>(std::max(image.height, 0)),
               "image {}x{} (W x H) holds {} values, expected 3 planes", image.width, image.height, image.planes.size());
}

ImageView ImageView::rgb8(const uint8_t* data, int width, int height, int64_t row_stride) {
  ImageView v;
  v.width = width;
  v.height = height;
  v.format = PixelFormat::RGB8;
  v.data = data;
  v.row_stride = row_stride;
  return v;
}

ImageView ImageView::planar(const float* data, int width, int height) {
  ImageView v;
  v.width = width;
  v.height = height;
  v.format = PixelFormat::PlanarF32;
  v.data = data;
  return v;
}

}  // namespace pixood
