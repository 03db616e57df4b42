// Deterministic random backbone checkpoints (same bytes on every platform): for tests, benchmarks and the demo,
// since no pretrained weights can be shipped.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "core/rng.h"
#include "core/tensor.h"
#include "model/weight_spec.h"

namespace pixood {

// A full checkpoint of `arch` in `layout` (every key of weight_spec, optional ones included), values scaled so
// activations stay O(1): Linear weights N(0, 1/fan_in), biases N(0, 0.1²), LayerNorm weights 1 + N(0, 0.1²),
// LayerScale U(0.5, 1.5) (or exactly `layer_scale` when > 0), tokens and position embeddings N(0, 0.5²).
// Refuses an architecture validate_arch refuses or one over kMaxRandomCheckpointBytes.
TensorMap make_random_checkpoint(const ArchConfig& arch, CheckpointLayout layout, uint64_t seed,
                                 float layer_scale = 0.0f);

// make_random_checkpoint written as safetensors, with pixood's backbone metadata (the head count: a reader cannot
// tell it from the tensors of a custom width) and `extra` metadata entries.
void write_random_checkpoint(const std::string& path, const ArchConfig& arch, CheckpointLayout layout, uint64_t seed,
                             float layer_scale = 0.0f, const std::map<std::string, std::string>& extra = {});

// What a random checkpoint may take: ViT-g (4.5 GB of float32) fits, ViT-7B does not; `--depth 100000` is refused
// before anything is allocated.
inline constexpr uint64_t kMaxRandomCheckpointBytes = uint64_t{8} << 30;
uint64_t random_checkpoint_bytes(const ArchConfig& arch);
// "<what>: D=.., depth .., MLP .. would be N GiB of float32 weights, more than ..." beyond the bound.
void check_random_checkpoint_size(const ArchConfig& arch, const std::string& what);

// n values scale · N(0, 1) in float, from Rng(seed): the random inputs of tests and benchmarks.
std::vector<float> normal_floats(size_t n, uint64_t seed, double scale = 1.0);

}  // namespace pixood
