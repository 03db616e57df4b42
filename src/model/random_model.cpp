// Random models for tests and benchmarks.
#include "model/random_model.h"

#include <cmath>

#include "core/check.h"
#include "model/np_synthetic.h"
#include "model/random_weights.h"
#include "pixood/numbers.h"

namespace pixood {

namespace {

Tensor random_matrix(Rng& rng, int64_t rows, int64_t cols, double sd) {
  Tensor t = Tensor::zeros(DType::F32, {rows, cols});
  float* v = t.mutable_data_as<float>();
  for (int64_t i = 0; i < t.numel(); ++i) v[i] = static_cast<float>(sd * rng.normal());
  return t;
}

}  // namespace

ArchConfig random_arch(const std::string& base, const ArchSizes& sizes, const std::string& what) {
  check_in_range(sizes.depth, what + ": option depth", 0, kMaxDepth);
  check_in_range(sizes.embed_dim, what + ": option embed_dim", 0, kMaxEmbedDim);
  check_in_range(sizes.heads, what + ": option heads", 0, kMaxEmbedDim);
  check_in_range(sizes.mlp, what + ": option mlp", 0, kMaxFfnHidden);
  ArchConfig arch = find_arch(base);
  if (sizes.depth > 0) arch.depth = sizes.depth;
  if (sizes.embed_dim > 0) arch.embed_dim = sizes.embed_dim;
  if (sizes.heads > 0) arch.heads = sizes.heads;
  if (sizes.mlp > 0) arch.ffn_hidden = sizes.mlp;
  PIXOOD_CHECK(arch.heads > 0 && arch.embed_dim % arch.heads == 0, "{}: option embed_dim {} is not divisible into {} heads",
               what, arch.embed_dim, arch.heads);
  PIXOOD_CHECK(arch.family != Family::DINOv3 || arch.head_dim() % 4 == 0,
               "{}: DINOv3 RoPE needs a head dim (option embed_dim / option heads) divisible by 4, got {}", what,
               arch.head_dim());
  if (arch.family == Family::DINOv3) arch.rope_periods = default_rope_periods(arch.rope_base, arch.head_dim());
  validate_arch(arch, what);
  check_random_checkpoint_size(arch, what);
  return arch;
}

namespace {

ArchConfig model_arch(const RandomModelSpec& spec) {
  const ArchSizes sizes{.depth = spec.depth, .embed_dim = spec.embed_dim, .heads = spec.heads, .mlp = spec.mlp};
  return random_arch(spec.arch, sizes, "random model");
}

}  // namespace

void check_random_model_spec(const RandomModelSpec& spec) {
  check_in_range(spec.classes, "random model: option classes", 2, kMaxClasses);
  check_in_range(spec.prototypes_per_class, "random model: option prototypes", 1, kMaxRandomPrototypes);
  check_in_range(spec.label, "random model: option label", 1, kMaxModelLabel);
  check_in_range(spec.np_grid, "random model: N-P grid", 2, 4000);
  PIXOOD_CHECK(spec.taps.size() <= static_cast<size_t>(kMaxDepth), "random model: option taps: {} taps (at most {})",
               spec.taps.size(), kMaxDepth);
  const ArchConfig arch = model_arch(spec);
  for (int t : spec.taps) {
    PIXOOD_CHECK(t >= 0 && t < arch.depth, "random model: option taps: block {} is out of range for a {}-block backbone "
                 "(0..{})", t, arch.depth, arch.depth - 1);
  }
  // The head: decoder (L·D)² + L·D·C, prototypes C·K·D, all float32.
  const uint64_t LD = taps_or_default(spec.taps, arch.depth).size() * static_cast<uint64_t>(arch.embed_dim);
  const uint64_t head = 4 * (LD * LD + LD * static_cast<uint64_t>(spec.classes) +
                             static_cast<uint64_t>(spec.classes) * static_cast<uint64_t>(spec.prototypes_per_class) *
                                 static_cast<uint64_t>(arch.embed_dim));
  PIXOOD_CHECK(head <= kMaxRandomCheckpointBytes,
               "random model: its decoder and prototypes would be {:.1f} GiB of float32, more than the {} GiB a random "
               "model may take",
               static_cast<double>(head) / (1 << 30), kMaxRandomCheckpointBytes >> 30);
}

PixoodFile make_random_model(const RandomModelSpec& spec) {
  check_random_model_spec(spec);
  const ArchConfig arch = model_arch(spec);
  PixoodFile m;
  m.backbone.arch = arch.name;
  m.backbone.embedded = make_random_checkpoint(arch, CheckpointLayout::Original, spec.seed);
  m.backbone.heads = arch.heads;
  m.backbone.taps = taps_or_default(spec.taps, arch.depth);
  m.label = spec.label;
  for (int c = 0; c < spec.classes; ++c) m.classes.push_back("class" + std::to_string(c));
  m.eval_classes = {0, 1};
  Rng rng(spec.seed ^ 0x5eedULL);
  const int64_t in = static_cast<int64_t>(m.backbone.taps.size()) * arch.embed_dim;
  // The original's decoder shape: L·D → L·D (GELU) → C.
  m.decoder.push_back({random_matrix(rng, in, in, 1.0 / std::sqrt(static_cast<double>(in))),
                       random_matrix(rng, in, 1, 0.1).reshaped({in}), true});
  m.decoder.push_back({random_matrix(rng, spec.classes, in, 4.0 / std::sqrt(static_cast<double>(in))),
                       random_matrix(rng, spec.classes, 1, 0.1).reshaped({spec.classes}), false});
  for (int c = 0; c < spec.classes; ++c) {
    m.prototypes.push_back(random_matrix(rng, spec.prototypes_per_class, arch.embed_dim, 1.0));
  }
  const NpTrainingData z = make_synthetic_np_training(spec.classes, 400, spec.seed);
  m.table_max_error = 1e-5;
  m.np = fit_np_model(z.logits.data(), z.sims.data(), z.labels.data(), z.n, spec.classes, spec.seed, spec.np_grid,
                      std::nullopt, m.table_max_error);
  m.provenance = {{"created_by", "pixood random-model"}, {"note", "random weights: shows the pipeline, detects nothing"},
                  {"seed", spec.seed}};
  return m;
}

}  // namespace pixood
