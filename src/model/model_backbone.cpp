// A model's backbone through the checkpoint loader.
#include "model/model_backbone.h"

#include "io/file_format.h"
#include "io/safetensors.h"
#include "model/pixood_file.h"

namespace pixood {

BackboneLoadOptions model_backbone_options(const PixoodFile& m) {
  BackboneLoadOptions bo;
  bo.heads = m.backbone.heads;
  bo.heads_source = "the model's backbone.heads";
  if (!m.backbone.pos_interp.empty()) bo.pos_interp = parse_pos_interp(m.backbone.pos_interp);
  bo.sibling_config = !m.backbone.path.empty();
  return bo;
}

LoadedBackbone load_model_backbone(const std::string& model_path, const PixoodFile& m) {
  if (m.backbone.path.empty())
    return load_backbone_tensors(m.backbone.embedded, model_path + " (embedded backbone)", "embedded",
                                 model_backbone_options(m));
  return load_backbone(resolve_backbone_path(model_path, m), model_backbone_options(m));
}

ArchConfig model_backbone_arch(const std::string& model_path, const PixoodFile& m) {
  if (m.backbone.path.empty())
    return resolve_arch(m.backbone.embedded, model_path + " (embedded backbone)", model_backbone_options(m));
  const std::string path = resolve_backbone_path(model_path, m);
  if (detect_file_format(path) == FileFormat::Safetensors)
    return resolve_arch(read_safetensors(path).tensors, path, model_backbone_options(m));
  return load_backbone(path, model_backbone_options(m)).weights.arch;
}

}  // namespace pixood
