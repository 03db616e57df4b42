// The CPU backend's kernels: oneDNN GEMMs (prepacked weights, fused epilogues) and Highway-vectorised loops
// with run-time ISA dispatch, so one binary runs on any x86-64 and uses AVX-512 / AMX where present.
#pragma once
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "backend/backend.h"

namespace pixood::cpu {

class CpuContext;

// oneDNN matmul with weights packed once; `precision` BF16 converts weights and activations to bf16
// (fp32 accumulation, fp32 output), or rounds them to bf16 for the fp32 matmul where oneDNN has no bf16 matmul.
// The per-row-count primitives live in the context.
std::unique_ptr<PreparedLinear> prepare_linear(const Tensor& weight, const Tensor& bias, Precision precision);
void linear(CpuContext& ctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
            const Epilogue& epilogue);

// Precision::INT8 (linear_int8.cpp): int8 weights per output channel, int8 tokens quantized per call, int32 products
// in oneDNN, the dequantizing epilogue in quantize.cpp. int8_products: the same blocks' integer products, for tests.
std::unique_ptr<PreparedLinear> prepare_linear_int8(const Tensor& weight, const Tensor& bias);
void linear_int8(CpuContext& ctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
                 const Epilogue& epilogue);
void int8_products(CpuContext& ctx, const PreparedLinear& layer, const float* x, int64_t rows, int32_t* acc);
int int8_weight_max_of(const PreparedLinear& layer);
// x [rows, K] → q [rows, K], scales [rows] (backend/int8.h; bit-exact with quantize_row_reference).
void quantize_rows(const float* x, int64_t rows, int64_t k, int8_t* q, float* scales);
// y [rows, N] = epilogue(acc · row_scales[m] · col_scales[n] + bias[n]); bias may be null.
void dequantize_rows(const int32_t* acc, int64_t rows, int64_t n, const float* row_scales, const float* col_scales,
                     const float* bias, const Epilogue& epilogue, float* y);

void layer_norm(const LayerNormArgs& args);
// fp32 attention (Highway); bf16: attention_bf16 (oneDNN, per-shape plans in the context).
void attention(const float* qkv, const AttentionShape& shape, float* out);
void attention_bf16(CpuContext& ctx, const float* qkv, const AttentionShape& shape, float* out);
// bf16 attention where oneDNN has no bf16 matmul (Bf16Path::Fp32Kernels, attention_bf16 calls it): the fp32 kernel
// on bf16-rounded q, k, v and probabilities.
void attention_bf16_on_fp32_kernels(const float* qkv, const AttentionShape& shape, float* out);
// Each row's first n of n_pad scores → softmax probabilities (padding → 0), rounded to bf16 into out
// ([rows, n_pad]); scores is overwritten (exponentials).
void softmax_rows_bf16(float* scores, int64_t rows, int64_t n, int64_t n_pad, uint16_t* out);
// out[i] = e^x[i] for x[i] ≤ 0 by the softmax's fast exp (fast_exp-inl.h: relative error ≤ 2e-7, 0 below −87).
void exp_nonpositive(const float* x, float* out, int64_t n);
void swiglu(const float* x12, int64_t rows, int64_t hidden, float* out);
// fp32 or bf16 by `precision` (bf16: prepare_prototypes_bf16).
std::unique_ptr<PreparedPrototypes> prepare_prototypes(const std::vector<Tensor>& classes, Precision precision);
void min_sq_distance(const PreparedPrototypes& prototypes, const MinSqDistanceArgs& args);
std::unique_ptr<PreparedPrototypes> prepare_prototypes_bf16(const std::vector<Tensor>& classes);
void min_sq_distance_bf16(CpuContext& ctx, const PreparedPrototypes& prototypes, const MinSqDistanceArgs& args);
// out[r · out_stride] = min over the row x[r · stride + 0 .. cols).
void row_min(const float* x, int64_t rows, int64_t cols, int64_t stride, float* out, int64_t out_stride);
// The fused upsample (separable bilinear, max over classes folded into the vertical pass; the scratch holds the
// horizontal pass) and the class map (the scratch holds the per-patch arg-max).
void upsample_anomaly(const UpsampleTables& tables, const UpsampleAnomalyArgs& args);
void class_map(const UpsampleTables& tables, const ClassMapArgs& args);

std::unique_ptr<Backend> make_backend();

}  // namespace pixood::cpu
