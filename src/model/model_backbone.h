// The backbone a .pixood model uses (embedded in it or referenced beside it), loaded once for every caller: the
// library's Model, the baseline pipeline, export.
#pragma once
#include <string>

#include "model/arch.h"
#include "model/backbone_loader.h"

namespace pixood {

struct PixoodFile;

// How the loader reads the model's backbone: its recorded heads and position interpolation; a config.json beside
// a referenced checkpoint, none for embedded tensors.
BackboneLoadOptions model_backbone_options(const PixoodFile& model);
// The embedded tensors or the referenced checkpoint (resolved and its digest checked: resolve_backbone_path).
LoadedBackbone load_model_backbone(const std::string& model_path, const PixoodFile& model);
// Only its architecture (from the tensors' names and shapes; no weight is converted).
ArchConfig model_backbone_arch(const std::string& model_path, const PixoodFile& model);

}  // namespace pixood
