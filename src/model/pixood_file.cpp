// .pixood reading and writing: JSON configuration in the safetensors metadata, tensors by fixed names.
#include "model/pixood_file.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <set>

#include "core/check.h"
#include "core/finite.h"
#include "core/warn.h"
#include "io/file_format.h"
#include "io/json_file.h"
#include "io/mapped_file.h"
#include "io/regular_file.h"
#include "io/safetensors.h"
#include "io/sha256.h"
#include "model/model_integrity.h"
#include "model/weight_spec.h"

namespace pixood {

namespace {

using json = nlohmann::json;
constexpr const char* kBackbonePrefix = "backbone.";

std::string rounding_name(Rounding r) { return std::string(name(r)); }

bool valid_pos_interp(std::string_view text) {
  for (PosInterp p : all_pos_interps())
    if (name(p) == text) return true;
  return false;
}

Tensor f64_tensor(Shape shape, const std::vector<double>& values) {
  Tensor t = Tensor::zeros(DType::F64, std::move(shape));
  std::memcpy(t.mutable_data(), values.data(), values.size() * sizeof(double));
  return t;
}

std::vector<double> f64_values(const Tensor& t) {
  const double* p = t.data_as<double>();
  return std::vector<double>(p, p + t.numel());
}

// The tensor `name` with this dtype and shape, else an error naming the file, key and what was found.
const Tensor& expect(const TensorMap& m, const std::string& name, DType dtype, const Shape& shape,
                     const std::string& file) {
  auto it = m.find(name);
  PIXOOD_CHECK(it != m.end(), "{}: missing tensor '{}'", file, name);
  PIXOOD_CHECK(it->second.dtype() == dtype, "{}: tensor '{}' has dtype {}, expected {}", file, name,
               dtype_name(it->second.dtype()), dtype_name(dtype));
  PIXOOD_CHECK(shape.empty() || it->second.shape() == shape, "{}: tensor '{}' has shape {}, expected {}", file, name,
               shape_str(it->second.shape()), shape_str(shape));
  return it->second;
}

// The settings key `section.key` as T, checked (json_as: no silent truncation or wrap), else an error naming it.
template <class T>
T get(const json& j, const char* key, const std::string& file, const char* section) {
  PIXOOD_CHECK(j.is_object() && j.contains(key), "{}: metadata section '{}' has no key '{}'", file, section, key);
  return json_as<T>(j.at(key), fmt::format("{}: settings key '{}.{}'", file, section, key));
}

// The same for an optional key.
template <class T>
T get_or(const json& j, const char* key, T fallback, const std::string& file, const char* section) {
  if (!j.is_object() || !j.contains(key)) return fallback;  // a null is refused by get, as any other wrong type
  return get<T>(j, key, file, section);
}

// An 8-byte length then '{': a safetensors header, whether or not the file holds all of it.
bool starts_like_safetensors(const std::string& path) {
  const auto f = MappedFile::open(path);
  return f->bytes().size() >= 9 && static_cast<char>(f->bytes()[8]) == '{';
}

// The object `key` of `j`, else an error naming the file and the section.
const json& section(const json& j, const char* key, const std::string& file) {
  PIXOOD_CHECK(j.contains(key) && j.at(key).is_object(), "{}: metadata has no section '{}' (or it is not an object)",
               file, key);
  return j.at(key);
}

bool finite_all(std::initializer_list<double> v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

void validate_values(const PixoodFile& m, const std::string& what) {
  const int64_t C = static_cast<int64_t>(m.classes.size());
  std::set<std::string> names;
  for (const std::string& n : m.classes) {
    PIXOOD_CHECK(!n.empty(), "{}: a class name is empty", what);
    PIXOOD_CHECK(names.insert(n).second, "{}: class name '{}' appears twice", what, n);
  }
  for (int t : m.backbone.taps)
    PIXOOD_CHECK(t >= 0 && t < kMaxDepth, "{}: backbone tap {} is outside 0..{}", what, t, kMaxDepth - 1);
  PIXOOD_CHECK(m.backbone.heads >= 0 && m.backbone.heads <= kMaxEmbedDim, "{}: backbone.heads {} is outside 0..{}",
               what, m.backbone.heads, kMaxEmbedDim);
  PIXOOD_CHECK(m.backbone.file_size >= -1, "{}: backbone.file_size {} is negative", what, m.backbone.file_size);
  PIXOOD_CHECK(m.backbone.pos_interp.empty() || valid_pos_interp(m.backbone.pos_interp),
               "{}: backbone.pos_interp '{}' is not scale_offset, size or size_antialias", what, m.backbone.pos_interp);
  if (!m.backbone.embedded.empty()) {
    const int depth = detect_shape(m.backbone.embedded, what + " (embedded backbone)").depth;
    for (int t : m.backbone.taps)
      PIXOOD_CHECK(t < depth, "{}: backbone tap {} is out of range for the embedded {}-block backbone (taps 0..{})",
                   what, t, depth, depth - 1);
  }
  PIXOOD_CHECK(m.label <= kMaxModelLabel, "{}: resolution label {} is out of range 1..{}", what, m.label,
               kMaxModelLabel);
  for (int i = 0; i < 3; ++i) {
    PIXOOD_CHECK(std::isfinite(m.mean[i]) && std::fabs(m.mean[i]) <= kMaxPreprocessMean,
                 "{}: preprocess.mean[{}] = {:g} is outside [-{:g}, {:g}] (images are normalised from [0, 1])", what, i,
                 m.mean[i], kMaxPreprocessMean, kMaxPreprocessMean);
    PIXOOD_CHECK(std::isfinite(m.std[i]) && m.std[i] >= kMinPreprocessStd && m.std[i] <= kMaxPreprocessStd,
                 "{}: preprocess.std[{}] = {:g} is outside [{:g}, {:g}] (dividing by it would overflow or erase the "
                 "image)",
                 what, i, m.std[i], kMinPreprocessStd, kMaxPreprocessStd);
  }
  int64_t width = -1;
  for (size_t i = 0; i < m.decoder.size(); ++i) {
    const DecoderLayer& l = m.decoder[i];
    const std::string w = fmt::format("decoder.{}.weight", i), b = fmt::format("decoder.{}.bias", i);
    PIXOOD_CHECK(l.weight.rank() == 2 && l.weight.dim(0) > 0 && l.weight.dim(1) > 0,
                 "{}: {} must be [out, in] with out, in > 0, got {}", what, w, shape_str(l.weight.shape()));
    PIXOOD_CHECK(width < 0 || l.weight.dim(1) == width, "{}: {} takes {} inputs, but the layer before gives {}", what,
                 w, l.weight.dim(1), width);
    width = l.weight.dim(0);
    check_weight_values(l.weight, w, what);
    if (!l.bias.empty()) {
      PIXOOD_CHECK(l.bias.shape() == Shape{l.weight.dim(0)}, "{}: {} has shape {}, expected [{}]", what, b,
                   shape_str(l.bias.shape()), l.weight.dim(0));
      check_weight_values(l.bias, b, what);
    }
  }
  int64_t D = -1;
  for (int64_t c = 0; c < C; ++c) {
    const Tensor& p = m.prototypes[static_cast<size_t>(c)];
    const std::string name = fmt::format("prototypes.{}", c);
    PIXOOD_CHECK(p.rank() == 2 && p.dim(0) >= 1 && p.dim(1) >= 1, "{}: {} must be [K, D] with K >= 1, got {}", what,
                 name, shape_str(p.shape()));
    PIXOOD_CHECK(D < 0 || p.dim(1) == D, "{}: {} has width {}, prototypes.0 {}", what, name, p.dim(1), D);
    D = p.dim(1);
    check_weight_values(p, name, what);
  }
  const int64_t L = static_cast<int64_t>(m.backbone.taps.size());
  PIXOOD_CHECK(m.decoder.front().weight.dim(1) == L * D,
               "{}: the decoder takes {} inputs, but {} taps of width-{} features (the prototypes' width) give {}",
               what, m.decoder.front().weight.dim(1), L, D, L * D);
  PIXOOD_CHECK(std::isfinite(m.sim_slope) && m.sim_slope <= kMaxSimSlope,
               "{}: similarity.slope {:g} is outside (0, {:g}]", what, m.sim_slope, kMaxSimSlope);
  PIXOOD_CHECK(m.eval_scale_factor <= kMaxEvalScaleFactor, "{}: eval_scale_factor {} is out of range 1..{}", what,
               m.eval_scale_factor, kMaxEvalScaleFactor);
  PIXOOD_CHECK(std::isfinite(m.threshold) && m.threshold >= 0 && m.threshold <= 1,
               "{}: threshold {} is outside [0, 1]", what, m.threshold);
  PIXOOD_CHECK(std::isfinite(m.table_max_error) && m.table_max_error >= 0 && m.table_max_error <= 1,
               "{}: neyman_pearson.table_max_error {} is outside [0, 1]", what, m.table_max_error);
  const LutGrid& g = m.np.lut;
  PIXOOD_CHECK(g.n_logit >= 2 && g.n_sim >= 2 && g.n_logit <= kMaxLutNodes && g.n_sim <= kMaxLutNodes,
               "{}: the LUT grid {}x{} needs 2..{} nodes per axis", what, g.n_sim, g.n_logit, kMaxLutNodes);
  PIXOOD_CHECK(finite_all({g.logit_min, g.logit_max, g.sim_min, g.sim_max}) && g.logit_min < g.logit_max &&
                   g.sim_min < g.sim_max && std::fabs(g.logit_min) <= kMaxLutCoordinate &&
                   std::fabs(g.logit_max) <= kMaxLutCoordinate && std::fabs(g.sim_min) <= kMaxLutCoordinate &&
                   std::fabs(g.sim_max) <= kMaxLutCoordinate,
               "{}: the LUT range logit [{}, {}], sim [{}, {}] is empty, not finite or beyond ±1e9", what, g.logit_min,
               g.logit_max, g.sim_min, g.sim_max);
  // The LUT samples F_c, a probability: a value outside [0, 1] (up to float rounding) is a corrupt table.
  for (size_t i = 0; i < g.values.size(); ++i) {
    const float v = g.values[i];
    if (!(v >= -1e-6f && v <= 1 + 1e-6f)) {
      const size_t plane = static_cast<size_t>(g.n_sim) * static_cast<size_t>(g.n_logit);
      fail("{}: np.lut value {} at class {}, node {} is outside [0, 1] (the LUT holds probabilities)", what, v,
           i / plane, i % plane);
    }
  }
}

}  // namespace

void validate_model(const PixoodFile& m, const std::string& what) {
  const int C = static_cast<int>(m.classes.size());
  PIXOOD_CHECK(C > 0 && C <= kMaxClasses, "{}: {} classes (need 1..{})", what, C, kMaxClasses);
  PIXOOD_CHECK(!m.backbone.taps.empty(), "{}: no backbone taps", what);
  PIXOOD_CHECK(m.backbone.path.empty() != m.backbone.embedded.empty(),
               "{}: the backbone must be either embedded or referenced by path", what);
  PIXOOD_CHECK(m.label > 0, "{}: resolution label {} must be positive", what, m.label);
  for (int c : m.eval_classes) PIXOOD_CHECK(c >= 0 && c < C, "{}: eval class {} out of range 0..{}", what, c, C - 1);
  PIXOOD_CHECK(!m.decoder.empty() && m.decoder.back().weight.dim(0) == C,
               "{}: the decoder's last layer must output {} classes", what, C);
  PIXOOD_CHECK(static_cast<int>(m.prototypes.size()) == C, "{}: {} prototype sets for {} classes", what,
               m.prototypes.size(), C);
  PIXOOD_CHECK(m.sim_slope > 0, "{}: similarity slope must be positive", what);
  PIXOOD_CHECK(m.eval_scale_factor >= 1, "{}: eval_scale_factor must be >= 1", what);
  PIXOOD_CHECK(static_cast<int>(m.np.classes.size()) == C && static_cast<int>(m.np.tables.size()) == C,
               "{}: the Neyman-Pearson model has {} classes and {} tables for {} classes", what, m.np.classes.size(),
               m.np.tables.size(), C);
  try {
    check_np_model(m.np);
  } catch (const Error& e) {
    fail("{}: {}", what, e.what());
  }
  validate_values(m, what);
}

PixoodFile read_model(const std::string& path) {
  const FileFormat format = detect_file_format(path);
  // A safetensors file cut short no longer looks like one: let its parser say what is missing.
  if (format == FileFormat::Unknown && starts_like_safetensors(path)) (void)read_safetensors(path);
  PIXOOD_CHECK(format == FileFormat::Safetensors, "{}: not a pixood model: a .pixood file is safetensors, this is {}",
               path, format_name(format));
  const SafetensorsFile f = read_safetensors(path);
  PIXOOD_CHECK(f.metadata.count("pixood") != 0,
               "{}: not a pixood model (no 'pixood' entry in the safetensors metadata)", path);
  const IntegrityCheck integrity = check_integrity(f, path);
  PixoodFile m = model_from_safetensors(f, path);
  check_backbone_recorded(integrity.has_digest, m.backbone, path);
  if (!integrity.has_digest) {
    warn(fmt::format("{}: written before pixood recorded digests: its settings, tensors and backbone cannot be "
                     "checked for corruption (re-save it with `pixood verify --rewrite OUT` to add them)",
                     path));
  }
  return m;
}

namespace {

PixoodFile parse_settings(const SafetensorsFile& f, const std::string& path) {
  auto meta = f.metadata.find("pixood");
  PIXOOD_CHECK(meta != f.metadata.end(), "{}: not a pixood model (no 'pixood' entry in the safetensors metadata)",
               path);
  const json j = parse_json(meta->second, fmt::format("{}: the 'pixood' metadata", path));
  PIXOOD_CHECK(j.is_object(), "{}: the 'pixood' metadata must be a JSON object", path);
  const int64_t version = get<int64_t>(j, "schema_version", path, "pixood");
  PIXOOD_CHECK(version == kModelSchemaVersion, "{}: unknown schema version {} (this pixood reads version {})", path,
               version, kModelSchemaVersion);
  PixoodFile m;
  const json& bb = section(j, "backbone", path);
  m.backbone.arch = get<std::string>(bb, "arch", path, "backbone");
  m.backbone.taps = get<std::vector<int>>(bb, "taps", path, "backbone");
  m.backbone.heads = get_or<int>(bb, "heads", 0, path, "backbone");
  m.backbone.pos_interp = get_or<std::string>(bb, "pos_interp", "", path, "backbone");
  m.backbone.file_size = get_or<int64_t>(bb, "file_size", -1, path, "backbone");
  m.backbone.file_sha256 = get_or<std::string>(bb, "sha256", "", path, "backbone");
  const std::string source = get<std::string>(bb, "source", path, "backbone");
  if (source == "file") {
    m.backbone.path = get<std::string>(bb, "path", path, "backbone");
  } else {
    PIXOOD_CHECK(source == "embedded", "{}: backbone.source must be 'file' or 'embedded', got '{}'", path, source);
    for (const auto& [name, t] : f.tensors) {
      if (name.rfind(kBackbonePrefix, 0) == 0) m.backbone.embedded.emplace(name.substr(std::strlen(kBackbonePrefix)), t);
    }
    PIXOOD_CHECK(!m.backbone.embedded.empty(), "{}: backbone.source is 'embedded' but no 'backbone.*' tensor exists",
                 path);
  }
  const json& pre = section(j, "preprocess", path);
  m.label = get<int>(pre, "label", path, "preprocess");
  const std::string rounding = get<std::string>(pre, "rounding", path, "preprocess");
  PIXOOD_CHECK(rounding == "paper" || rounding == "original", "{}: preprocess.rounding '{}' is neither paper nor original",
               path, rounding);
  m.rounding = rounding == "paper" ? Rounding::Paper : Rounding::Original;
  m.mean = get<std::array<float, 3>>(pre, "mean", path, "preprocess");
  m.std = get<std::array<float, 3>>(pre, "std", path, "preprocess");
  m.classes = get<std::vector<std::string>>(j, "classes", path, "pixood");
  m.eval_classes = get<std::vector<int>>(j, "eval_classes", path, "pixood");
  const int64_t C = static_cast<int64_t>(m.classes.size());
  // Before any per-class tensor is looked for: 256 names would otherwise be reported as a missing tensor.
  PIXOOD_CHECK(C >= 1 && C <= kMaxClasses, "{}: {} classes (a model has 1..{}: class maps are 8-bit)", path, C,
               kMaxClasses);

  PIXOOD_CHECK(j.contains("decoder") && j["decoder"].is_array() && !j["decoder"].empty(),
               "{}: 'decoder' must be a non-empty list of layers", path);
  const json& layers = j["decoder"];
  for (size_t i = 0; i < layers.size(); ++i) {
    DecoderLayer l;
    const std::string act = get<std::string>(layers[i], "activation", path, "decoder[]");
    PIXOOD_CHECK(act == "gelu" || act == "none", "{}: decoder layer {} activation '{}' (expected gelu or none)", path,
                 i, act);
    l.gelu = act == "gelu";
    l.weight = expect(f.tensors, fmt::format("decoder.{}.weight", i), DType::F32, {}, path);
    PIXOOD_CHECK(l.weight.rank() == 2, "{}: decoder.{}.weight must be [out, in]", path, i);
    if (get<bool>(layers[i], "bias", path, "decoder[]")) {
      l.bias = expect(f.tensors, fmt::format("decoder.{}.bias", i), DType::F32, {l.weight.dim(0)}, path);
    }
    m.decoder.push_back(std::move(l));
  }
  for (int64_t c = 0; c < C; ++c) {
    const Tensor& p = expect(f.tensors, fmt::format("prototypes.{}", c), DType::F32, {}, path);
    PIXOOD_CHECK(p.rank() == 2 && p.dim(0) >= 1, "{}: prototypes.{} must be [K, D] with K >= 1, got {}", path, c,
                 shape_str(p.shape()));
    m.prototypes.push_back(p);
  }
  m.sim_slope = get_or<double>(section(j, "similarity", path), "slope", 0.5, path, "similarity");
  m.eval_scale_factor = get_or<int>(j, "eval_scale_factor", 1, path, "pixood");
  m.threshold = get_or<float>(j, "threshold", 0.5f, path, "pixood");
  if (j.contains("provenance")) m.provenance = j.at("provenance");
  const json& npj = section(j, "neyman_pearson", path);
  m.table_max_error = get_or<double>(npj, "table_max_error", 0.0, path, "neyman_pearson");
  const auto means = f64_values(expect(f.tensors, "np.class_mean", DType::F64, {C, 2}, path));
  const auto covs = f64_values(expect(f.tensors, "np.class_cov", DType::F64, {C, 2, 2}, path));
  const auto om = f64_values(expect(f.tensors, "np.ood_mean", DType::F64, {2}, path));
  const auto oc = f64_values(expect(f.tensors, "np.ood_cov", DType::F64, {2, 2}, path));
  for (int64_t c = 0; c < C; ++c) {
    Gaussian2 g;
    g.mean[0] = means[static_cast<size_t>(2 * c)];
    g.mean[1] = means[static_cast<size_t>(2 * c + 1)];
    for (int a = 0; a < 2; ++a)
      for (int b = 0; b < 2; ++b) g.cov[a][b] = covs[static_cast<size_t>(4 * c + 2 * a + b)];
    m.np.classes.push_back(g);
    CalibrationTable t;
    t.x = f64_values(expect(f.tensors, fmt::format("np.table_x.{}", c), DType::F64, {}, path));
    t.y = f64_values(expect(f.tensors, fmt::format("np.table_y.{}", c), DType::F64,
                            {static_cast<int64_t>(t.x.size())}, path));
    m.np.tables.push_back(std::move(t));
  }
  m.np.ood.mean[0] = om[0];
  m.np.ood.mean[1] = om[1];
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b) m.np.ood.cov[a][b] = oc[static_cast<size_t>(2 * a + b)];
  const json& lut = section(j, "lut", path);
  LutGrid& g = m.np.lut;
  g.logit_min = get<double>(lut, "logit_min", path, "lut");
  g.logit_max = get<double>(lut, "logit_max", path, "lut");
  g.sim_min = get<double>(lut, "sim_min", path, "lut");
  g.sim_max = get<double>(lut, "sim_max", path, "lut");
  g.n_logit = get<int>(lut, "n_logit", path, "lut");
  g.n_sim = get<int>(lut, "n_sim", path, "lut");
  PIXOOD_CHECK(get<bool>(lut, "align_corners", path, "lut"), "{}: only align_corners = true LUTs are supported", path);
  PIXOOD_CHECK(g.n_logit >= 2 && g.n_sim >= 2 && g.n_logit <= kMaxLutNodes && g.n_sim <= kMaxLutNodes,
               "{}: the LUT grid {}x{} needs 2..{} nodes per axis", path, g.n_sim, g.n_logit, kMaxLutNodes);
  const Tensor& values = expect(f.tensors, "np.lut", DType::F32, {C, g.n_sim, g.n_logit}, path);
  g.values = values.to_f32_vector();
  validate_model(m, path);
  return m;
}

}  // namespace

PixoodFile model_from_safetensors(const SafetensorsFile& f, const std::string& path) {
  try {
    return parse_settings(f, path);
  } catch (const json::exception& e) {
    fail("{}: malformed 'pixood' metadata: {}", path, e.what());
  }
}

void write_model(const std::string& path, const PixoodFile& m) {
  validate_model(m, path);
  const int64_t C = static_cast<int64_t>(m.classes.size());
  TensorMap t;
  json layers = json::array();
  for (size_t i = 0; i < m.decoder.size(); ++i) {
    const DecoderLayer& l = m.decoder[i];
    t[fmt::format("decoder.{}.weight", i)] = l.weight.to_f32();
    if (!l.bias.empty()) t[fmt::format("decoder.{}.bias", i)] = l.bias.to_f32();
    layers.push_back({{"activation", l.gelu ? "gelu" : "none"}, {"bias", !l.bias.empty()}});
  }
  json counts = json::array();
  for (int64_t c = 0; c < C; ++c) {
    t[fmt::format("prototypes.{}", c)] = m.prototypes[static_cast<size_t>(c)].to_f32();
    counts.push_back(m.prototypes[static_cast<size_t>(c)].dim(0));
  }
  std::vector<double> means, covs;
  for (const Gaussian2& g : m.np.classes) {
    means.insert(means.end(), {g.mean[0], g.mean[1]});
    covs.insert(covs.end(), {g.cov[0][0], g.cov[0][1], g.cov[1][0], g.cov[1][1]});
  }
  t["np.class_mean"] = f64_tensor({C, 2}, means);
  t["np.class_cov"] = f64_tensor({C, 2, 2}, covs);
  t["np.ood_mean"] = f64_tensor({2}, {m.np.ood.mean[0], m.np.ood.mean[1]});
  t["np.ood_cov"] = f64_tensor({2, 2}, {m.np.ood.cov[0][0], m.np.ood.cov[0][1], m.np.ood.cov[1][0], m.np.ood.cov[1][1]});
  for (int64_t c = 0; c < C; ++c) {
    const CalibrationTable& tab = m.np.tables[static_cast<size_t>(c)];
    t[fmt::format("np.table_x.{}", c)] = f64_tensor({static_cast<int64_t>(tab.x.size())}, tab.x);
    t[fmt::format("np.table_y.{}", c)] = f64_tensor({static_cast<int64_t>(tab.y.size())}, tab.y);
  }
  const LutGrid& g = m.np.lut;
  PIXOOD_CHECK(g.values.size() == static_cast<size_t>(C * g.n_sim * g.n_logit), "{}: LUT has {} values, expected {}",
               path, g.values.size(), C * g.n_sim * g.n_logit);
  t["np.lut"] = Tensor::from_f32({C, g.n_sim, g.n_logit}, g.values);
  for (const auto& [name, tensor] : m.backbone.embedded) t[kBackbonePrefix + name] = tensor;

  json bb = {{"arch", m.backbone.arch}, {"taps", m.backbone.taps}, {"heads", m.backbone.heads},
             {"pos_interp", m.backbone.pos_interp}};
  if (m.backbone.path.empty()) {
    bb["source"] = "embedded";
  } else {
    // Recorded from the file as it is now, so that an open later can tell it from another or a damaged copy.
    const std::string file = backbone_path_of(path, m);
    PIXOOD_CHECK(std::filesystem::is_regular_file(file),
                 "cannot write '{}': its backbone file '{}' (resolved to '{}') does not exist, so its digest cannot be "
                 "recorded",
                 path, m.backbone.path, file);
    bb["source"] = "file";
    bb["path"] = m.backbone.path;
    bb["file_size"] = std::filesystem::file_size(file);
    bb["sha256"] = sha256_file(file);
  }
  const json j = {
      {"schema_version", kModelSchemaVersion},
      {"backbone", bb},
      {"preprocess", {{"label", m.label}, {"rounding", rounding_name(m.rounding)}, {"mean", m.mean}, {"std", m.std}}},
      {"classes", m.classes},
      {"eval_classes", m.eval_classes},
      {"decoder", layers},
      {"prototypes", {{"counts", counts}}},
      {"similarity", {{"slope", m.sim_slope}}},
      {"eval_scale_factor", m.eval_scale_factor},
      {"neyman_pearson", {{"table_max_error", m.table_max_error}, {"table_form", "breakpoints"}}},
      {"lut",
       {{"logit_min", g.logit_min}, {"logit_max", g.logit_max}, {"sim_min", g.sim_min}, {"sim_max", g.sim_max},
        {"n_logit", g.n_logit}, {"n_sim", g.n_sim}, {"align_corners", true}, {"padding", "border"}}},
      {"threshold", m.threshold},
      {"provenance", m.provenance},
  };
  const std::string settings = j.dump();
  write_safetensors(path, t, {{"format", "pixood"}, {"pixood", settings}, {kIntegrityKey, integrity_metadata(settings, t)}});
}

std::string backbone_path_of(const std::string& model_path, const PixoodFile& m) {
  PIXOOD_CHECK(!m.backbone.path.empty(), "{}: the backbone is embedded, not referenced", model_path);
  std::filesystem::path p(m.backbone.path);
  if (p.is_relative()) p = std::filesystem::path(model_path).parent_path() / p;
  return std::filesystem::absolute(p).lexically_normal().string();
}

std::string resolve_backbone_file(const std::string& model_path, const PixoodFile& m) {
  const std::string p = backbone_path_of(model_path, m);
  require_regular_file(p, fmt::format("{}: backbone file '{}', resolved to", model_path, m.backbone.path));
  return p;
}

std::string resolve_backbone_path(const std::string& model_path, const PixoodFile& m) {
  const std::string p = resolve_backbone_file(model_path, m);
  const BackboneDigest mode = backbone_digest_from_env();
  const BackboneFileCheck c = check_backbone_file(p, m.backbone, model_path, mode);
  if (c.recorded && !c.digest_checked) {
    warn(fmt::format("{}: backbone '{}': digest not checked (PIXOOD_BACKBONE_DIGEST=skip), only its size", model_path,
                     p));
  }
  return p;
}

}  // namespace pixood
