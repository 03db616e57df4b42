// `pixood random-backbone` and `pixood random-model` as library calls: files in the real formats with
// deterministic random weights (the demo's backbone; timing and smoke-test models).
#pragma once
#include <cstdint>
#include <string>

#include "model/random_model.h"

namespace pixood {

struct RandomBackboneSpec {
  std::string arch = "dinov2_vits14";  // base architecture: family, patch size, registers
  std::string layout = "original";     // original | hf
  int embed_dim = 0, depth = 0, heads = 0, mlp = 0;  // 0 = the architecture's
  float layer_scale = 0;               // 0 = random in [0.5, 1.5]
  float pos_scale = 1;                 // scale of the DINOv2 position embeddings
  uint64_t seed = 1;
};

struct RandomBackboneInfo {
  int embed_dim = 0, depth = 0, heads = 0, patch = 0;
};

// Throws for an unknown architecture, an unknown layout or sizes that do not fit together.
void check_random_backbone_spec(const RandomBackboneSpec& spec);
// Writes a safetensors checkpoint (after check_random_backbone_spec).
RandomBackboneInfo write_random_backbone(const RandomBackboneSpec& spec, const std::string& out);
// Writes a .pixood model (make_random_model) atomically.
void write_random_model(const RandomModelSpec& spec, const std::string& out);

}  // namespace pixood
