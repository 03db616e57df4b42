// Fused bilinear upsampling + max over classes. Same arithmetic order as PyTorch's separable kernel (and
// stages/resample.cpp): a horizontal pass over the source rows, then a vertical pass per output row.
#include "stages/upsample.h"

#include <algorithm>
#include <cmath>

#include "core/check.h"

namespace pixood {

namespace {

// PyTorch nearest (legacy "nearest"): src = min(floor(dst · in/out), in − 1), scale in float.
std::vector<int> nearest_index(int in, int out) {
  std::vector<int> idx(static_cast<size_t>(out));
  const float scale = static_cast<float>(in) / static_cast<float>(out);
  for (int o = 0; o < out; ++o) idx[static_cast<size_t>(o)] = std::min(static_cast<int>(std::floor(o * scale)), in - 1);
  return idx;
}

}  // namespace

UpsampleStage::UpsampleStage(int grid_h, int grid_w, int out_h, int out_w)
    : rows_(plan_resample_axis(ResampleMode::Bilinear, grid_h, out_h)),
      cols_(plan_resample_axis(ResampleMode::Bilinear, grid_w, out_w)),
      nearest_rows_(nearest_index(grid_h, out_h)),
      nearest_cols_(nearest_index(grid_w, out_w)) {}

void UpsampleStage::anomaly(const float* scores, int num_classes, std::span<const int> classes, float* anomaly,
                            std::span<float> per_class) {
  const int gh = rows_.in, gw = cols_.in, H = rows_.out, W = cols_.out;
  const int E = static_cast<int>(classes.size());
  PIXOOD_CHECK(E > 0, "upsample: no classes selected");
  for (int c : classes) PIXOOD_CHECK(c >= 0 && c < num_classes, "upsample: class {} out of range 0..{}", c, num_classes - 1);
  const bool keep = !per_class.empty();
  PIXOOD_CHECK(!keep || per_class.size() == static_cast<size_t>(E) * H * W, "upsample: per-class buffer size");
  horizontal_.resize(static_cast<size_t>(E) * gh * W);
  // Horizontal pass: each chosen class's grid rows at the output width.
#pragma omp parallel for schedule(static) collapse(2)
  for (int e = 0; e < E; ++e) {
    for (int y = 0; y < gh; ++y) {
      float* dst = horizontal_.data() + (static_cast<size_t>(e) * gh + y) * W;
      const float* src = scores + static_cast<int64_t>(y) * gw * num_classes + classes[static_cast<size_t>(e)];
      for (int x = 0; x < W; ++x) {
        const int i0 = cols_.index[2 * x], i1 = cols_.index[2 * x + 1];
        dst[x] = cols_.weight[2 * x] * src[i0 * num_classes] + cols_.weight[2 * x + 1] * src[i1 * num_classes];
      }
    }
  }
  // Vertical pass per output row, folding the max over classes.
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    const int y0 = rows_.index[2 * y], y1 = rows_.index[2 * y + 1];
    const float w0 = rows_.weight[2 * y], w1 = rows_.weight[2 * y + 1];
    float* out = anomaly + static_cast<int64_t>(y) * W;
    for (int e = 0; e < E; ++e) {
      const float* r0 = horizontal_.data() + (static_cast<size_t>(e) * gh + y0) * W;
      const float* r1 = horizontal_.data() + (static_cast<size_t>(e) * gh + y1) * W;
      float* keep_row = keep ? per_class.data() + (static_cast<size_t>(e) * H + y) * W : nullptr;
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
}

void UpsampleStage::class_map(const float* logits, int num_classes, uint8_t* out) {
  const int gw = cols_.in, H = rows_.out, W = cols_.out;
  PIXOOD_CHECK(num_classes <= 256, "class map: {} classes do not fit 8 bits", num_classes);
  argmax_.resize(static_cast<size_t>(rows_.in) * gw);
  for (size_t p = 0; p < argmax_.size(); ++p) {
    const float* l = logits + p * num_classes;
    argmax_[p] = static_cast<uint8_t>(std::max_element(l, l + num_classes) - l);
  }
#pragma omp parallel for schedule(static)
  for (int y = 0; y < H; ++y) {
    const uint8_t* src = argmax_.data() + static_cast<size_t>(nearest_rows_[static_cast<size_t>(y)]) * gw;
    for (int x = 0; x < W; ++x) out[static_cast<int64_t>(y) * W + x] = src[nearest_cols_[static_cast<size_t>(x)]];
  }
}

}  // namespace pixood
