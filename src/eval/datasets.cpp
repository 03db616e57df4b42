// Evaluation datasets: mask maps, file listing, the dataset registry and what every dataset shares (EvalDataset).
#include "eval/datasets.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <mutex>
#include <set>

#include "core/check.h"
#include "eval/datasets_internal.h"
#include "io/regular_file.h"
#include "io/sha256.h"
#include "pixood/numbers.h"

namespace pixood::eval {

namespace fs = std::filesystem;

namespace {

// 0 / 1 stay, every other value is void (Fishyscapes eval.py, SMIYC labels_semantic).
void binary_gt(const std::vector<uint16_t>& values, std::vector<uint8_t>& out) {
  out.resize(values.size());
  for (size_t i = 0; i < values.size(); ++i) out[i] = values[i] == 0 ? kNegative : values[i] == 1 ? kPositive : kVoid;
}

void mapped_gt(const std::vector<uint16_t>& values, const MaskMap& map, const std::string& file,
               std::vector<uint8_t>& out) {
  out.resize(values.size());
  std::array<int16_t, 65536> cache;
  cache.fill(-1);
  for (size_t i = 0; i < values.size(); ++i) {
    int16_t& c = cache[values[i]];
    if (c < 0) {
      const std::optional<uint8_t> v = map.lookup(values[i]);
      PIXOOD_CHECK(v.has_value(), "{}: mask value {} (pixel {}) is not in the mask map '{}' (add it, or '*:V')", file,
                   values[i], i, map.text());
      c = *v;
    }
    out[i] = static_cast<uint8_t>(c);
  }
}

}  // namespace

MaskMap MaskMap::parse(std::string_view text) {
  MaskMap m;
  auto bad = [&](std::string_view why) -> void {
    fail("bad mask map '{}': {} (expected value:class pairs like '0:0,255:1,128:255', class 0, 1 or 255, "
         "'*' for every other value)",
         text, why);
  };
  if (text.empty()) bad("empty");
  std::vector<std::string> items;
  try {
    items = split_list(text, "mask map");
  } catch (const Error& e) {
    bad(e.what());
  }
  for (const std::string& item : items) {
    const size_t colon = item.find(':');
    if (colon == std::string::npos) bad(fmt::format("'{}' has no ':'", item));
    const std::string_view key = std::string_view(item).substr(0, colon), val = std::string_view(item).substr(colon + 1);
    unsigned cls = 0;
    auto [pv, ev] = std::from_chars(val.data(), val.data() + val.size(), cls);
    if (ev != std::errc() || pv != val.data() + val.size() || val.empty()) bad(fmt::format("class '{}'", val));
    if (cls != 0 && cls != 1 && cls != 255) bad(fmt::format("class {} is not 0, 1 or 255", cls));
    if (key == "*") {
      if (m.other_) bad("'*' given twice");
      m.other_ = static_cast<uint8_t>(cls);
    } else {
      uint32_t v = 0;
      auto [pk, ek] = std::from_chars(key.data(), key.data() + key.size(), v);
      if (ek != std::errc() || pk != key.data() + key.size() || key.empty() || v > 65535)
        bad(fmt::format("value '{}' is not an integer in 0..65535", key));
      if (!m.values_.emplace(v, static_cast<uint8_t>(cls)).second) bad(fmt::format("value {} given twice", v));
    }
  }
  return m;
}

std::optional<uint8_t> MaskMap::lookup(uint32_t value) const {
  const auto it = values_.find(value);
  if (it != values_.end()) return it->second;
  return other_;
}

std::string MaskMap::text() const {
  std::string s;
  for (const auto& [v, c] : values_) s += fmt::format("{}{}:{}", s.empty() ? "" : ",", v, c);
  if (other_) s += fmt::format("{}*:{}", s.empty() ? "" : ",", *other_);
  return s;
}

PixelCounts count_pixels(std::span<const uint8_t> labels) {
  PixelCounts c;
  for (uint8_t v : labels) {
    if (v == kNegative) ++c.negatives;
    else if (v == kPositive) ++c.positives;
    else ++c.void_pixels;
  }
  return c;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::vector<fs::path> list_files(const fs::path& dir, const std::vector<std::string>& exts, bool recursive) {
  std::vector<fs::path> out;
  auto consider = [&](const fs::directory_entry& e) {
    if (!e.is_regular_file()) return;
    const std::string ext = lower(e.path().extension().string());
    if (std::find(exts.begin(), exts.end(), ext) != exts.end()) out.push_back(fs::relative(e.path(), dir));
  };
  if (recursive) {
    for (const auto& e : fs::recursive_directory_iterator(dir, fs::directory_options::follow_directory_symlink))
      consider(e);
  } else {
    for (const auto& e : fs::directory_iterator(dir)) consider(e);
  }
  std::sort(out.begin(), out.end());
  return out;
}

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

void require_dir(const fs::path& path, std::string_view what) {
  PIXOOD_CHECK(fs::is_directory(path), "{}: folder '{}' not found", what, path.string());
}

std::string first_existing(const fs::path& stem, const std::vector<std::string>& exts) {
  for (const std::string& ext : exts) {
    fs::path p = stem;
    p += ext;
    if (fs::is_regular_file(p)) return p.string();
  }
  return {};
}

std::vector<uint16_t> label_values(const RawImage& raw) {
  const size_t n = static_cast<size_t>(raw.width) * static_cast<size_t>(raw.height);
  const auto ch = static_cast<size_t>(raw.channels);
  std::vector<uint16_t> v(n);
  for (size_t i = 0; i < n; ++i) v[i] = raw.samples[i * ch];
  return v;
}

RoiMask read_roi(const std::string& path) {
  const RawImage raw = read_image(path);
  const std::vector<uint16_t> v = label_values(raw);
  RoiMask r;
  r.width = raw.width;
  r.height = raw.height;
  r.source = path;
  r.inside.resize(v.size());
  for (size_t i = 0; i < v.size(); ++i) r.inside[i] = v[i] != 0 ? 1 : 0;
  return r;
}

void DatasetProtocol::ground_truth(const EvalDataset& dataset, const std::string& file, const RawImage& raw,
                                   const std::vector<uint16_t>& values, std::span<const std::string> /*protocols*/,
                                   std::vector<GroundTruth>& out) const {
  const std::optional<MaskMap>& map = dataset.mask_map();
  if (map && raw.channels >= 3) {
    const auto ch = static_cast<size_t>(raw.channels);
    for (size_t p = 0; p < values.size(); ++p)
      PIXOOD_CHECK(raw.samples[p * ch] == raw.samples[p * ch + 1] && raw.samples[p * ch] == raw.samples[p * ch + 2],
                   "{}: a colour mask (pixel {} is not gray); masks must be single-valued per pixel", file, p);
  }
  if (map) mapped_gt(values, *map, file, out[0].labels);
  else binary_gt(values, out[0].labels);
  for (size_t k = 1; k < out.size(); ++k) out[k].labels = out[0].labels;
}

RoiMask DatasetProtocol::derive_roi(std::span<const std::string> /*labels*/,
                                    const std::function<void(int64_t, int64_t)>& /*progress*/) const {
  fail("{} has no derived ROI", name());
}

// ---- the registry ----

// The built-in datasets, one file each under eval/datasets/ defining NAME_dataset(); the list's order is the help's.
#define PIXOOD_BUILTIN_DATASETS(X) X(laf) X(fs_laf) X(ra21) X(ro21) X(osdar_ar) X(folder)

#define PIXOOD_DECLARE_DATASET(n) const DatasetProtocol& n##_dataset();
PIXOOD_BUILTIN_DATASETS(PIXOOD_DECLARE_DATASET)
#undef PIXOOD_DECLARE_DATASET

namespace {

struct Registry {
  std::mutex mutex;
  std::vector<const DatasetProtocol*> datasets;
  std::vector<std::unique_ptr<DatasetProtocol>> owned;  // registered at run time
};

Registry& registry() {
  static Registry* r = [] {
    auto* reg = new Registry;  // leaked on purpose: no destruction-order question at exit
#define PIXOOD_LIST_DATASET(n) reg->datasets.push_back(&n##_dataset());
    PIXOOD_BUILTIN_DATASETS(PIXOOD_LIST_DATASET)
#undef PIXOOD_LIST_DATASET
    return reg;
  }();
  return *r;
}

// "a, b or c"
std::string joined(const std::vector<std::string>& names, std::string_view last) {
  std::string s;
  for (size_t i = 0; i < names.size(); ++i)
    s += (i == 0 ? "" : i + 1 == names.size() ? std::string(last) : std::string(", ")) + names[i];
  return s;
}

}  // namespace

const DatasetProtocol& find_dataset(std::string_view name) {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  for (const DatasetProtocol* d : r.datasets)
    if (d->name() == name) return *d;
  std::vector<std::string> names;
  for (const DatasetProtocol* d : r.datasets) names.emplace_back(d->name());
  fail("unknown dataset '{}' (one of {})", name, joined(names, ", "));
}

std::vector<std::string> dataset_names() {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  std::vector<std::string> names;
  for (const DatasetProtocol* d : r.datasets) names.emplace_back(d->name());
  return names;
}

void register_dataset(std::unique_ptr<DatasetProtocol> dataset) {
  PIXOOD_CHECK(dataset != nullptr, "register_dataset: no dataset");
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  for (const DatasetProtocol* d : r.datasets)
    PIXOOD_CHECK(d->name() != dataset->name(), "register_dataset: a dataset named '{}' is registered already",
                 dataset->name());
  r.datasets.push_back(dataset.get());
  r.owned.push_back(std::move(dataset));
}

void check_dataset_inputs(const DatasetProtocol& dataset, const EvalDatasetOptions& o, const DatasetInputNames& n) {
  const DatasetInputs has = dataset.inputs();
  const auto check = [&](bool given, bool DatasetInputs::*field, std::string_view option) {
    if (!given || has.*field) return;
    std::vector<std::string> takers;
    for (const std::string& name : dataset_names())
      if (find_dataset(name).inputs().*field) takers.push_back(name);
    fail("{} applies to {} only", option, joined(takers, " and "));
  };
  check(!o.roi_path.empty(), &DatasetInputs::roi, n.roi);
  check(o.mask_map.has_value(), &DatasetInputs::mask_map, n.mask_map);
  check(!o.mask_suffix.empty(), &DatasetInputs::mask_suffix, n.mask_suffix);
  check(!o.laf_root.empty(), &DatasetInputs::laf_root, n.laf_root);
}

void check_protocols(const DatasetProtocol& dataset, std::span<const std::string> protocols, std::string_view what) {
  const std::vector<std::string> valid = dataset.protocols();
  for (const std::string& p : protocols)
    PIXOOD_CHECK(std::find(valid.begin(), valid.end(), p) != valid.end(), "{} {}: {} has the protocol(s) {}", what, p,
                 dataset.name(), joined(valid, ", "));
}

// ---- EvalDataset ----

EvalDataset EvalDataset::open(std::string_view name, const std::string& root, const EvalDatasetOptions& options) {
  const DatasetProtocol& def = find_dataset(name);
  PIXOOD_CHECK(fs::is_directory(root), "the dataset root '{}' is not a folder", root);
  check_dataset_inputs(def, options);
  DatasetListing l = def.list(root, options);
  EvalDataset d;
  d.definition_ = &def;
  d.root_ = root;
  d.subset_ = std::move(l.subset);
  d.layout_ = std::move(l.layout);
  d.frames_ = std::move(l.frames);
  d.roi_labels_ = std::move(l.roi_labels);
  d.unlabeled_ = l.unlabeled;
  d.mask_map_ = std::move(l.mask_map);
  d.protocols_ = def.protocols();
  PIXOOD_CHECK(!d.frames_.empty(), "{}: no labelled frame under '{}' (layout {}, subset {})", name, root, d.layout_,
               d.subset_);
  std::set<std::string> ids;
  for (const EvalFrame& f : d.frames_)
    PIXOOD_CHECK(ids.insert(f.id).second, "{}: two frames with the id '{}'", name, f.id);
  if (!options.roi_path.empty()) d.set_roi(read_roi(options.roi_path));
  return d;
}

std::string_view EvalDataset::name() const { return definition_->name(); }

std::string EvalDataset::protocol_description(std::string_view protocol) const {
  return definition_->describe_protocol(protocol, *this);
}

bool EvalDataset::needs_derived_roi(std::span<const std::string> protocols) const {
  return !roi_ && definition_->needs_roi(protocols);
}

void EvalDataset::set_roi(RoiMask roi) {
  PIXOOD_CHECK(roi.inside.size() == static_cast<size_t>(roi.width) * static_cast<size_t>(roi.height),
               "ROI mask: {} values for {}x{}", roi.inside.size(), roi.width, roi.height);
  roi_ = std::move(roi);
}

RoiMask EvalDataset::derive_roi(const std::function<void(int64_t, int64_t)>& progress) const {
  return definition_->derive_roi(roi_labels_, progress);
}

std::vector<GroundTruth> EvalDataset::ground_truth(size_t i, std::span<const std::string> protocols) const {
  const EvalFrame& f = frames_.at(i);
  const RawImage raw = read_image(f.label_path);
  std::vector<uint16_t> values = label_values(raw);
  std::vector<GroundTruth> out(protocols.size());
  for (GroundTruth& g : out) {
    g.width = raw.width;
    g.height = raw.height;
  }
  check_protocols(*definition_, protocols);
  definition_->ground_truth(*this, f.label_path, raw, values, protocols, out);
  return out;
}

std::set<uint32_t> EvalDataset::raw_label_values(size_t first, size_t count) const {
  std::set<uint32_t> seen;
  for (size_t i = first; i < frames_.size() && i < first + count; ++i) {
    try {
      for (uint16_t v : label_values(read_image(frames_[i].label_path))) seen.insert(v);
    } catch (const Error&) {
      // unreadable: the pass names it
    }
  }
  return seen;
}

std::string EvalDataset::roi_labels_stamp() const {
  std::string all;
  for (const std::string& p : roi_labels_) {
    const std::optional<FileStamp> st = file_stamp(p);
    all += st ? fmt::format("{}:{}:{}:{}\n", p, st->bytes, st->mtime_ns, st->ctime_ns) : p + ":missing\n";
  }
  return sha256_hex(std::as_bytes(std::span(all)));
}

nlohmann::json EvalDataset::describe() const {
  nlohmann::json j;
  j["dataset"] = name();
  j["root"] = fs::path(root_).lexically_normal().string();  // as given: a report names no machine's absolute paths
  j["subset"] = subset_;
  j["layout"] = layout_;
  j["frames"] = frames_.size();
  j["unlabeled_images"] = unlabeled_;
  int64_t missing_images = 0;
  for (const EvalFrame& f : frames_) missing_images += f.image_path.empty() ? 1 : 0;
  j["frames_without_image"] = missing_images;
  nlohmann::json p = nlohmann::json::object();
  for (const std::string& name : protocols_) p[name] = protocol_description(name);
  j["protocols"] = p;
  if (mask_map_) j["mask_map"] = mask_map_->text();
  definition_->describe(*this, j);
  return j;
}

}  // namespace pixood::eval
