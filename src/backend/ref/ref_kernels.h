// The reference kernels: plain loops with double accumulation. The oracle for every other backend; never optimised.
#pragma once
#include <cstdint>
#include <span>
#include <vector>

#include "backend/backend.h"

namespace pixood::ref {

double gelu_erf(double x);
void linear(const float* weight, const float* bias, int64_t out_features, int64_t in_features, const float* x,
            int64_t rows, float* y, const Epilogue& epilogue);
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
