// The decoder stage: a per-patch MLP (any number of Linear layers, GELU between them as the file says) from the
// concatenated tap features [P, L·D] to class logits [P, C].
#pragma once
#include <memory>
#include <vector>

#include "backend/backend.h"
#include "model/decoder_layer.h"

namespace pixood {

struct PreparedDecoder {
  std::vector<std::unique_ptr<PreparedLinear>> layers;
  std::vector<bool> gelu;
  int64_t input_dim = 0, classes = 0;
  size_t bytes = 0;
};

// Checks the chain of shapes (layer i's out = layer i+1's in); `input_dim` = L·D.
PreparedDecoder prepare_decoder(Backend& backend, const std::vector<DecoderLayer>& layers, int64_t input_dim,
                             Precision precision);

struct DecoderPlan {
  int64_t rows = 0;
  std::vector<Buffer> hidden;  // [rows, width of layer i] for every layer but the last
  size_t bytes() const;
};

DecoderPlan plan_decoder(Backend& backend, const PreparedDecoder& model, int64_t rows);
// x [rows, L·D] → logits [rows, C] (backend memory).
void decoder_forward(Backend& backend, ExecContext& ctx, const PreparedDecoder& model, DecoderPlan& plan, const float* x,
                     float* logits);

}  // namespace pixood
