// Resampling tables and the two separable passes, restating the arithmetic of PyTorch's CPU upsample kernels.
#include "backend/resample.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/check.h"
#include "core/thread_pool.h"

namespace pixood {
namespace {

// area_pixel_compute_scale with align_corners=False.
float axis_scale(int in, int out, std::optional<double> scale) {
  if (scale && *scale > 0.0) return static_cast<float>(1.0 / *scale);
  return static_cast<float>(in) / static_cast<float>(out);
}

// area_pixel_compute_source_index (align_corners=False) for the linear modes, which clamp it at 0.
float linear_source_index(float scale, int dst) {
  const float src = scale * (static_cast<float>(dst) + 0.5f) - 0.5f;
  return src < 0.0f ? 0.0f : src;
}

// guard_index_and_lambda: floor, at most in − 1; fraction clamped to [0, 1].
void floor_and_fraction(float src, int in, int& index, float& lambda) {
  index = static_cast<int>(std::min<int64_t>(static_cast<int64_t>(std::floor(src)), in - 1));
  lambda = std::min(std::max(src - static_cast<float>(index), 0.0f), 1.0f);
}

// PyTorch's cubic_convolution1/2 (UpSample.h), evaluated as its x86-64 CPU build does: that compiler fuses some
// of the multiply-adds, differently in the 4-tap table and in the antialias filter (found by matching its weights
// bit for bit on one-hot inputs). std::fma is exact on every target, so these do not depend on how this file is
// built; a PyTorch build without FMA differs from them by about one ulp. The cubic source index is not clamped.
float fused_source_index(float scale, int dst) { return std::fma(scale, static_cast<float>(dst) + 0.5f, -0.5f); }
float table_cubic1(float x, float a) { return std::fma(a + 2, x, -(a + 3)) * x * x + 1; }
float table_cubic2(float x, float a) { return std::fma(std::fma(a, x, -5 * a), x, 8 * a) * x - 4 * a; }
float filter_cubic1(float x, float a) { return std::fma(std::fma(a + 2, x, -(a + 3)) * x, x, 1.0f); }
float filter_cubic2(float x, float a) { return std::fma(std::fma(std::fma(a, x, -5 * a), x, 8 * a), x, -4 * a); }

float triangle_filter(float x) {
  x = std::abs(x);
  return x < 1.0f ? 1.0f - x : 0.0f;
}

float keys_filter(float x) {
  constexpr float a = -0.5f;
  x = std::abs(x);
  if (x < 1.0f) return filter_cubic1(x, a);
  if (x < 2.0f) return filter_cubic2(x, a);
  return 0.0f;
}

void plan_linear(ResampleAxis& ax, float scale) {
  ax.taps = 2;
  ax.count.assign(static_cast<size_t>(ax.out), 2);
  ax.index.resize(static_cast<size_t>(ax.out) * 2);
  ax.weight.resize(static_cast<size_t>(ax.out) * 2);
  for (int o = 0; o < ax.out; ++o) {
    int i0 = o, i1 = o;
    float l0 = 1.0f, l1 = 0.0f;
    // PyTorch copies whenever the sizes agree, even if a scale_factor says otherwise.
    if (ax.in != ax.out) {
      floor_and_fraction(linear_source_index(scale, o), ax.in, i0, l1);
      i1 = i0 + (i0 < ax.in - 1 ? 1 : 0);
      l0 = 1.0f - l1;
    }
    ax.index[2 * o] = i0;
    ax.index[2 * o + 1] = i1;
    ax.weight[2 * o] = l0;
    ax.weight[2 * o + 1] = l1;
  }
}

void plan_cubic(ResampleAxis& ax, float scale) {
  constexpr float A = -0.75f;
  ax.taps = 4;
  ax.count.assign(static_cast<size_t>(ax.out), 4);
  ax.index.resize(static_cast<size_t>(ax.out) * 4);
  ax.weight.resize(static_cast<size_t>(ax.out) * 4);
  for (int o = 0; o < ax.out; ++o) {
    int i = 0;
    float t = 0.0f;
    floor_and_fraction(fused_source_index(scale, o), ax.in, i, t);
    const float w[4] = {table_cubic2(t + 1.0f, A), table_cubic1(t, A), table_cubic1(1.0f - t, A),
                        table_cubic2((1.0f - t) + 1.0f, A)};
    for (int k = 0; k < 4; ++k) {
      ax.index[4 * o + k] = std::clamp(i + k - 1, 0, ax.in - 1);
      ax.weight[4 * o + k] = w[k];
    }
  }
}

// _compute_indices_min_size_weights_aa: a window [xmin, xmin + xsize) around the centre, weights normalised.
template <class Filter>
void plan_antialiased(ResampleAxis& ax, float scale, int interp_size, Filter filter) {
  const float support = scale >= 1.0f ? static_cast<float>((interp_size * 0.5) * static_cast<double>(scale))
                                      : static_cast<float>(interp_size * 0.5);
  ax.taps = static_cast<int>(std::ceil(support)) * 2 + 1;
  ax.count.resize(static_cast<size_t>(ax.out));
  ax.index.assign(static_cast<size_t>(ax.out) * static_cast<size_t>(ax.taps), 0);
  ax.weight.assign(static_cast<size_t>(ax.out) * static_cast<size_t>(ax.taps), 0.0f);
  const float invscale = scale >= 1.0f ? static_cast<float>(1.0 / static_cast<double>(scale)) : 1.0f;
  for (int o = 0; o < ax.out; ++o) {
    const float center = static_cast<float>(static_cast<double>(scale) * (o + 0.5));
    const int64_t xmin = std::max<int64_t>(static_cast<int64_t>(static_cast<double>(center - support) + 0.5), 0);
    const int64_t xmax = std::min<int64_t>(static_cast<int64_t>(static_cast<double>(center + support) + 0.5), ax.in);
    const int xsize = static_cast<int>(std::clamp<int64_t>(xmax - xmin, 0, ax.taps));
    int* idx = ax.index.data() + static_cast<size_t>(o) * static_cast<size_t>(ax.taps);
    float* w = ax.weight.data() + static_cast<size_t>(o) * static_cast<size_t>(ax.taps);
    float total = 0.0f;
    for (int j = 0; j < xsize; ++j) {
      const float offset = static_cast<float>(j + xmin) - center;  // integer − float: float arithmetic
      w[j] = filter(static_cast<float>((static_cast<double>(offset) + 0.5) * static_cast<double>(invscale)));
      idx[j] = static_cast<int>(xmin) + j;
      total += w[j];
    }
    if (total != 0.0f)
      for (int j = 0; j < xsize; ++j) w[j] /= total;
    ax.count[static_cast<size_t>(o)] = xsize;
  }
}

bool is_identity(const ResampleAxis& ax) {
  if (ax.in != ax.out) return false;
  for (int o = 0; o < ax.out; ++o) {
    int ones = 0;  // one tap of weight 1 on the output's own index, every other weight 0
    for (int k = 0; k < ax.count[static_cast<size_t>(o)]; ++k) {
      const size_t at = static_cast<size_t>(o) * static_cast<size_t>(ax.taps) + static_cast<size_t>(k);
      if (ax.weight[at] == 0.0f) continue;
      if (ax.index[at] != o || ax.weight[at] != 1.0f) return false;
      ++ones;
    }
    if (ones != 1) return false;
  }
  return true;
}

bool antialiased(ResampleMode mode) { return mode == ResampleMode::BilinearAA || mode == ResampleMode::BicubicAA; }

// out[r][o] = Σ_k w_k · in[r][idx_k] for R rows at once, accumulated in tap order as PyTorch does; the R
// independent sums hide the add latency that one running sum per output would be bound by.
template <int R>
void horizontal_rows(const ResampleAxis& ax, const float* in, size_t in_stride, float* out, size_t out_stride) {
  const auto taps = static_cast<size_t>(ax.taps);
  for (int o = 0; o < ax.out; ++o) {
    const int* idx = ax.index.data() + static_cast<size_t>(o) * taps;
    const float* w = ax.weight.data() + static_cast<size_t>(o) * taps;
    const int n = ax.count[static_cast<size_t>(o)];
    float acc[R];
    for (int r = 0; r < R; ++r) acc[r] = n > 0 ? in[r * in_stride + static_cast<size_t>(idx[0])] * w[0] : 0.0f;
    for (int k = 1; k < n; ++k) {
      const size_t i = static_cast<size_t>(idx[k]);
      const float wk = w[k];
      for (int r = 0; r < R; ++r) acc[r] += in[r * in_stride + i] * wk;
    }
    for (int r = 0; r < R; ++r) out[r * out_stride + static_cast<size_t>(o)] = acc[r];
  }
}

// One output row from weighted input rows, element-wise, in tap order.
void vertical_row(const ResampleAxis& ax, int o, const float* plane, size_t width, float* out) {
  const auto taps = static_cast<size_t>(ax.taps);
  const int* idx = ax.index.data() + static_cast<size_t>(o) * taps;
  const float* w = ax.weight.data() + static_cast<size_t>(o) * taps;
  const int n = ax.count[static_cast<size_t>(o)];
  if (n == 0) {
    std::fill(out, out + width, 0.0f);
    return;
  }
  const float* r0 = plane + static_cast<size_t>(idx[0]) * width;
  const float w0 = w[0];
  for (size_t x = 0; x < width; ++x) out[x] = r0[x] * w0;
  for (int k = 1; k < n; ++k) {
    const float* r = plane + static_cast<size_t>(idx[k]) * width;
    const float wk = w[k];
    for (size_t x = 0; x < width; ++x) out[x] += r[x] * wk;
  }
}

}  // namespace

int scaled_size(int in, double scale) {
  PIXOOD_CHECK(in > 0 && std::isfinite(scale) && scale > 0.0, "resample: bad scale factor {} for size {}", scale, in);
  const double size = std::floor(static_cast<double>(in) * scale);
  PIXOOD_CHECK(size >= 1.0 && size <= 1 << 30, "resample: scale factor {} turns size {} into {}", scale, in, size);
  return static_cast<int>(size);
}

ResampleAxis plan_resample_axis(ResampleMode mode, int in, int out, std::optional<double> scale) {
  PIXOOD_CHECK(in > 0 && out > 0, "resample: sizes must be positive (input {}, output {})", in, out);
  PIXOOD_CHECK(!scale || (std::isfinite(*scale) && *scale > 0.0), "resample: bad scale factor {}", *scale);
  ResampleAxis ax;
  ax.in = in;
  ax.out = out;
  const float s = axis_scale(in, out, scale);
  switch (mode) {
    case ResampleMode::Bilinear:
      plan_linear(ax, s);
      break;
    case ResampleMode::Bicubic:
      plan_cubic(ax, s);
      break;
    case ResampleMode::BilinearAA:
      plan_antialiased(ax, s, 2, triangle_filter);
      break;
    case ResampleMode::BicubicAA:
      plan_antialiased(ax, s, 4, keys_filter);
      break;
  }
  // The antialiased kernel skips an axis whose size is unchanged; the others give exact copies there.
  ax.identity = antialiased(mode) ? in == out : is_identity(ax);
  return ax;
}

Resampler::Resampler(ResampleMode mode, PlanarDims in, int out_h, int out_w, ResampleScales scales)
    : mode_(mode), in_(in) {
  PIXOOD_CHECK(in.channels > 0 && in.height > 0 && in.width > 0, "resample: empty input [{}, {}, {}]", in.channels,
               in.height, in.width);
  rows_ = plan_resample_axis(mode, in.height, out_h, scales.h);
  cols_ = plan_resample_axis(mode, in.width, out_w, scales.w);
}

void Resampler::run(std::span<const float> src, std::span<float> dst) {
  const auto channels = static_cast<size_t>(in_.channels);
  const auto in_h = static_cast<size_t>(in_.height), in_w = static_cast<size_t>(in_.width);
  const auto out_h = static_cast<size_t>(rows_.out), out_w = static_cast<size_t>(cols_.out);
  PIXOOD_CHECK(src.size() == channels * in_h * in_w, "resample: {} input values for [{}, {}, {}]", src.size(),
               channels, in_h, in_w);
  PIXOOD_CHECK(dst.size() == channels * out_h * out_w, "resample: {} output values for [{}, {}, {}]", dst.size(),
               channels, out_h, out_w);
  // Horizontal pass first (rows of the input), then vertical, as PyTorch orders its separable passes.
  const float* mid = src.data();
  if (!cols_.identity) {
    float* tmp = dst.data();
    if (!rows_.identity) {
      scratch_.resize(channels * in_h * out_w);
      tmp = scratch_.data();
    }
    constexpr int64_t kBlock = 8;
    const auto rows = static_cast<int64_t>(channels * in_h);
    const int64_t blocks = (rows + kBlock - 1) / kBlock;
    // Tasks of at least 16 K output values (one, inline, for small images).
    const int64_t per_task = std::max<int64_t>(1, 16384 / (kBlock * std::max<int64_t>(1, static_cast<int64_t>(out_w))));
    parallel_blocks(blocks, per_task, [&](int64_t b0, int64_t b1) {
      for (int64_t b = b0; b < b1; ++b) {
        const auto r = static_cast<size_t>(b * kBlock);
        const float* in = src.data() + r * in_w;
        float* out = tmp + r * out_w;
        if (b * kBlock + kBlock <= rows) {
          horizontal_rows<kBlock>(cols_, in, in_w, out, out_w);
        } else {
          for (int64_t k = b * kBlock; k < rows; ++k, in += in_w, out += out_w)
            horizontal_rows<1>(cols_, in, in_w, out, out_w);
        }
      }
    });
    mid = tmp;
  }
  if (!rows_.identity) {
    const auto rows = static_cast<int64_t>(channels * out_h);
    parallel_blocks(rows, std::max<int64_t>(1, 16384 / std::max<int64_t>(1, static_cast<int64_t>(out_w))), [&](int64_t r0, int64_t r1) {
      for (int64_t r = r0; r < r1; ++r) {
        const size_t c = static_cast<size_t>(r) / out_h, o = static_cast<size_t>(r) % out_h;
        vertical_row(rows_, static_cast<int>(o), mid + c * in_h * out_w, out_w,
                     dst.data() + static_cast<size_t>(r) * out_w);
      }
    });
  } else if (cols_.identity) {
    std::copy(src.begin(), src.end(), dst.begin());
  }
}

std::vector<float> Resampler::run(std::span<const float> src) {
  const PlanarDims o = output();
  std::vector<float> dst(static_cast<size_t>(o.channels) * static_cast<size_t>(o.height) *
                         static_cast<size_t>(o.width));
  run(src, dst);
  return dst;
}

std::vector<float> resize_bilinear_aa(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                      ResampleScales scales) {
  return Resampler(ResampleMode::BilinearAA, in, out_h, out_w, scales).run(src);
}

std::vector<float> resize_bilinear(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                   ResampleScales scales) {
  return Resampler(ResampleMode::Bilinear, in, out_h, out_w, scales).run(src);
}

std::vector<float> resize_bicubic(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                  ResampleScales scales) {
  return Resampler(ResampleMode::Bicubic, in, out_h, out_w, scales).run(src);
}

std::vector<float> resize_bicubic_aa(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                     ResampleScales scales) {
  return Resampler(ResampleMode::BicubicAA, in, out_h, out_w, scales).run(src);
}

std::vector<float> resize_by_scale(ResampleMode mode, std::span<const float> src, PlanarDims in, double scale_h,
                                   double scale_w) {
  return Resampler(mode, in, scaled_size(in.height, scale_h), scaled_size(in.width, scale_w), {scale_h, scale_w})
      .run(src);
}

Tensor resample(const Tensor& x, ResampleMode mode, int out_h, int out_w, ResampleScales scales) {
  PIXOOD_CHECK(x.dtype() == DType::F32 && x.rank() >= 2, "resample: expected an F32 tensor [..., H, W], got {} {}",
               dtype_name(x.dtype()), shape_str(x.shape()));
  const int64_t h = x.dim(-2), w = x.dim(-1);
  PIXOOD_CHECK(h > 0 && w > 0 && h <= 1 << 30 && w <= 1 << 30, "resample: bad input shape {}", shape_str(x.shape()));
  const int64_t planes = x.numel() / (h * w);
  PIXOOD_CHECK(planes > 0 && planes <= 1 << 30, "resample: bad input shape {}", shape_str(x.shape()));
  Resampler r(mode, {static_cast<int>(planes), static_cast<int>(h), static_cast<int>(w)}, out_h, out_w, scales);
  Shape shape = x.shape();
  shape[shape.size() - 2] = out_h;
  shape[shape.size() - 1] = out_w;
  Tensor out = Tensor::zeros(DType::F32, shape);
  r.run({x.data_as<float>(), static_cast<size_t>(x.numel())},
        {out.mutable_data_as<float>(), static_cast<size_t>(out.numel())});
  return out;
}

}  // namespace pixood
