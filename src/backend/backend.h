// The backend interface: the short, fixed list of kernels the stages are written in. Stages own the algorithm
// (shapes, checks, layer loop); a backend owns only the arithmetic. `ref` is the oracle every other backend is
// tested against.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/tensor.h"

namespace pixood {

enum class Precision { F32, BF16 };
std::string_view precision_name(Precision precision);
// "fp32" | "bf16"; throws pixood::Error naming the option otherwise.
Precision precision_from_name(std::string_view name);

// A Linear layer's weights after Backend::prepare_linear: packed / converted as the backend likes.
class PreparedLinear {
 public:
  virtual ~PreparedLinear() = default;
  int64_t in_features = 0;
  int64_t out_features = 0;
  Precision precision = Precision::F32;
};

// Per-class prototype sets after Backend::prepare_prototypes.
class PreparedPrototypes {
 public:
  virtual ~PreparedPrototypes() = default;
  int64_t dim = 0;
  std::vector<int64_t> counts;  // prototypes per class
  Precision precision = Precision::F32;
};

// What linear() does after y = x·Wᵀ + b.
struct Epilogue {
  enum class Kind {
    None,
    Gelu,            // y = gelu_erf(y)
    ScaledResidual,  // y = y_before + gamma ⊙ (x·Wᵀ + b): y holds the residual stream on entry
  };
  Kind kind = Kind::None;
  const float* gamma = nullptr;  // [N], ScaledResidual only
};

// Multi-head self-attention over a packed qkv buffer.
struct AttentionShape {
  int64_t tokens = 0;
  int heads = 0;
  int head_dim = 0;
  // 2-D RoPE (DINOv3): per patch token p, cos/sin [P, head_dim] with P = tokens - prefix; the first `prefix`
  // tokens (cls + registers) are not rotated. Null for no RoPE.
  const float* rope_cos = nullptr;
  const float* rope_sin = nullptr;
  int64_t prefix = 0;
  // BF16: q·kᵀ and p·v in bf16 with fp32 accumulation; the softmax stays fp32.
  Precision precision = Precision::F32;
};

class Backend {
 public:
  virtual ~Backend() = default;
  virtual std::string_view name() const = 0;
  virtual bool supports(Precision precision) const = 0;

  // weight [N, K] f32, bias [N] f32 or empty.
  virtual std::unique_ptr<PreparedLinear> prepare_linear(const Tensor& weight, const Tensor& bias,
                                                         Precision precision) = 0;
  // x [M, K] f32 → y [M, N] f32, with the epilogue.
  virtual void linear(const PreparedLinear& layer, const float* x, int64_t rows, float* y,
                      const Epilogue& epilogue) = 0;
  // Row-wise LayerNorm (biased variance): y = (x − μ)/√(σ² + eps)·w + b; x [M, D] contiguous, row m of y at
  // y + m·y_stride (y_stride ≥ D; y may alias x when y_stride = D).
  virtual void layer_norm(const float* x, int64_t rows, int64_t dim, const float* weight, const float* bias,
                          float eps, float* y, int64_t y_stride) = 0;
  // qkv [N, 3·H·d] (q | k | v, each head-major) → out [N, H·d]: softmax(q·kᵀ/√d)·v per head.
  virtual void attention(const float* qkv, const AttentionShape& shape, float* out) = 0;
  // SwiGLU gate: x12 [M, 2H] → out [M, H] = silu(x12[:, :H]) ⊙ x12[:, H:].
  virtual void swiglu(const float* x12, int64_t rows, int64_t hidden, float* out) = 0;

  // One [K_c, D] f32 tensor per class (K_c ≥ 1).
  virtual std::unique_ptr<PreparedPrototypes> prepare_prototypes(const std::vector<Tensor>& classes,
                                                                 Precision precision) = 0;
  // e [P, D] (row p at e + p·e_stride) → out [P, C]: min over class c's prototypes of ‖e − μ‖², clamped at 0.
  // Never holds a P × ΣK matrix.
  virtual void min_sq_distance(const PreparedPrototypes& prototypes, const float* e, int64_t rows, int64_t e_stride,
                               float* out) = 0;
};

// "ref" (plain loops, double accumulation) or "cpu" (oneDNN GEMMs, vectorised kernels).
std::unique_ptr<Backend> create_backend(std::string_view name);

}  // namespace pixood
