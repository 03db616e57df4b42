// Linear layers on cuBLASLt: weights uploaded once in the precision's type, y = x·Wᵀ + b with the bias fused
// into the GEMM's epilogue, and the LayerScale residual y += γ ⊙ (x·Wᵀ + b) as one GEMM with β = 1 over weights
// with γ folded in (W' = diag(γ)·W, b' = γ ⊙ b: a prepare-time transform, made once per γ on first use).
//
// cuBLASLt's GELU epilogue is the tanh approximation; the backbones use the exact erf GELU, so GELU runs as a
// separate in-place pass (kernels.h gelu_inplace) after the bias-fused GEMM.
//
// Alignment: cuBLASLt's fast kernels read 16-byte aligned rows. A 16-bit layer whose K is not a multiple of 8
// (ViT-S/14's patch embedding: K = 588) keeps its weights, and reads its activations, in rows padded to
// `a_pitch`; an output whose N is not a multiple of 16 bytes (a decoder's 19 classes) is written padded into
// scratch and compacted after. cuda-emu counts the GEMMs left on unaligned rows (EmuStats::low_alignment_gemms).
//
// fp16 LayerScale fold: γ·W rounded to fp16 falls into fp16's subnormals for small γ (real checkpoints have
// γ ~ 1e-5). When the fold is made (the first eager frame, before any capture) its rounding error is measured per
// row; where it exceeds twice fp16's own (2^-10 relative), the layer runs unfused: the GEMM with its bias into
// scratch, then y += γ ⊙ t (kernels.h scaled_add).
#pragma once
#include <map>
#include <memory>
#include <mutex>

#include "backend/backend.h"
#include "backend/cuda/cuda_context.h"
#include "backend/cuda/cuda_util.h"
#include "backend/cuda/kernels.h"

namespace pixood::cuda {

DType dtype_of(Precision p);

class CudaLinear : public PreparedLinear {
 public:
  DType wt = DType::F32;
  int64_t a_pitch = 0;  // elements per row of the weights and of the activations the GEMM reads (≥ in_features)
  DeviceMemory weight;  // [out, a_pitch] of type wt, zero-padded
  DeviceMemory bias32;  // [out] fp32 (empty: no bias)
  DeviceMemory bias_t;  // [out] of type wt (16-bit types only), for GEMMs whose output has that type

  struct Folded {
    bool fused = true;    // false: the fold would underflow (fp16), so the residual runs as GEMM + scaled_add
    DeviceMemory weight;  // diag(γ)·W, type wt
    DeviceMemory bias;    // γ ⊙ b, fp32
  };
  // The weights with γ (device [out] fp32) folded in, made on first use (on `stream`, when `may_create`) and kept;
  // thread-safe.
  const Folded& folded(cudaStream_t stream, const float* gamma, bool may_create) const;

 private:
  mutable std::mutex mutex_;
  mutable std::map<const float*, std::unique_ptr<Folded>> folded_;
};

// weight [N, K] f32, bias [N] f32 or empty.
std::unique_ptr<CudaLinear> prepare_linear(const Tensor& weight, const Tensor& bias, Precision precision);

// The activation row pitch for a layer of `in` features in type t: in, or padded to 16 bytes for 16-bit types.
int64_t activation_pitch(int64_t in, DType t);

// d [rows, N] (type dt, contiguous) = a [rows, K] (type layer.wt, rows layer.a_pitch apart) · Wᵀ + b. With
// `residual_gamma` (dt must be F32): d += γ ⊙ (a · Wᵀ + b).
void gemm(CudaContext& ctx, const CudaLinear& layer, const void* a, int64_t rows, void* d, DType dt,
          const float* residual_gamma = nullptr);

}  // namespace pixood::cuda
