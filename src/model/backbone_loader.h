// Loads a backbone checkpoint (original .pth or Hugging Face safetensors, recognised from content), works out its
// architecture from the file (or a named one), and returns weights checked against the spec.
#pragma once
#include <string>

#include "model/weight_spec.h"
#include "pixood/backbone.h"

namespace pixood {

struct BackboneLoadOptions {
  std::string arch;        // torch-hub name (dinov2_vits14, ...); empty: from the file
  int heads = 0;           // 0: from config.json beside the file, else the named architecture of that width
  std::string pos_interp;  // override: scale_offset | size | size_antialias
  bool sibling_config = true;  // read config.json beside the checkpoint (off for embedded tensors)
};

struct LoadedBackbone {
  BackboneWeights weights;
  CheckpointLayout layout = CheckpointLayout::Original;
  std::string format;  // "pytorch" | "safetensors"
};

// Errors name the file and the key at fault (missing, extra, wrong shape or dtype, inconsistent --arch).
LoadedBackbone load_backbone(const std::string& path, const BackboneLoadOptions& options = {});
// The same from tensors already in memory (a backbone embedded in a model file); `name` is used in messages and
// to find a config.json beside it (none for embedded tensors: pass the heads in `options`).
LoadedBackbone load_backbone_tensors(const TensorMap& tensors, const std::string& name, std::string format,
                                     const BackboneLoadOptions& options = {});

// What the public API reports about a loaded backbone.
BackboneInfo backbone_info(const LoadedBackbone& loaded);

// The architecture a checkpoint implies: named-arch defaults for its family and width, the file's own sizes,
// config.json values (heads, eps, RoPE base) when one sits beside it, then `options`.
ArchConfig resolve_arch(const TensorMap& tensors, const std::string& path, const BackboneLoadOptions& options);

}  // namespace pixood
