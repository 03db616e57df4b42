// Decoder MLP forward.
#include "stages/decoder.h"

#include "core/check.h"

namespace pixood {

DecoderStage::DecoderStage(const std::vector<DecoderLayer>& layers, int64_t input_dim, Backend& backend,
                           Precision precision)
    : backend_(backend) {
  PIXOOD_CHECK(!layers.empty(), "decoder: no layers");
  int64_t in = input_dim;
  for (size_t i = 0; i < layers.size(); ++i) {
    const DecoderLayer& l = layers[i];
    PIXOOD_CHECK(l.weight.rank() == 2 && l.weight.dim(1) == in,
                 "decoder layer {}: weight has shape {}, expected [out, {}]", i, shape_str(l.weight.shape()), in);
    PIXOOD_CHECK(l.bias.empty() || l.bias.numel() == l.weight.dim(0), "decoder layer {}: bias has {} values, expected {}",
                 i, l.bias.numel(), l.weight.dim(0));
    layers_.push_back(backend.prepare_linear(l.weight, l.bias, precision));
    gelu_.push_back(l.gelu);
    in = l.weight.dim(0);
  }
  classes_ = in;
  hidden_.resize(layers.size() - 1);
}

void DecoderStage::forward(const float* x, int64_t rows, float* logits) {
  const float* in = x;
  for (size_t i = 0; i < layers_.size(); ++i) {
    const bool last = i + 1 == layers_.size();
    float* out = logits;
    if (!last) {
      auto& h = hidden_[i];
      h.resize(static_cast<size_t>(rows * layers_[i]->out_features));
      out = h.data();
    }
    backend_.linear(*layers_[i], in, rows, out, Epilogue{gelu_[i] ? Epilogue::Kind::Gelu : Epilogue::Kind::None});
    in = out;
  }
}

}  // namespace pixood
