// The reference kernels: plain loops with double accumulation. The oracle for every other backend; never optimised.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "backend/backend.h"
#include "backend/int8.h"

namespace pixood::ref {

double gelu_erf(double x);
void linear(const float* weight, const float* bias, int64_t out_features, int64_t in_features, const float* x,
            int64_t rows, float* y, const Epilogue& epilogue);
// Precision::INT8 (backend/int8.h): each row quantized, int32 products (exact, in int64), dequantized and the
// epilogue applied in double. `acc` (null = not wanted) receives the integer products [rows, N].
void linear_int8(const Int8Weights& weights, const float* bias, const float* x, int64_t rows, float* y,
                 const Epilogue& epilogue, int32_t* acc = nullptr);
void layer_norm(const LayerNormArgs& args);
void attention(const float* qkv, const AttentionShape& shape, float* out);
void swiglu(const float* x12, int64_t rows, int64_t hidden, float* out);
// classes: [K_c, dim] f32 each.
void min_sq_distance(const std::vector<Tensor>& classes, int64_t dim, const MinSqDistanceArgs& args);
// Bilinear upsampling of each chosen class in double, then 1 − max (no scratch); the class map by first arg-max +
// nearest (no scratch).
void upsample_anomaly(const UpsampleTables& tables, const UpsampleAnomalyArgs& args);
void class_map(const UpsampleTables& tables, const ClassMapArgs& args);

std::unique_ptr<Backend> make_backend();

}  // namespace pixood::ref
