// Evaluation datasets: mask maps, file listing, Fishyscapes LaF, SMIYC RoadAnomaly21/RoadObstacle21, OSDaR-AR, folders.
#include "eval/datasets.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <set>

#include "core/check.h"
#include "eval/datasets_internal.h"
#include "io/regular_file.h"
#include "io/sha256.h"

namespace pixood::eval {

namespace fs = std::filesystem;

namespace {

constexpr std::array<std::string_view, 6> kKindNames = {"laf", "fs_laf", "ra21", "ro21", "osdar_ar", "folder"};
const std::vector<std::string> kImageExts = {".png", ".jpg", ".jpeg", ".webp"};

// SMIYC DatasetObstacleTrack.SCENES_ALL and its named splits.
constexpr std::array<std::string_view, 12> kRo21Scenes = {
    "curvy-street", "one-way-street", "gravel",     "greyasphalt", "motorway", "paving",
    "darkasphalt",  "darkasphalt2",   "snowstorm1", "snowstorm2",  "driveway", "validation"};
constexpr std::array<std::string_view, 6> kRo21Subsets = {"all", "test", "validation", "noNight", "night",
                                                          "snowstorm"};
// ObstacleTrack-validation drops these frames of the validation scene.
constexpr std::array<std::string_view, 10> kRo21ValidationExcluded = {
    "validation_19", "validation_21", "validation_22", "validation_23", "validation_24",
    "validation_25", "validation_26", "validation_27", "validation_28", "validation_29"};

bool starts_with(std::string_view s, std::string_view prefix) { return s.substr(0, prefix.size()) == prefix; }

bool ends_with(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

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

std::string_view dataset_kind_name(DatasetKind kind) { return kKindNames[static_cast<size_t>(kind)]; }

DatasetKind parse_dataset_kind(std::string_view name) {
  for (size_t i = 0; i < kKindNames.size(); ++i)
    if (kKindNames[i] == name) return static_cast<DatasetKind>(i);
  fail("unknown dataset '{}' (one of laf, fs_laf, ra21, ro21, osdar_ar, folder)", name);
}

MaskMap MaskMap::parse(std::string_view text, std::string_view option) {
  MaskMap m;
  auto bad = [&](std::string_view why) -> void {
    fail("{}: bad mask map '{}': {} (expected value:class pairs like '0:0,255:1,128:255', class 0, 1 or 255, "
         "'*' for every other value)",
         option, text, why);
  };
  if (text.empty()) bad("empty");
  size_t pos = 0;
  while (pos <= text.size()) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    const std::string_view item = text.substr(pos, comma - pos);
    const size_t colon = item.find(':');
    if (colon == std::string_view::npos) bad(fmt::format("'{}' has no ':'", item));
    const std::string_view key = item.substr(0, colon), val = item.substr(colon + 1);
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
    if (comma == text.size()) break;
    pos = comma + 1;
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

bool ro21_keeps(std::string_view subset, std::string_view fid) {
  const std::string_view scene = fid.substr(0, fid.find('_'));
  auto in = [&](std::initializer_list<std::string_view> scenes) {
    return std::find(scenes.begin(), scenes.end(), scene) != scenes.end();
  };
  if (std::find(kRo21Scenes.begin(), kRo21Scenes.end(), scene) == kRo21Scenes.end()) return false;
  if (subset == "all") return true;
  if (subset == "test") return !in({"snowstorm1", "snowstorm2", "driveway", "validation"});
  if (subset == "noNight") return !in({"driveway"});
  if (subset == "night") return in({"driveway"});
  if (subset == "snowstorm") return in({"snowstorm1", "snowstorm2"});
  if (subset == "validation") {
    if (!in({"validation"})) return false;
    for (std::string_view p : kRo21ValidationExcluded)
      if (starts_with(fid, p)) return false;
    return true;
  }
  fail("ro21: unknown subset '{}'", subset);
}

std::span<const std::string_view> ro21_subsets() { return kRo21Subsets; }

// Fishyscapes LaF: RbA's `fishyscapes_lostandfound/<NNNN>_<lafid>_labels.png` + `laf_images/<lafid>_leftImg8bit.png`,
// or SMIYC's `labels/<subset>/<lafid>_fishy-labels.png` with images in `images/` or a LaF root.
void DatasetBuilder::fs_laf(EvalDataset& d, const EvalDatasetOptions& o) {
  const fs::path root(d.root_);
  d.protocols_ = {"labels"};
  std::vector<std::pair<std::string, std::string>> found;  // (lafid, label path)
  std::vector<fs::path> image_dirs;
  if (fs::is_directory(root / "fishyscapes_lostandfound")) {
    PIXOOD_CHECK(o.subset.empty() || o.subset == "all", "fs_laf: the RbA layout has no subsets (got --subset {})",
                 o.subset);
    d.layout_ = "RbA: fishyscapes_lostandfound/<NNNN>_<lafid>_labels.png + laf_images/<lafid>_leftImg8bit.png";
    d.subset_ = "all";
    for (const fs::path& rel : list_files(root / "fishyscapes_lostandfound", {".png"}, false)) {
      const std::string f = rel.filename().string();
      PIXOOD_CHECK(f.size() > 5 + 11 && f[4] == '_' && ends_with(f, "_labels.png"),
                   "fs_laf: label file '{}' is not named <NNNN>_<lafid>_labels.png", (root / rel).string());
      found.emplace_back(f.substr(5, f.size() - 5 - 11), (root / "fishyscapes_lostandfound" / rel).string());
    }
    image_dirs.push_back(root / "laf_images");
  } else if (fs::is_directory(root / "labels")) {
    d.subset_ = o.subset.empty() ? "val" : o.subset;
    d.layout_ = fmt::format("SMIYC: labels/{}/<lafid>_fishy-labels.png + images/<lafid>_leftImg8bit.*", d.subset_);
    require_dir(root / "labels" / d.subset_, "fs_laf (SMIYC layout, --subset names the labels/ subfolder)");
    for (const fs::path& rel : list_files(root / "labels" / d.subset_, {".png"}, false)) {
      const std::string f = rel.filename().string();
      if (!ends_with(f, "_fishy-labels.png")) continue;
      found.emplace_back(f.substr(0, f.size() - 17), (root / "labels" / d.subset_ / rel).string());
    }
    image_dirs.push_back(root / "images");
  } else {
    fail("fs_laf: '{}' has neither fishyscapes_lostandfound/ (RbA layout) nor labels/ (SMIYC layout)", d.root_);
  }
  for (const auto& [lafid, label] : found) {
    EvalFrame f;
    f.name = lafid + "_leftImg8bit";
    f.id = f.name;
    f.label_path = label;
    if (!o.laf_root.empty()) {
      const std::optional<LafId> id = parse_laf_id(lafid);
      PIXOOD_CHECK(id.has_value(), "fs_laf: '{}' does not name a LostAndFound frame", label);
      for (const char* split : {"test", "train"}) {
        f.image_path = first_existing(fs::path(o.laf_root) / "leftImg8bit" / split / id->scene_folder() / f.name,
                                      kImageExts);
        if (!f.image_path.empty()) break;
      }
    }
    for (size_t k = 0; k < image_dirs.size() && f.image_path.empty(); ++k)
      f.image_path = first_existing(image_dirs[k] / f.name, kImageExts);
    d.frames_.push_back(std::move(f));
  }
}

// SMIYC `dataset_AnomalyTrack` / `dataset_ObstacleTrack`: images/<fid>.<jpg|webp|png> and
// labels_masks/<fid>_labels_semantic.png (0 usual, 1 anomaly, 255 void). Images without labels are the held-out test.
void DatasetBuilder::smiyc(EvalDataset& d, const EvalDatasetOptions& o) {
  const fs::path root(d.root_);
  const bool obstacle = d.kind_ == DatasetKind::Ro21;
  const std::string what = obstacle ? "ro21" : "ra21";
  require_dir(root / "images", what + " (SMIYC layout images/ + labels_masks/)");
  require_dir(root / "labels_masks", what + " (SMIYC layout images/ + labels_masks/)");
  d.protocols_ = {"labels"};
  d.subset_ = o.subset.empty() ? "all" : o.subset;
  if (obstacle) {
    PIXOOD_CHECK(std::find(kRo21Subsets.begin(), kRo21Subsets.end(), d.subset_) != kRo21Subsets.end(),
                 "ro21: unknown subset '{}' (all, test, validation, noNight, night, snowstorm)", d.subset_);
  } else {
    PIXOOD_CHECK(d.subset_ == "all", "ra21: unknown subset '{}' (all)", d.subset_);
  }
  // SMIYC globs one image format per track; take the first extension that has files.
  const std::vector<std::string> order =
      obstacle ? std::vector<std::string>{".webp", ".png", ".jpg", ".jpeg"} : std::vector<std::string>{".jpg", ".jpeg", ".png", ".webp"};
  std::vector<fs::path> images;
  std::string ext_used;
  for (const std::string& ext : order) {
    images = list_files(root / "images", {ext}, false);
    if (!images.empty()) {
      ext_used = ext;
      break;
    }
  }
  d.layout_ = fmt::format("SMIYC: images/<fid>{} + labels_masks/<fid>_labels_semantic.png", ext_used);
  for (const fs::path& rel : images) {
    const std::string fid = rel.stem().string();
    if (obstacle && !ro21_keeps(d.subset_, fid)) continue;
    const fs::path label = root / "labels_masks" / (fid + "_labels_semantic.png");
    if (!fs::is_regular_file(label)) {
      ++d.unlabeled_;
      continue;
    }
    d.frames_.push_back({fid, fid, (root / "images" / rel).string(), label.string()});
  }
}

// OSDaR-AR images/<seq>/<frame>.png + masks/<seq>/<frame>.png, or a generic images/ + masks/ folder pair.
void DatasetBuilder::folder(EvalDataset& d, const EvalDatasetOptions& o) {
  const fs::path root(d.root_);
  const bool osdar = d.kind_ == DatasetKind::OsdarAr;
  const std::string what = osdar ? "osdar_ar (images/<seq>/<frame> + masks/<seq>/<frame>.png)"
                                 : "folder (images/ + masks/)";
  // masks/, or labels/ (the name fit's folder dataset used): one folder dataset layout for both commands.
  std::error_code ec;
  const bool has_masks = fs::is_directory(root / "masks", ec), has_labels = fs::is_directory(root / "labels", ec);
  PIXOOD_CHECK(!(has_masks && has_labels), "{}: '{}' has both masks/ and labels/; keep one (masks/ is the name, "
               "labels/ the older one)", dataset_kind_name(d.kind_), root.string());
  const std::string masks_dir = has_labels ? "labels" : "masks";
  require_dir(root / "images", what);
  require_dir(root / masks_dir, what);
  PIXOOD_CHECK(o.subset.empty() || o.subset == "all", "{}: no subsets (got --subset {})",
               dataset_kind_name(d.kind_), o.subset);
  d.subset_ = "all";
  d.protocols_ = {osdar ? "full" : "labels"};
  d.mask_map_ = MaskMap::parse(o.mask_map.empty() ? (osdar ? "0:0,*:1" : "0:0,1:1,*:255") : o.mask_map);
  const std::string suffix = osdar ? "" : o.mask_suffix;
  d.layout_ = fmt::format("images/<rel>.<png|jpg> + {}/<rel>{}.png, mask map {}", masks_dir, suffix,
                          d.mask_map_->text());
  for (const fs::path& rel : list_files(root / "images", {".png", ".jpg", ".jpeg"}, true)) {
    fs::path stem = rel;
    stem.replace_extension();
    fs::path mask = root / masks_dir / stem;
    mask += suffix + ".png";
    PIXOOD_CHECK(fs::is_regular_file(mask), "{}: image '{}' has no mask '{}'", dataset_kind_name(d.kind_),
                 (root / "images" / rel).string(), mask.string());
    d.frames_.push_back({stem.generic_string(), rel.stem().string(), (root / "images" / rel).string(), mask.string()});
  }
}

EvalDataset EvalDataset::open(DatasetKind kind, const std::string& root, const EvalDatasetOptions& options) {
  PIXOOD_CHECK(fs::is_directory(root), "--root '{}' is not a folder", root);
  EvalDataset d;
  d.kind_ = kind;
  d.root_ = root;
  PIXOOD_CHECK(options.mask_map.empty() || kind == DatasetKind::OsdarAr || kind == DatasetKind::Folder,
               "--mask-map applies to osdar_ar and folder only");
  PIXOOD_CHECK(options.roi_path.empty() || kind == DatasetKind::Laf, "--roi applies to laf only");
  switch (kind) {
    case DatasetKind::Laf: DatasetBuilder::laf(d, options); break;
    case DatasetKind::FsLaf: DatasetBuilder::fs_laf(d, options); break;
    case DatasetKind::Ra21:
    case DatasetKind::Ro21: DatasetBuilder::smiyc(d, options); break;
    case DatasetKind::OsdarAr:
    case DatasetKind::Folder: DatasetBuilder::folder(d, options); break;
  }
  PIXOOD_CHECK(!d.frames_.empty(), "{}: no labelled frame under '{}' (layout {}, subset {})", dataset_kind_name(kind),
               root, d.layout_, d.subset_);
  std::set<std::string> ids;
  for (const EvalFrame& f : d.frames_)
    PIXOOD_CHECK(ids.insert(f.id).second, "{}: two frames with the id '{}'", dataset_kind_name(kind), f.id);
  if (!options.roi_path.empty()) d.set_roi(read_roi(options.roi_path));
  return d;
}

std::string EvalDataset::protocol_description(std::string_view protocol) const {
  if (kind_ == DatasetKind::Laf && protocol == "road")
    return "road region: 0 = free space (labelIds 1), 1 = objects (labelIds 2-200), everything else void";
  if (kind_ == DatasetKind::Laf && protocol == "full")
    return fmt::format("full frame: 0 inside the ROI ({}), 1 = objects (labelIds 2-200), void outside the ROI",
                       roi_ ? roi_->source : "derived from the labels' ego-vehicle band");
  if (kind_ == DatasetKind::FsLaf) return "Fishyscapes labels: 0 = in-distribution, 1 = anomaly, anything else void";
  if (kind_ == DatasetKind::Ra21 || kind_ == DatasetKind::Ro21)
    return "SMIYC labels_semantic: 0 = usual, 1 = anomaly, anything else void";
  return fmt::format("{}: mask values mapped by {}", kind_ == DatasetKind::OsdarAr ? "full frame" : "masks",
                     mask_map_ ? mask_map_->text() : "?");
}

void EvalDataset::check_protocol(std::string_view protocol) const {
  if (std::find(protocols_.begin(), protocols_.end(), protocol) != protocols_.end()) return;
  std::string valid;
  for (const std::string& p : protocols_) valid += (valid.empty() ? "" : ", ") + p;
  fail("--protocol {}: {} has the protocol(s) {}", protocol, dataset_kind_name(kind_), valid);
}

bool EvalDataset::needs_derived_roi(std::span<const std::string> protocols) const {
  return kind_ == DatasetKind::Laf && !roi_ && std::find(protocols.begin(), protocols.end(), "full") != protocols.end();
}

void EvalDataset::set_roi(RoiMask roi) {
  PIXOOD_CHECK(roi.inside.size() == static_cast<size_t>(roi.width) * static_cast<size_t>(roi.height),
               "ROI mask: {} values for {}x{}", roi.inside.size(), roi.width, roi.height);
  roi_ = std::move(roi);
}

RoiMask EvalDataset::derive_roi(const std::function<void(int64_t, int64_t)>& progress) const {
  PIXOOD_CHECK(kind_ == DatasetKind::Laf, "only LostAndFound has a derived ROI");
  return derive_laf_roi(split_labels_, progress);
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
  for (const std::string& p : protocols) check_protocol(p);
  if (kind_ == DatasetKind::Laf) {
    DatasetBuilder::laf_ground_truth(*this, f.label_path, values, protocols, out);
    return out;
  }
  if (mask_map_ && raw.channels >= 3) {
    const auto ch = static_cast<size_t>(raw.channels);
    for (size_t p = 0; p < values.size(); ++p)
      PIXOOD_CHECK(raw.samples[p * ch] == raw.samples[p * ch + 1] && raw.samples[p * ch] == raw.samples[p * ch + 2],
                   "{}: a colour mask (pixel {} is not gray); masks must be single-valued per pixel", f.label_path, p);
  }
  if (mask_map_) mapped_gt(values, *mask_map_, f.label_path, out[0].labels);
  else binary_gt(values, out[0].labels);
  for (size_t k = 1; k < out.size(); ++k) out[k].labels = out[0].labels;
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

std::string EvalDataset::split_labels_stamp() const {
  std::string all;
  for (const std::string& p : split_labels_) {
    const std::optional<FileStamp> st = file_stamp(p);
    all += st ? fmt::format("{}:{}:{}:{}\n", p, st->bytes, st->mtime_ns, st->ctime_ns) : p + ":missing\n";
  }
  return sha256_hex(std::as_bytes(std::span(all)));
}

nlohmann::json EvalDataset::describe() const {
  nlohmann::json j;
  j["dataset"] = dataset_kind_name(kind_);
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
  if (kind_ == DatasetKind::Laf) {
    nlohmann::json r;
    r["source"] = roi_ ? roi_->source : "not set";
    if (roi_) {
      const PixelCounts c = count_pixels(roi_->inside);
      r["size"] = {roi_->width, roi_->height};
      r["excluded_pixels"] = c.negatives;  // count_pixels counts the 0s (outside) as "negatives"
    }
    r["derivation"] = fmt::format(
        "bottom 1/{} of the frame: per column, pixels below the lowest non-zero labelId of any frame of the split "
        "are void; columns without one take the nearest column's cut",
        kRoiBandDivisor);
    j["roi"] = r;
  }
  return j;
}

}  // namespace pixood::eval
