// Backbone loading: format detection, architecture resolution, spec check.
#include "model/backbone_loader.h"

#include <fmt/format.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>

#include "core/check.h"
#include "core/finite.h"
#include "core/warn.h"
#include "io/file_format.h"
#include "io/json_file.h"
#include "io/pth.h"
#include "io/safetensors.h"

namespace pixood {

namespace {

// Hugging Face ships config.json next to model.safetensors; its values beat our defaults when present.
nlohmann::json sibling_config(const std::string& path) {
  const auto cfg = std::filesystem::path(path).parent_path() / "config.json";
  std::error_code ec;
  if (!std::filesystem::exists(cfg, ec)) return nlohmann::json::object();
  nlohmann::json j = read_json_file(cfg, "config.json beside the checkpoint");
  PIXOOD_CHECK(j.is_object(), "{}: expected a JSON object", cfg.string());
  return j;
}

// The architecture pixood's own writers record in the safetensors metadata (backbone_metadata), if any.
nlohmann::json recorded_arch(const std::map<std::string, std::string>* metadata, const std::string& path) {
  if (metadata == nullptr) return nlohmann::json::object();
  const auto it = metadata->find(kBackboneMetadataKey);
  if (it == metadata->end()) return nlohmann::json::object();
  nlohmann::json j = parse_json(it->second, fmt::format("{}: metadata '{}'", path, kBackboneMetadataKey));
  PIXOOD_CHECK(j.is_object(), "{}: metadata '{}' is not a JSON object", path, kBackboneMetadataKey);
  return j;
}

template <class T>
bool read_config(const nlohmann::json& cfg, const char* key, T& out, const std::string& where) {
  if (!cfg.is_object() || !cfg.contains(key) || cfg[key].is_null()) return false;
  out = json_as<T>(cfg[key], fmt::format("{}: key '{}'", where, key));
  return true;
}

// Where the head count came from, for the messages.
struct HeadsFrom {
  int heads = 0;
  std::string source;
};

// The head count of a checkpoint, from what states it (in this order): the caller (--heads, a model's
// backbone.heads), config.json beside the file, pixood's own metadata in the file, the DINOv3 RoPE periods (head
// width = 4 x their count), the named architecture of the same family and width. Anything else is refused: a wrong
// head count gives wrong features without any error.
HeadsFrom resolve_heads(const DetectedShape& s, const ArchConfig& named_or_default, bool named, bool sizes_match,
                        const nlohmann::json& cfg, const nlohmann::json& recorded, const BackboneLoadOptions& options,
                        const std::string& path) {
  HeadsFrom h;
  int v = 0;
  if (options.heads > 0) {
    h = {options.heads, options.heads_source.empty() ? std::string("option heads") : options.heads_source};
  } else if (read_config(cfg, "num_attention_heads", v, "config.json beside " + path)) {
    h = {v, "num_attention_heads in config.json beside it"};
  } else if (read_config(recorded, "num_attention_heads", v,
                         fmt::format("{}: metadata '{}'", path, kBackboneMetadataKey))) {
    h = {v, fmt::format("the file's '{}' metadata", kBackboneMetadataKey)};
  } else if (s.rope_periods > 0) {
    const int head_dim = 4 * s.rope_periods;
    PIXOOD_CHECK(s.embed_dim % head_dim == 0,
                 "{}: rope_embed.periods has {} values, a head width of {}, which does not divide the width {}", path,
                 s.rope_periods, head_dim, s.embed_dim);
    h = {s.embed_dim / head_dim, fmt::format("rope_embed.periods ({} values: head width {})", s.rope_periods, head_dim)};
  } else if (named) {
    h = {named_or_default.heads, named_or_default.name + " (the named architecture of this width)"};
    if (!sizes_match) {
      warn(fmt::format("{}: the file does not say how many attention heads it has; using {}, as {} of the same width "
                       "(pass option heads, or put a config.json with num_attention_heads beside it)",
                       path, h.heads, named_or_default.name));
    }
  } else {
    fail("{}: cannot tell the attention heads of this width-{} {} checkpoint (no named architecture has that width, "
         "and no config.json beside it or metadata in it says): pass option heads N",
         path, s.embed_dim, name(s.family));
  }
  PIXOOD_CHECK(h.heads > 0 && h.heads <= s.embed_dim && s.embed_dim % h.heads == 0,
               "{}: width {} is not divisible into {} heads (from {})", path, s.embed_dim, h.heads, h.source);
  if (s.rope_periods > 0) {
    PIXOOD_CHECK(s.embed_dim / h.heads == 4 * s.rope_periods,
                 "{}: {} heads (from {}) give a head width of {}, but rope_embed.periods has {} values, a head width of "
                 "{} ({} heads)",
                 path, h.heads, h.source, s.embed_dim / h.heads, s.rope_periods, 4 * s.rope_periods,
                 s.embed_dim / (4 * s.rope_periods));
  }
  return h;
}

}  // namespace

ArchConfig resolve_arch(const TensorMap& tensors, const std::string& path, const BackboneLoadOptions& options,
                        const std::map<std::string, std::string>* metadata) {
  const DetectedShape s = detect_shape(tensors, path);
  ArchConfig a;
  bool named = true, sizes_match = true;
  if (!options.arch.empty()) {
    a = find_arch(options.arch);
    PIXOOD_CHECK(a.family == s.family, "option arch {} is a {} architecture but {} holds a {} backbone", options.arch,
                 name(a.family), path, name(s.family));
    PIXOOD_CHECK(a.embed_dim == s.embed_dim, "option arch {} has width {} but {} holds width {}", options.arch,
                 a.embed_dim, path, s.embed_dim);
  } else {
    auto found = find_arch_by_shape(s.family, s.embed_dim, s.ffn);
    named = found.has_value();
    if (named) {
      a = *found;
      if (s.registers && s.family == Family::DINOv2) a = find_arch(a.name + "_reg");
    } else {
      a = find_arch(s.family == Family::DINOv2 ? "dinov2_vits14" : "dinov3_vits16");
    }
    a.embed_dim = s.embed_dim;
    a.depth = s.depth;
    a.ffn = s.ffn;
    a.registers = s.registers;
    sizes_match = named && found->depth == s.depth && found->ffn_hidden == s.ffn_hidden && found->patch == s.patch &&
                  (s.family == Family::DINOv3 || found->pos_grid == s.pos_grid);
  }
  const std::string named_name = a.name;
  if (!sizes_match) a.name = fmt::format("custom {} (D={}, depth {})", name(s.family), s.embed_dim, s.depth);
  // Sizes the file states always win over the named defaults (they are checked against the spec next).
  a.patch = s.patch;
  a.ffn_hidden = s.ffn_hidden;
  if (s.family == Family::DINOv2) a.pos_grid = s.pos_grid;

  const nlohmann::json cfg = options.sibling_config ? sibling_config(path) : nlohmann::json::object();
  const std::string cfg_where = "config.json beside " + path;
  ArchConfig like = a;
  like.name = named_name;
  a.heads = resolve_heads(s, like, named, sizes_match || !options.arch.empty(), cfg, recorded_arch(metadata, path),
                          options, path)
                .heads;
  double eps = a.ln_eps;
  read_config(cfg, "layer_norm_eps", eps, cfg_where);
  a.ln_eps = static_cast<float>(eps);
  read_config(cfg, "rope_theta", a.rope_base, cfg_where);

  if (s.family == Family::DINOv2) {
    if (s.layout == CheckpointLayout::HuggingFace) {
      // transformers: Dinov2Model resamples to size without antialias; Dinov2WithRegisters with it.
      a.pos_interp = s.registers ? PosInterp::SizeAntialias : PosInterp::Size;
      a.interp_offset = 0.0;
    } else {
      a.pos_interp = s.registers ? PosInterp::SizeAntialias : PosInterp::ScaleOffset;
      a.interp_offset = s.registers ? 0.0 : 0.1;
    }
    if (const std::optional<PosInterp> p = options.pos_interp) {
      a.pos_interp = *p;
      a.interp_offset = *p == PosInterp::ScaleOffset ? 0.1 : 0.0;
    }
  } else {
    PIXOOD_CHECK(a.head_dim() % 4 == 0, "{}: DINOv3 RoPE needs a head width divisible by 4, got {} (D {} / {} heads)",
                 path, a.head_dim(), a.embed_dim, a.heads);
    a.rope_periods = default_rope_periods(a.rope_base, a.head_dim());  // replaced by the file's when it has them
  }
  validate_arch(a, path);
  return a;
}

LoadedBackbone load_backbone(const std::string& path, const BackboneLoadOptions& options) {
  const FileFormat format = detect_file_format(path);
  TensorMap tensors;
  std::map<std::string, std::string> metadata;
  std::string name;
  if (format == FileFormat::Safetensors) {
    SafetensorsFile f = read_safetensors(path);
    tensors = std::move(f.tensors);
    metadata = std::move(f.metadata);
    name = "safetensors";
  } else if (format == FileFormat::PyTorchZip || format == FileFormat::PyTorchLegacy) {
    tensors = read_pth(path);
    name = "pytorch";
  } else {
    fail("{}: not a backbone checkpoint (expected a PyTorch .pth zip or a safetensors file)", path);
  }
  return load_backbone_tensors(tensors, path, name, options, &metadata);
}

BackboneInfo backbone_info(const LoadedBackbone& loaded) {
  const ArchConfig& a = loaded.weights.arch;
  BackboneInfo i;
  i.arch = a.name;
  i.family = a.family;
  i.format = loaded.format;
  i.layout = std::string(layout_name(loaded.layout));
  if (a.family == Family::DINOv2) i.pos_interp = a.pos_interp;
  i.embed_dim = a.embed_dim;
  i.depth = a.depth;
  i.heads = a.heads;
  i.patch = a.patch;
  i.registers = a.registers;
  i.ln_eps = a.ln_eps;
  return i;
}

LoadedBackbone load_backbone_tensors(const TensorMap& tensors, const std::string& name, std::string format,
                                     const BackboneLoadOptions& options,
                                     const std::map<std::string, std::string>* metadata) {
  LoadedBackbone out;
  out.format = std::move(format);
  const ArchConfig arch = resolve_arch(tensors, name, options, metadata);
  for (const auto& [key, t] : tensors) check_weight_values(t, key, name);
  out.layout = detect_shape(tensors, name).layout;
  out.weights = map_weights(tensors, arch, out.layout, name);
  validate_arch(out.weights.arch, name);  // again: the RoPE periods are now the file's
  return out;
}

std::string backbone_metadata(const ArchConfig& arch) {
  return nlohmann::json{{"num_attention_heads", arch.heads}, {"hidden_size", arch.embed_dim},
                        {"num_hidden_layers", arch.depth}, {"patch_size", arch.patch}}
      .dump();
}

}  // namespace pixood
