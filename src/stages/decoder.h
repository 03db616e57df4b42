// The decoder stage: a per-patch MLP (any number of Linear layers, GELU between them as the file says) from the
// concatenated tap features [P, L·D] to class logits [P, C].
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "backend/backend.h"

namespace pixood {

struct DecoderLayer {
  Tensor weight;  // [out, in] f32
  Tensor bias;    // [out] f32 (may be empty)
  bool gelu = false;  // exact-erf GELU after this layer
};

class DecoderStage {
 public:
  // Checks the chain of shapes (layer i's out = layer i+1's in); `input_dim` = L·D.
  DecoderStage(const std::vector<DecoderLayer>& layers, int64_t input_dim, Backend& backend, Precision precision);
  int64_t classes() const { return classes_; }
  // x [P, L·D] → logits [P, C]. Intermediate buffers are kept per row count.
  void forward(const float* x, int64_t rows, float* logits);

 private:
  Backend& backend_;
  std::vector<std::unique_ptr<PreparedLinear>> layers_;
  std::vector<bool> gelu_;
  int64_t classes_ = 0;
  std::vector<std::vector<float>> hidden_;
};

}  // namespace pixood
