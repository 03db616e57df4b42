// Backbone loading: format detection, architecture resolution, spec check.
#include "model/backbone_loader.h"

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/check.h"
#include "core/finite.h"
#include "io/file_format.h"
#include "io/pth.h"
#include "io/safetensors.h"

namespace pixood {

namespace {

// Hugging Face ships config.json next to model.safetensors; its values beat our defaults when present.
nlohmann::json sibling_config(const std::string& path) {
  const auto cfg = std::filesystem::path(path).parent_path() / "config.json";
  if (!std::filesystem::is_regular_file(cfg)) return nlohmann::json::object();
  std::ifstream f(cfg);
  try {
    nlohmann::json j = nlohmann::json::parse(f);
    PIXOOD_CHECK(j.is_object(), "{}: expected a JSON object", cfg.string());
    return j;
  } catch (const nlohmann::json::exception& e) {
    fail("{}: not valid JSON ({})", cfg.string(), e.what());
  }
}

template <class T>
void read_config(const nlohmann::json& cfg, const char* key, T& out, const std::string& path) {
  if (!cfg.contains(key) || cfg[key].is_null()) return;
  try {
    out = cfg[key].get<T>();
  } catch (const nlohmann::json::exception&) {
    fail("config.json beside {}: key '{}' has the wrong type", path, key);
  }
}

}  // namespace

ArchConfig resolve_arch(const TensorMap& tensors, const std::string& path, const BackboneLoadOptions& options) {
  const DetectedShape s = detect_shape(tensors, path);
  ArchConfig a;
  if (!options.arch.empty()) {
    a = find_arch(options.arch);
    PIXOOD_CHECK(a.family == s.family, "--arch {} is a {} architecture but {} holds a {} backbone", options.arch,
                 family_name(a.family), path, family_name(s.family));
    PIXOOD_CHECK(a.embed_dim == s.embed_dim, "--arch {} has width {} but {} holds width {}", options.arch,
                 a.embed_dim, path, s.embed_dim);
  } else {
    auto named = find_arch_by_shape(s.family, s.embed_dim, s.ffn);
    if (named) {
      a = *named;
      if (s.registers && s.family == Family::DINOv2) a = find_arch(a.name + "_reg");
    } else {
      a = find_arch(s.family == Family::DINOv2 ? "dinov2_vits14" : "dinov3_vits16");
      a.name = "custom";
      a.heads = s.embed_dim % 64 == 0 ? s.embed_dim / 64 : 1;
    }
    a.embed_dim = s.embed_dim;
    a.depth = s.depth;
    a.ffn = s.ffn;
    a.registers = s.registers;
    const bool sizes_match = named && named->depth == s.depth && named->ffn_hidden == s.ffn_hidden &&
                             named->patch == s.patch && (s.family == Family::DINOv3 || named->pos_grid == s.pos_grid);
    if (!sizes_match) a.name = fmt::format("custom {} (D={}, depth {})", family_name(s.family), s.embed_dim, s.depth);
  }
  // Sizes the file states always win over the named defaults (they are checked against the spec next).
  a.patch = s.patch;
  a.ffn_hidden = s.ffn_hidden;
  if (s.family == Family::DINOv2) a.pos_grid = s.pos_grid;

  const nlohmann::json cfg = options.sibling_config ? sibling_config(path) : nlohmann::json::object();
  read_config(cfg, "num_attention_heads", a.heads, path);
  double eps = a.ln_eps;
  read_config(cfg, "layer_norm_eps", eps, path);
  a.ln_eps = static_cast<float>(eps);
  read_config(cfg, "rope_theta", a.rope_base, path);
  if (options.heads > 0) a.heads = options.heads;
  PIXOOD_CHECK(a.heads > 0 && a.embed_dim % a.heads == 0, "{}: width {} is not divisible into {} heads", path,
               a.embed_dim, a.heads);

  if (s.family == Family::DINOv2) {
    if (s.layout == CheckpointLayout::HuggingFace) {
      // transformers: Dinov2Model resamples to size without antialias; Dinov2WithRegisters with it.
      a.pos_interp = s.registers ? PosInterp::SizeAntialias : PosInterp::Size;
      a.interp_offset = 0.0;
    } else {
      a.pos_interp = s.registers ? PosInterp::SizeAntialias : PosInterp::ScaleOffset;
      a.interp_offset = s.registers ? 0.0 : 0.1;
    }
    if (!options.pos_interp.empty()) {
      auto p = pos_interp_from_name(options.pos_interp);
      PIXOOD_CHECK(p.has_value(), "unknown position interpolation '{}' (expected scale_offset, size or size_antialias)",
                   options.pos_interp);
      a.pos_interp = *p;
      a.interp_offset = *p == PosInterp::ScaleOffset ? 0.1 : 0.0;
    }
  } else {
    PIXOOD_CHECK(a.head_dim() % 4 == 0, "{}: DINOv3 RoPE needs a head dim divisible by 4, got {}", path, a.head_dim());
    a.rope_periods = default_rope_periods(a.rope_base, a.head_dim());  // replaced by the file's when it has them
  }
  return a;
}

LoadedBackbone load_backbone(const std::string& path, const BackboneLoadOptions& options) {
  const FileFormat format = detect_file_format(path);
  TensorMap tensors;
  std::string name;
  if (format == FileFormat::Safetensors) {
    tensors = read_safetensors(path).tensors;
    name = "safetensors";
  } else if (format == FileFormat::PyTorchZip || format == FileFormat::PyTorchLegacy) {
    tensors = read_pth(path);
    name = "pytorch";
  } else {
    fail("{}: not a backbone checkpoint (expected a PyTorch .pth zip or a safetensors file)", path);
  }
  return load_backbone_tensors(tensors, path, name, options);
}

BackboneInfo backbone_info(const LoadedBackbone& loaded) {
  const ArchConfig& a = loaded.weights.arch;
  BackboneInfo i;
  i.arch = a.name;
  i.family = std::string(family_name(a.family));
  i.format = loaded.format;
  i.layout = std::string(layout_name(loaded.layout));
  i.pos_interp = a.family == Family::DINOv2 ? std::string(pos_interp_name(a.pos_interp)) : "rope";
  i.embed_dim = a.embed_dim;
  i.depth = a.depth;
  i.heads = a.heads;
  i.patch = a.patch;
  i.registers = a.registers;
  i.ln_eps = a.ln_eps;
  return i;
}

LoadedBackbone load_backbone_tensors(const TensorMap& tensors, const std::string& name, std::string format,
                                     const BackboneLoadOptions& options) {
  LoadedBackbone out;
  out.format = std::move(format);
  const ArchConfig arch = resolve_arch(tensors, name, options);
  for (const auto& [key, t] : tensors) check_finite(t, key, name);
  out.layout = detect_shape(tensors, name).layout;
  out.weights = map_weights(tensors, arch, out.layout, name);
  return out;
}

}  // namespace pixood
