// Fused bilinear upsampling + max over classes. Same arithmetic order as PyTorch's separable kernel (and
// backend/resample.cpp): a horizontal pass over the source rows, then a vertical pass per output row.
#include <algorithm>

#include "backend/cpu/cpu_kernels.h"
#include "backend/upsample_tables.h"
#include "core/check.h"
#include "core/thread_pool.h"

namespace pixood::cpu {

void upsample_anomaly(const UpsampleTables& t, const UpsampleAnomalyArgs& args) {
  const float* scores = args.scores;
  const int num_classes = args.num_classes;
  const std::span<const int> classes = args.classes;
  float *anomaly = args.anomaly, *per_class = args.per_class, *horizontal = args.scratch;
  const ResampleAxis &rows_ = t.rows, &cols_ = t.cols;
  const int gh = rows_.in, gw = cols_.in, H = rows_.out, W = cols_.out;
  const int E = static_cast<int>(classes.size());
  PIXOOD_CHECK(E > 0, "upsample: no classes selected");
  for (int c : classes) PIXOOD_CHECK(c >= 0 && c < num_classes, "upsample: class {} out of range 0..{}", c, num_classes - 1);
  const bool keep = per_class != nullptr;
  // Horizontal pass: each chosen class's grid rows at the output width.
  const int64_t grid_rows = static_cast<int64_t>(E) * gh;
  parallel_blocks(grid_rows, block_size_for(grid_rows, 4), [&](int64_t lo, int64_t hi) {
    for (int64_t ey = lo; ey < hi; ++ey) {
      const int e = static_cast<int>(ey / gh), y = static_cast<int>(ey % gh);
      float* dst = horizontal + (static_cast<size_t>(e) * gh + y) * W;
      const float* src = scores + static_cast<int64_t>(y) * gw * num_classes + classes[static_cast<size_t>(e)];
      for (int x = 0; x < W; ++x) {
        const int i0 = cols_.index[2 * x], i1 = cols_.index[2 * x + 1];
        dst[x] = cols_.weight[2 * x] * src[i0 * num_classes] + cols_.weight[2 * x + 1] * src[i1 * num_classes];
      }
    }
  });
  // Vertical pass per output row, folding the max over classes.
  parallel_blocks(H, block_size_for(H, 8), [&](int64_t lo, int64_t hi) {
    for (int y = static_cast<int>(lo); y < hi; ++y) {
      const int y0 = rows_.index[2 * y], y1 = rows_.index[2 * y + 1];
      const float w0 = rows_.weight[2 * y], w1 = rows_.weight[2 * y + 1];
      float* out = anomaly + static_cast<int64_t>(y) * W;
      for (int e = 0; e < E; ++e) {
        const float* r0 = horizontal + (static_cast<size_t>(e) * gh + y0) * W;
        const float* r1 = horizontal + (static_cast<size_t>(e) * gh + y1) * W;
        float* keep_row = keep ? per_class + (static_cast<size_t>(e) * H + y) * W : nullptr;
        if (e == 0) {
          for (int x = 0; x < W; ++x) out[x] = w0 * r0[x] + w1 * r1[x];
          if (keep_row) std::copy(out, out + W, keep_row);
        } else {
          for (int x = 0; x < W; ++x) {
            const float v = w0 * r0[x] + w1 * r1[x];
            if (keep_row) keep_row[x] = v;
            out[x] = std::max(out[x], v);
          }
        }
      }
      for (int x = 0; x < W; ++x) out[x] = 1.0f - out[x];
    }
  });
}

void class_map(const UpsampleTables& t, const ClassMapArgs& args) {
  const float* logits = args.logits;
  const int num_classes = args.num_classes;
  uint8_t *out = args.out, *argmax = args.scratch;
  const int gw = t.cols.in, H = t.rows.out, W = t.cols.out;
  PIXOOD_CHECK(num_classes <= 256, "class map: {} classes do not fit 8 bits", num_classes);
  const size_t patches = static_cast<size_t>(t.rows.in) * static_cast<size_t>(gw);
  for (size_t p = 0; p < patches; ++p) {
    const float* l = logits + p * static_cast<size_t>(num_classes);
    argmax[p] = static_cast<uint8_t>(std::max_element(l, l + num_classes) - l);
  }
  parallel_blocks(H, block_size_for(H, 16), [&](int64_t lo, int64_t hi) {
    for (int64_t y = lo; y < hi; ++y) {
      const uint8_t* src = argmax + static_cast<size_t>(t.nearest_rows[static_cast<size_t>(y)]) * gw;
      for (int x = 0; x < W; ++x) out[y * W + x] = src[t.nearest_cols[static_cast<size_t>(x)]];
    }
  });
}

}  // namespace pixood::cpu
