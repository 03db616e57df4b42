// Decoder MLP forward.
#include "stages/decoder.h"

#include "core/check.h"

namespace pixood {

PreparedDecoder prepare_decoder(Backend& backend, const std::vector<DecoderLayer>& layers, int64_t input_dim,
                             Precision precision) {
  PIXOOD_CHECK(!layers.empty(), "decoder: no layers");
  PreparedDecoder m;
  m.input_dim = input_dim;
  int64_t in = input_dim;
  for (size_t i = 0; i < layers.size(); ++i) {
    const DecoderLayer& l = layers[i];
    PIXOOD_CHECK(l.weight.rank() == 2 && l.weight.dim(1) == in,
                 "decoder layer {}: weight has shape {}, expected [out, {}]", i, shape_str(l.weight.shape()), in);
    PIXOOD_CHECK(l.bias.empty() || l.bias.numel() == l.weight.dim(0), "decoder layer {}: bias has {} values, expected {}",
                 i, l.bias.numel(), l.weight.dim(0));
    m.layers.push_back(backend.prepare_linear(l.weight, l.bias, precision));
    m.bytes += m.layers.back()->bytes;
    m.gelu.push_back(l.gelu);
    in = l.weight.dim(0);
  }
  m.classes = in;
  return m;
}

DecoderPlan plan_decoder(Backend& backend, const PreparedDecoder& m, int64_t rows) {
  DecoderPlan p;
  p.rows = rows;
  for (size_t i = 0; i + 1 < m.layers.size(); ++i)
    p.hidden.push_back(backend.allocate(static_cast<size_t>(rows * m.layers[i]->out_features) * sizeof(float)));
  return p;
}

size_t DecoderPlan::bytes() const {
  size_t b = 0;
  for (const Buffer& h : hidden) b += h.bytes();
  return b;
}

void decoder_forward(Backend& backend, ExecContext& ctx, const PreparedDecoder& m, DecoderPlan& p, const float* x,
                     float* logits) {
  const float* in = x;
  for (size_t i = 0; i < m.layers.size(); ++i) {
    float* out = i + 1 == m.layers.size() ? logits : p.hidden[i].floats();
    backend.linear(ctx, *m.layers[i], in, p.rows, out, Epilogue{m.gelu[i] ? Epilogue::Kind::Gelu : Epilogue::Kind::None});
    in = out;
  }
}

}  // namespace pixood
