// Decoder training: MLP forward/backward on the batch's patches, per-frame upsampling and cross-entropy, AdamW.
#include "fit/decoder_fit.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "core/check.h"
#include "core/rng.h"

namespace pixood {

std::vector<MlpShape> original_decoder_shape(int64_t input_dim, int classes) {
  return {{input_dim, input_dim, true}, {input_dim, classes, false}};
}

template <class T>
Mlp<T>::Mlp(std::vector<MlpShape> layer_shapes) : shapes(std::move(layer_shapes)) {
  PIXOOD_CHECK(!shapes.empty(), "decoder: no layers");
  for (size_t l = 0; l < shapes.size(); ++l) {
    const MlpShape& s = shapes[l];
    PIXOOD_CHECK(s.in > 0 && s.out > 0, "decoder layer {}: sizes {} -> {}", l, s.in, s.out);
    PIXOOD_CHECK(l == 0 || shapes[l - 1].out == s.in, "decoder layer {} takes {} inputs, layer {} gives {}", l, s.in,
                 l - 1, shapes[l - 1].out);
    weight.emplace_back(static_cast<size_t>(s.out * s.in), T(0));
    bias.emplace_back(static_cast<size_t>(s.out), T(0));
  }
}

void init_mlp_default(Mlp<float>& net, uint64_t seed) {
  Rng rng(seed);
  for (size_t l = 0; l < net.shapes.size(); ++l) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(net.shapes[l].in));
    for (float& w : net.weight[l]) w = static_cast<float>((2 * rng.uniform() - 1) * bound);
    for (float& b : net.bias[l]) b = static_cast<float>((2 * rng.uniform() - 1) * bound);
  }
}

std::vector<DecoderLayer> mlp_to_layers(const Mlp<float>& net) {
  std::vector<DecoderLayer> out;
  for (size_t l = 0; l < net.shapes.size(); ++l) {
    const MlpShape& s = net.shapes[l];
    DecoderLayer d;
    d.weight = Tensor::from_f32({s.out, s.in}, net.weight[l]);
    d.bias = Tensor::from_f32({s.out}, net.bias[l]);
    d.gelu = s.gelu;
    out.push_back(std::move(d));
  }
  return out;
}

template <class T>
CrossEntropySum mlp_batch_loss(const Mlp<T>& net, std::span<const SegFrame<T>> frames, MlpWorkspace<T>& ws,
                               bool backward) {
  const size_t layers = net.shapes.size();
  const int64_t in = net.input_dim(), C = net.classes();
  int64_t rows = 0, valid = 0;
  for (const SegFrame<T>& f : frames) {
    PIXOOD_CHECK(f.grid_h > 0 && f.grid_w > 0 && f.height >= f.grid_h && f.width >= f.grid_w,
                 "decoder batch: frame of grid {}x{} with labels {}x{}", f.grid_w, f.grid_h, f.width, f.height);
    rows += static_cast<int64_t>(f.grid_h) * f.grid_w;
    const int64_t pixels = static_cast<int64_t>(f.height) * f.width;
    valid += pixels - std::count(f.labels, f.labels + pixels, kIgnoreLabel);
  }
  ws.input.resize(static_cast<size_t>(rows * in));
  int64_t at = 0;
  for (const SegFrame<T>& f : frames) {
    const int64_t n = static_cast<int64_t>(f.grid_h) * f.grid_w * in;
    std::copy(f.features, f.features + n, ws.input.begin() + at);
    at += n;
  }
  ws.pre.resize(layers);
  ws.post.resize(layers);
  const T* x = ws.input.data();
  for (size_t l = 0; l < layers; ++l) {
    const MlpShape& s = net.shapes[l];
    ws.pre[l].resize(static_cast<size_t>(rows * s.out));
    linear_forward<T>(x, rows, s.in, net.weight[l].data(), net.bias[l].data(), s.out, ws.pre[l].data());
    if (s.gelu) {
      ws.post[l].resize(ws.pre[l].size());
      gelu_forward<T>(ws.pre[l].data(), rows * s.out, ws.post[l].data());
      x = ws.post[l].data();
    } else {
      x = ws.pre[l].data();
    }
  }
  const T* logits = x;  // [rows, C]
  const double scale = valid > 0 ? 1.0 / static_cast<double>(valid) : 0.0;
  if (backward) ws.delta.assign(static_cast<size_t>(rows * C), T(0));
  CrossEntropySum total;
  int64_t row0 = 0;
  for (const SegFrame<T>& f : frames) {
    const std::array<int, 4> key = {f.grid_h, f.grid_w, f.height, f.width};
    auto it = ws.upsamplers.find(key);
    if (it == ws.upsamplers.end())
      it = ws.upsamplers.emplace(key, BilinearUpsampler(f.grid_h, f.grid_w, f.height, f.width)).first;
    const int64_t pixels = static_cast<int64_t>(f.height) * f.width;
    ws.pixels.resize(static_cast<size_t>(pixels * C));
    it->second.template forward<T>(logits + row0 * C, static_cast<int>(C), ws.pixels.data(), ws.scratch);
    // The gradient overwrites the upsampled logits in place.
    const CrossEntropySum s = cross_entropy<T>(ws.pixels.data(), f.labels, pixels, static_cast<int>(C),
                                               backward ? ws.pixels.data() : nullptr, scale);
    total.loss += s.loss;
    total.valid += s.valid;
    if (backward) it->second.template backward<T>(ws.pixels.data(), static_cast<int>(C), ws.delta.data() + row0 * C, ws.scratch);
    row0 += static_cast<int64_t>(f.grid_h) * f.grid_w;
  }
  if (total.valid > 0) total.loss /= static_cast<double>(total.valid);
  if (!backward) return total;

  ws.grad_w.resize(layers);
  ws.grad_b.resize(layers);
  for (size_t l = layers; l-- > 0;) {
    const MlpShape& s = net.shapes[l];
    const T* layer_in = l == 0 ? ws.input.data() : (net.shapes[l - 1].gelu ? ws.post[l - 1] : ws.pre[l - 1]).data();
    ws.grad_w[l].resize(static_cast<size_t>(s.out * s.in));
    ws.grad_b[l].resize(static_cast<size_t>(s.out));
    T* dx = nullptr;
    if (l > 0) {
      ws.delta_next.resize(static_cast<size_t>(rows * s.in));
      dx = ws.delta_next.data();
    }
    linear_backward<T>(layer_in, ws.delta.data(), rows, s.in, net.weight[l].data(), s.out, ws.grad_w[l].data(),
                       ws.grad_b[l].data(), dx);
    if (l > 0) {
      if (net.shapes[l - 1].gelu) gelu_backward<T>(ws.pre[l - 1].data(), dx, rows * s.in, dx);
      std::swap(ws.delta, ws.delta_next);
    }
  }
  return total;
}

