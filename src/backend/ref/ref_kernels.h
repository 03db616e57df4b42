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
void layer_norm(const float* x, int64_t rows, int64_t dim, const float* weight, const float* bias, float eps,
                float* y, int64_t y_stride);
void attention(const float* qkv, const AttentionShape& shape, float* out);
void swiglu(const float* x12, int64_t rows, int64_t hidden, float* out);
void min_sq_distance(const std::vector<Tensor>& classes, const float* e, int64_t rows, int64_t dim, int64_t e_stride,
                     float* out);
// Bilinear upsampling of each chosen class in double, then 1 − max; the class map by first arg-max + nearest.
void upsample_anomaly(const UpsampleTables& tables, const float* scores, int num_classes, std::span<const int> classes,
                      float* anomaly, float* per_class);
void class_map(const UpsampleTables& tables, const float* logits, int num_classes, uint8_t* out);

std::unique_ptr<Backend> make_backend();

}  // namespace pixood::ref
