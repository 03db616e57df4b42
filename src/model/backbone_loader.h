// Loads a backbone checkpoint (original .pth or Hugging Face safetensors, recognised from content), works out its
// architecture from the file (or a named one), and returns weights checked against the spec.
#pragma once
#include <map>
#include <optional>
#include <string>

#include "model/weight_spec.h"
#include "pixood/backbone.h"

namespace pixood {

struct BackboneLoadOptions {
  std::string arch;        // torch-hub name (dinov2_vits14, ...); empty: from the file
  int heads = 0;           // 0: from the file (config.json beside it, its metadata, DINOv3 RoPE periods, a named arch)
  std::string heads_source;  // what `heads` came from, for messages ("" = option heads, the caller's)
  std::optional<PosInterp> pos_interp;  // DINOv2 override; unset: the file's reference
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
                                     const BackboneLoadOptions& options = {},
                                     const std::map<std::string, std::string>* metadata = nullptr);

// The safetensors metadata key under which pixood's writers record what the reader cannot tell from the tensors
// (the head count), as JSON in config.json's names: {"num_attention_heads": 2, ...}.
inline constexpr const char* kBackboneMetadataKey = "pixood_backbone";
std::string backbone_metadata(const ArchConfig& arch);

// What the public API reports about a loaded backbone.
BackboneInfo backbone_info(const LoadedBackbone& loaded);

// The architecture a checkpoint implies: named-arch defaults for its family and width, the file's own sizes,
// config.json values (heads, eps, RoPE base) when one sits beside it, pixood's metadata, then `options`; checked
// with validate_arch. A head count nothing states is a warning (a named width) or an Error.
ArchConfig resolve_arch(const TensorMap& tensors, const std::string& path, const BackboneLoadOptions& options,
                        const std::map<std::string, std::string>* metadata = nullptr);

}  // namespace pixood
