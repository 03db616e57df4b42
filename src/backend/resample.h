// PyTorch-exact interpolate (align_corners=False) on planar floats: bilinear/bicubic, with/without antialias.
#pragma once
#include <optional>
#include <span>
#include <vector>

#include "core/tensor.h"

namespace pixood {

enum class ResampleMode {
  Bilinear,    // mode="bilinear", antialias=False: 2 taps, source index clamped at 0
  BilinearAA,  // mode="bilinear", antialias=True: triangle filter widened by in/out when shrinking
  Bicubic,     // mode="bicubic", antialias=False: 4 taps, A = −0.75, border replicated
  BicubicAA,   // mode="bicubic", antialias=True: Keys cubic a = −0.5 widened by in/out when shrinking
};

// Planar data [channels, height, width], row-major.
struct PlanarDims {
  int channels = 0;
  int height = 0;
  int width = 0;
};

// interpolate's scale_factor per axis, rows first. Set: coordinates map with float(1.0 / scale), as PyTorch does
// when recompute_scale_factor is unset; unset: with in / out.
struct ResampleScales {
  std::optional<double> h;
  std::optional<double> w;
};

// Output size interpolate derives from a scale_factor: floor(in · scale).
int scaled_size(int in, double scale);

// One axis's taps: output o reads count[o] inputs index[o·taps + k] with weights weight[o·taps + k].
struct ResampleAxis {
  int in = 0;
  int out = 0;
  int taps = 0;
  bool identity = false;  // every output copies its own input (the pass can be skipped exactly)
  std::vector<int> count;
  std::vector<int> index;
  std::vector<float> weight;
};
ResampleAxis plan_resample_axis(ResampleMode mode, int in, int out, std::optional<double> scale = {});

// Plans both axes once; run() then resamples any number of [C, in_h, in_w] inputs (a horizontal pass into a
// scratch buffer, then a vertical one, as PyTorch's separable kernel does). Not thread-safe per object.
class Resampler {
 public:
  Resampler(ResampleMode mode, PlanarDims in, int out_h, int out_w, ResampleScales scales = {});
  ResampleMode mode() const { return mode_; }
  PlanarDims input() const { return in_; }
  PlanarDims output() const { return {in_.channels, rows_.out, cols_.out}; }
  // The per-axis tables (a device backend uploads them).
  const ResampleAxis& rows() const { return rows_; }
  const ResampleAxis& cols() const { return cols_; }
  // src: in.channels·in.height·in.width floats; dst: channels·out_h·out_w floats.
  void run(std::span<const float> src, std::span<float> dst);
  std::vector<float> run(std::span<const float> src);

 private:
  ResampleMode mode_;
  PlanarDims in_;
  ResampleAxis rows_, cols_;
  std::vector<float> scratch_;  // [C, in_h, out_w] f32
};

std::vector<float> resize_bilinear_aa(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                      ResampleScales scales = {});
std::vector<float> resize_bilinear(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                   ResampleScales scales = {});
std::vector<float> resize_bicubic(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                  ResampleScales scales = {});
std::vector<float> resize_bicubic_aa(std::span<const float> src, PlanarDims in, int out_h, int out_w,
                                     ResampleScales scales = {});
// interpolate(scale_factor=(scale_h, scale_w)): output floor(in · scale), coordinates from the given scales.
std::vector<float> resize_by_scale(ResampleMode mode, std::span<const float> src, PlanarDims in, double scale_h,
                                   double scale_w);

// Tensor form: x is F32 [..., H, W] (leading dims are independent planes); returns an owning [..., out_h, out_w].
Tensor resample(const Tensor& x, ResampleMode mode, int out_h, int out_w, ResampleScales scales = {});

}  // namespace pixood
