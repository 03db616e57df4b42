// Deterministic random checkpoints following the weight spec.
#include "model/random_weights.h"

#include <cmath>
#include <numbers>

#include "core/check.h"
#include "io/safetensors.h"
#include "model/backbone_loader.h"

namespace pixood {

std::vector<float> normal_floats(size_t n, uint64_t seed, double scale) {
  Rng rng(seed);
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(scale * rng.normal());
  return v;
}

namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

}  // namespace

uint64_t random_checkpoint_bytes(const ArchConfig& arch) {
  uint64_t n = 0;
  for (const WeightSpecEntry& e : weight_spec(arch, CheckpointLayout::Original))
    n += static_cast<uint64_t>(shape_numel(e.shape)) * sizeof(float);
  return n;
}

void check_random_checkpoint_size(const ArchConfig& arch, const std::string& what) {
  const uint64_t bytes = random_checkpoint_bytes(arch);
  PIXOOD_CHECK(bytes <= kMaxRandomCheckpointBytes,
               "{}: D={}, depth {}, MLP {} would be {:.1f} GiB of float32 weights, more than the {} GiB a random "
               "checkpoint may take",
               what, arch.embed_dim, arch.depth, arch.ffn_hidden, static_cast<double>(bytes) / (1 << 30),
               kMaxRandomCheckpointBytes >> 30);
}

TensorMap make_random_checkpoint(const ArchConfig& arch, CheckpointLayout layout, uint64_t seed, float layer_scale) {
  validate_arch(arch, "random checkpoint");
  check_random_checkpoint_size(arch, "random checkpoint");
  TensorMap out;
  Rng rng(seed);
  for (const WeightSpecEntry& e : weight_spec(arch, layout)) {
    Tensor t = Tensor::zeros(DType::F32, e.shape);
    float* v = t.mutable_data_as<float>();
    const int64_t n = t.numel();
    const std::string& k = e.name;
    if (ends_with(k, "rope_embed.periods")) {
      const std::vector<float> p = default_rope_periods(arch.rope_base, arch.head_dim());
      std::copy(p.begin(), p.end(), v);
    } else if (ends_with(k, "bias_mask")) {
      for (int64_t i = 0; i < n; ++i) v[i] = (i >= n / 3 && i < 2 * n / 3) ? 0.0f : 1.0f;
    } else if (contains(k, "norm") && ends_with(k, "weight")) {
      for (int64_t i = 0; i < n; ++i) v[i] = static_cast<float>(1.0 + 0.1 * rng.normal());
    } else if (contains(k, "gamma") || contains(k, "lambda1")) {
      for (int64_t i = 0; i < n; ++i) v[i] = layer_scale > 0 ? layer_scale : static_cast<float>(0.5 + rng.uniform());
    } else if (ends_with(k, "bias")) {
      for (int64_t i = 0; i < n; ++i) v[i] = static_cast<float>(0.1 * rng.normal());
    } else if (ends_with(k, "weight") && e.shape.size() >= 2) {
      const double fan_in = static_cast<double>(n / e.shape[0]);
      const double sd = 1.0 / std::sqrt(fan_in);
      for (int64_t i = 0; i < n; ++i) v[i] = static_cast<float>(sd * rng.normal());
    } else {  // cls / register / mask tokens, position embeddings
      for (int64_t i = 0; i < n; ++i) v[i] = static_cast<float>(0.5 * rng.normal());
    }
    out.emplace(k, std::move(t));
  }
  return out;
}

}  // namespace pixood

namespace pixood {

void write_random_checkpoint(const std::string& path, const ArchConfig& arch, CheckpointLayout layout, uint64_t seed,
                             float layer_scale, const std::map<std::string, std::string>& extra) {
  std::map<std::string, std::string> metadata = extra;
  metadata[kBackboneMetadataKey] = backbone_metadata(arch);
  write_safetensors(path, make_random_checkpoint(arch, layout, seed, layer_scale), metadata);
}

}  // namespace pixood
