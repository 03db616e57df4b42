// Linear layers on cuBLASLt: weights uploaded once in the precision's type, y = x·Wᵀ + b with the bias fused
// into the GEMM's epilogue, and the LayerScale residual y += γ ⊙ (x·Wᵀ + b) as one GEMM with β = 1 over weights
// with γ folded in (W' = diag(γ)·W, b' = γ ⊙ b: a prepare-time transform, made once per γ on first use).
//
// cuBLASLt's GELU epilogue is the tanh approximation; the backbones use the exact erf GELU, so GELU runs as a
// separate in-place pass (kernels.h gelu_inplace) after the bias-fused GEMM.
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
  DeviceMemory weight;  // [out, in] of type wt
  DeviceMemory bias32;  // [out] fp32 (empty: no bias)
  DeviceMemory bias_t;  // [out] of type wt (16-bit types only), for GEMMs whose output has that type

  struct Folded {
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

// d [rows, N] (type dt) = a [rows, K] (type layer.wt) · Wᵀ + b. With `residual_gamma` (dt must be F32):
// d += γ ⊙ (a · Wᵀ + b).
void gemm(CudaContext& ctx, const CudaLinear& layer, const void* a, int64_t rows, void* d, DType dt,
          const float* residual_gamma = nullptr);

}  // namespace pixood::cuda
