// Reference upsample: each chosen class's score plane bilinearly upsampled in double (the taps of
// backend/resample.cpp's plan, PyTorch's align_corners=False), then 1 − max over the classes.
#include <algorithm>
#include <vector>

#include "backend/ref/ref_kernels.h"
#include "backend/upsample_tables.h"
#include "core/check.h"

namespace pixood::ref {

void upsample_anomaly(const UpsampleTables& t, const UpsampleAnomalyArgs& args) {
  const float* scores = args.scores;
  const int num_classes = args.num_classes;
  const std::span<const int> classes = args.classes;
  float *anomaly = args.anomaly, *per_class = args.per_class;
  const int gw = t.cols.in, H = t.rows.out, W = t.cols.out;
  PIXOOD_CHECK(!classes.empty(), "upsample: no classes selected");
  for (int c : classes) PIXOOD_CHECK(c >= 0 && c < num_classes, "upsample: class {} out of range 0..{}", c, num_classes - 1);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      double best = 0;
      for (size_t e = 0; e < classes.size(); ++e) {
        double v = 0;
        for (int a = 0; a < t.rows.taps; ++a) {
          const int iy = t.rows.index[static_cast<size_t>(y * t.rows.taps + a)];
          double h = 0;
          for (int b = 0; b < t.cols.taps; ++b) {
            const int ix = t.cols.index[static_cast<size_t>(x * t.cols.taps + b)];
            h += static_cast<double>(t.cols.weight[static_cast<size_t>(x * t.cols.taps + b)]) *
                 scores[(static_cast<int64_t>(iy) * gw + ix) * num_classes + classes[e]];
          }
          v += static_cast<double>(t.rows.weight[static_cast<size_t>(y * t.rows.taps + a)]) * h;
        }
        if (per_class) per_class[(e * static_cast<size_t>(H) + static_cast<size_t>(y)) * W + x] = static_cast<float>(v);
        best = e == 0 ? v : std::max(best, v);
      }
      anomaly[static_cast<int64_t>(y) * W + x] = static_cast<float>(1.0 - best);
    }
  }
}

void class_map(const UpsampleTables& t, const ClassMapArgs& args) {
  const float* logits = args.logits;
  const int num_classes = args.num_classes;
  uint8_t* out = args.out;
  PIXOOD_CHECK(num_classes <= 256, "class map: {} classes do not fit 8 bits", num_classes);
  const int gw = t.cols.in, H = t.rows.out, W = t.cols.out;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const float* l = logits + (static_cast<int64_t>(t.nearest_rows[static_cast<size_t>(y)]) * gw +
                                 t.nearest_cols[static_cast<size_t>(x)]) * num_classes;
      out[static_cast<int64_t>(y) * W + x] = static_cast<uint8_t>(std::max_element(l, l + num_classes) - l);
    }
}

}  // namespace pixood::ref
