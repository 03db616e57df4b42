// The export manifest: writing it, and reading back its preprocessing for export_preprocess().
#include "export/manifest.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/check.h"
#include "io/json_file.h"
#include "export/reference_outputs.h"
#include "pixood/version.h"

namespace pixood {

using json = nlohmann::ordered_json;

namespace {

json io_list(const std::vector<ManifestIo>& v) {
  json a = json::array();
  for (const ManifestIo& x : v) a.push_back({{"name", x.name}, {"dtype", "float32"}, {"shape", x.shape}});
  return a;
}

}  // namespace

json manifest_json(const PixoodFile& model, const LoadedBackbone& lb, const ExportManifest& m) {
  const ExportOptions& o = m.options;
  const ArchConfig& a = lb.weights.arch;
  const BackboneInfo info = backbone_info(lb);
  json j;
  j["format"] = "pixood-onnx-export";
  j["format_version"] = kExportManifestVersion;
  j["pixood_version"] = version();
  j["model"] = {{"file", std::filesystem::path(o.model_path).filename().string()},
                {"fnv1a64", fmt::format("{:016x}", m.model_fingerprint)},
                {"fingerprint_of", "the .pixood file's bytes (64-bit FNV-1a, as pixood fit's feature cache)"}};
  j["backbone"] = {{"arch", info.arch},        {"family", name(info.family)},   {"layout", info.layout},
                   {"pos_interp", info.pos_interp ? name(*info.pos_interp) : "rope"}, {"embed_dim", a.embed_dim}, {"depth", a.depth},
                   {"heads", a.heads},         {"patch", a.patch},        {"registers", a.registers},
                   {"taps", model.backbone.taps}};
  j["backbone"]["file"] = model.backbone.path.empty() ? json("embedded in the model") : json(model.backbone.path);
  if (m.backbone_fingerprint != 0) j["backbone"]["fnv1a64"] = fmt::format("{:016x}", m.backbone_fingerprint);
  j["export"] = {{"precision", name(o.precision)},
                 {"graphs", o.graphs},
                 {"scoring", name(o.scoring)},
                 {"opset", 17},
                 {"fp16_note", o.precision == Precision::FP16
                                   ? "GEMMs, convolution and GELU in float16; LayerNorm, attention scores + softmax, "
                                     "the residual stream, prototype distances and all scoring in float32; graph "
                                     "inputs and outputs float32"
                                   : "float32 throughout"}};
  j["image"] = {{"width", o.image_width}, {"height", o.image_height}};
  j["preprocess"] = {
      {"image_width", o.image_width},
      {"image_height", o.image_height},
      {"input_width", m.net.width},
      {"input_height", m.net.height},
      {"rule", o.resize ? std::string(name(model.rounding)) : "none"},
      {"label", m.label},
      {"patch", a.patch},
      {"values", "RGB, samples / (2^bit_depth - 1) in float32 (8-bit: / 255)"},
      {"resize", "torch.nn.functional.interpolate(mode='bilinear', antialias=True, align_corners=False) to "
                 "input_height x input_width; skipped when the sizes are equal"},
      {"mean", model.mean},
      {"std", model.std},
      {"normalise", "(x - mean[c]) / std[c] per channel, after the resize"},
      {"layout", "NCHW [1, 3, input_height, input_width] float32"}};
  j["head"] = {{"patch_grid", {{"height", m.grid_h}, {"width", m.grid_w}}},
               {"eval_scale_factor", model.eval_scale_factor},
               {"grid", {{"height", m.head_h}, {"width", m.head_w}}},
               {"rows", "row-major over the head grid: row = y * width + x"},
               {"distances", "squared Euclidean distance of the last tap's feature to each class's nearest "
                             "prototype, clamped at 0"},
               {"sim_slope", model.sim_slope},
               {"similarity", "sim = 1 / (1 + sim_slope * sqrt(distance))"}};
  j["classes"] = model.classes;
  j["eval_classes"] = model.eval_classes;
  j["anomaly_classes"] = m.classes;
  j["threshold"] = model.threshold;
  json sc = {{"variant", name(o.scoring)}};
  if (o.scoring == Scoring::Lut) {
    const LutGrid& g = model.np.lut;
    sc["lut"] = {{"logit_min", g.logit_min}, {"logit_max", g.logit_max}, {"sim_min", g.sim_min},
                 {"sim_max", g.sim_max},     {"n_logit", g.n_logit},     {"n_sim", g.n_sim},
                 {"sampling", "GridSample bilinear, align_corners=1, padding border; x = logit, y = sim"}};
  }
  j["scoring"] = sc;
  j["postprocess"] =
      "anomaly [H, W] = 1 - max over anomaly_classes of the class scores bilinearly upsampled (align_corners=False) "
      "from the head grid to the image; in [0, 1], higher = more anomalous; 'threshold' is the model's overlay "
      "threshold";
  json graphs = json::array();
  for (const ManifestGraph& g : m.graphs)
    graphs.push_back({{"file", g.file}, {"role", g.role}, {"inputs", io_list(g.inputs)}, {"outputs", io_list(g.outputs)}});
  j["graphs"] = graphs;
  if (!m.reference_files.empty()) {
    j["reference"] = {{"image", std::filesystem::path(m.reference_image).filename().string()},
                      {"files", m.reference_files},
                      {"computed_by", "pixood CPU backend, fp32, scoring " + std::string(name(o.scoring))}};
  }
  return j;
}

ExportPreprocess read_export_preprocess(const std::string& path) {
  const json j = read_json_file(path, "export manifest");
  PIXOOD_CHECK(j.is_object() && j.value("format", "") == "pixood-onnx-export",
               "{}: not a pixood export manifest (key 'format')", path);
  PIXOOD_CHECK(j.contains("preprocess") && j["preprocess"].is_object(), "{}: key 'preprocess' is missing", path);
  const json& p = j["preprocess"];
  ExportPreprocess r;
  auto get_int = [&](const char* key) {
    PIXOOD_CHECK(p.contains(key) && p[key].is_number_integer() && p[key].get<int64_t>() > 0 &&
                     p[key].get<int64_t>() <= 16384,
                 "{}: preprocess.{} must be a positive integer", path, key);
    return p[key].get<int>();
  };
  r.image_width = get_int("image_width");
  r.image_height = get_int("image_height");
  r.input_width = get_int("input_width");
  r.input_height = get_int("input_height");
  for (const char* key : {"mean", "std"}) {
    PIXOOD_CHECK(p.contains(key) && p[key].is_array() && p[key].size() == 3, "{}: preprocess.{} must hold 3 numbers",
                 path, key);
    auto& dst = std::string(key) == "mean" ? r.mean : r.std;
    for (size_t c = 0; c < 3; ++c) dst[c] = json_as<float>(p[key][c], fmt::format("{}: preprocess.{}[{}]", path, key, c));
  }
  // The model loader's bounds: a finite 1e-44 std or 3e38 mean would make every value Inf or NaN.
  for (size_t c = 0; c < 3; ++c) {
    PIXOOD_CHECK(std::fabs(r.mean[c]) <= kMaxPreprocessMean, "{}: preprocess.mean[{}] = {:g} is outside [-{:g}, {:g}]",
                 path, c, r.mean[c], kMaxPreprocessMean, kMaxPreprocessMean);
    PIXOOD_CHECK(r.std[c] >= kMinPreprocessStd && r.std[c] <= kMaxPreprocessStd,
                 "{}: preprocess.std[{}] = {:g} is outside [{:g}, {:g}]", path, c, r.std[c], kMinPreprocessStd,
                 kMaxPreprocessStd);
  }
  return r;
}

std::vector<float> export_preprocess(const Image& image, const ExportPreprocess& p) {
  PIXOOD_CHECK(image.width == p.image_width && image.height == p.image_height,
               "export preprocess: the image is {}x{}, the export expects {}x{}", image.width, image.height,
               p.image_width, p.image_height);
  return reference_preprocess(image, {p.input_height, p.input_width}, p.mean, p.std);
}

}  // namespace pixood