DecoderFitResult train_decoder(size_t frames, const TrainFrameSource& source, int64_t input_dim, int classes,
                               const DecoderTrainOptions& o, const FitProgress& progress) {
  PIXOOD_CHECK(frames > 0, "decoder training: no frames");
  PIXOOD_CHECK(o.epochs >= 0 && o.batch > 0, "decoder training: epochs {} and batch {} must be >= 0 and > 0",
               o.epochs, o.batch);
  Mlp<float> net(original_decoder_shape(input_dim, classes));
  init_mlp_default(net, o.seed);
  std::vector<int64_t> sizes;
  for (size_t l = 0; l < net.shapes.size(); ++l) {
    sizes.push_back(static_cast<int64_t>(net.weight[l].size()));
    sizes.push_back(static_cast<int64_t>(net.bias[l].size()));
  }
  AdamWConfig cfg;
  cfg.weight_decay = o.weight_decay;
  AdamW opt(cfg, sizes);
  MlpWorkspace<float> ws;
  Rng rng(o.seed ^ 0xdec0de5ULL);
  std::vector<size_t> order(frames);
  std::iota(order.begin(), order.end(), size_t{0});
  const size_t batches = (frames + static_cast<size_t>(o.batch) - 1) / static_cast<size_t>(o.batch);
  DecoderFitResult result;
  const int64_t total_steps = static_cast<int64_t>(batches) * o.epochs;
  for (int epoch = 0; epoch < o.epochs; ++epoch) {
    seeded_shuffle(order, rng);
    double epoch_loss = 0;
    int64_t counted = 0;
    for (size_t b = 0; b < batches; ++b) {
      std::vector<TrainFrame> loaded;
      std::vector<SegFrame<float>> batch;
      for (size_t k = b * static_cast<size_t>(o.batch); k < std::min(frames, (b + 1) * static_cast<size_t>(o.batch));
           ++k) {
        loaded.push_back(source(order[k]));
        const TrainFrame& t = loaded.back();
        PIXOOD_CHECK(t.features.rank() == 3 && t.features.dim(2) == input_dim && t.labels.rank() == 2,
                     "decoder training: frame {} has features {} (expected [h, w, {}]) and labels {}", order[k],
                     shape_str(t.features.shape()), input_dim, shape_str(t.labels.shape()));
      }
      for (const TrainFrame& t : loaded) {
        batch.push_back({t.features.data_as<float>(), static_cast<int>(t.features.dim(0)),
                         static_cast<int>(t.features.dim(1)), t.labels.data_as<uint8_t>(),
                         static_cast<int>(t.labels.dim(0)), static_cast<int>(t.labels.dim(1))});
      }
      const CrossEntropySum s = mlp_batch_loss<float>(net, batch, ws, true);
      if (s.valid > 0) {
        std::vector<float*> params;
        std::vector<const float*> grads;
        for (size_t l = 0; l < net.shapes.size(); ++l) {
          params.push_back(net.weight[l].data());
          params.push_back(net.bias[l].data());
          grads.push_back(ws.grad_w[l].data());
          grads.push_back(ws.grad_b[l].data());
        }
        opt.step(params, grads, o.lr);
        PIXOOD_CHECK(std::isfinite(s.loss), "decoder training: the loss became {} at epoch {}", s.loss, epoch);
        epoch_loss += s.loss;
        ++counted;
        ++result.steps;
      }
      if (progress) {
        progress(static_cast<int64_t>(epoch) * static_cast<int64_t>(batches) + static_cast<int64_t>(b) + 1,
                 total_steps, fmt::format("epoch {}/{} loss {:.4f}", epoch + 1, o.epochs, s.loss));
      }
    }
    result.epoch_loss.push_back(counted > 0 ? epoch_loss / static_cast<double>(counted) : 0.0);
  }
  result.layers = mlp_to_layers(net);
  return result;
}

template struct Mlp<float>;
template struct Mlp<double>;
template CrossEntropySum mlp_batch_loss<float>(const Mlp<float>&, std::span<const SegFrame<float>>,
                                               MlpWorkspace<float>&, bool);
template CrossEntropySum mlp_batch_loss<double>(const Mlp<double>&, std::span<const SegFrame<double>>,
                                                MlpWorkspace<double>&, bool);

}  // namespace pixood
