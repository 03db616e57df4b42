// Dataset `laf`, LostAndFound: the leftImg8bit/gtCoarse layout, the testValid/testNoKnown frame lists, road and
// full-frame GT, the ROI.
#include <fmt/format.h>

#include <algorithm>
#include <charconv>

#include "core/check.h"
#include "eval/datasets/laf.h"
#include "eval/datasets_internal.h"

namespace pixood::eval {

namespace fs = std::filesystem;

namespace {

bool is_object(uint16_t id) { return id >= 2 && id <= 200; }

bool all_digits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

int to_int(std::string_view s) {
  int v = 0;
  std::from_chars(s.data(), s.data() + s.size(), v);
  return v;
}

}  // namespace

std::optional<LafId> parse_laf_id(std::string_view fid) {
  // ([0-9]{2})_(.*)_([0-9]{6})_([0-9]{6}), with the scene name as long as the rest allows.
  if (fid.size() < 2 + 1 + 1 + 1 + 6 + 1 + 6) return std::nullopt;
  const std::string_view nn = fid.substr(0, 2), seq = fid.substr(fid.size() - 13, 6),
                         frame = fid.substr(fid.size() - 6);
  if (!all_digits(nn) || !all_digits(seq) || !all_digits(frame) || fid[2] != '_' || fid[fid.size() - 14] != '_' ||
      fid[fid.size() - 7] != '_')
    return std::nullopt;
  LafId id;
  id.scene_id = to_int(nn);
  id.scene_name = std::string(fid.substr(3, fid.size() - 14 - 3));
  id.sequence = to_int(seq);
  id.frame = to_int(frame);
  return id;
}

std::string LafId::scene_folder() const { return fmt::format("{:02d}_{}", scene_id, scene_name); }

void laf_road_gt(std::span<const uint16_t> ids, std::span<uint8_t> out) {
  PIXOOD_CHECK(ids.size() == out.size(), "laf_road_gt: {} ids, {} outputs", ids.size(), out.size());
  for (size_t i = 0; i < ids.size(); ++i) out[i] = ids[i] == 1 ? kNegative : is_object(ids[i]) ? kPositive : kVoid;
}

void laf_full_gt(std::span<const uint16_t> ids, std::span<const uint8_t> roi, std::span<uint8_t> out) {
  PIXOOD_CHECK(ids.size() == out.size() && roi.size() == ids.size(), "laf_full_gt: {} ids, {} ROI, {} outputs",
               ids.size(), roi.size(), out.size());
  for (size_t i = 0; i < ids.size(); ++i) out[i] = is_object(ids[i]) ? kPositive : roi[i] ? kNegative : kVoid;
}

RoiMask derive_laf_roi(std::span<const std::string> label_paths,
                       const std::function<void(int64_t, int64_t)>& progress) {
  PIXOOD_CHECK(!label_paths.empty(), "ROI derivation: no label files");
  int w = 0, h = 0;
  std::vector<uint8_t> ever;  // [H, W]: 1 where some frame has a non-zero labelId
  for (size_t k = 0; k < label_paths.size(); ++k) {
    const RawImage raw = read_image(label_paths[k]);
    if (k == 0) {
      w = raw.width;
      h = raw.height;
      ever.assign(static_cast<size_t>(w) * static_cast<size_t>(h), 0);
    }
    PIXOOD_CHECK(raw.width == w && raw.height == h, "ROI derivation: {} is {}x{}, the first label {} is {}x{}",
                 label_paths[k], raw.width, raw.height, label_paths[0], w, h);
    const std::vector<uint16_t> v = label_values(raw);
    for (size_t i = 0; i < v.size(); ++i) ever[i] |= v[i] != 0 ? 1 : 0;
    if (progress) progress(static_cast<int64_t>(k + 1), static_cast<int64_t>(label_paths.size()));
  }
  const int band_top = h - h / kRoiBandDivisor;
  std::vector<int> cut(static_cast<size_t>(w), -1);  // first void row of each column; -1 = undecided
  for (int x = 0; x < w; ++x)
    for (int y = h - 1; y >= band_top; --y)
      if (ever[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)]) {
        cut[static_cast<size_t>(x)] = y + 1;
        break;
      }
  std::vector<int> filled(cut);
  for (int x = 0; x < w; ++x) {
    if (cut[static_cast<size_t>(x)] >= 0) continue;
    int best = h;
    for (int d = 1; d < w; ++d) {
      if (x - d >= 0 && cut[static_cast<size_t>(x - d)] >= 0) {
        best = cut[static_cast<size_t>(x - d)];
        break;
      }
      if (x + d < w && cut[static_cast<size_t>(x + d)] >= 0) {
        best = cut[static_cast<size_t>(x + d)];
        break;
      }
    }
    filled[static_cast<size_t>(x)] = best;
  }
  RoiMask r;
  r.width = w;
  r.height = h;
  r.source = "derived";
  r.inside.assign(ever.size(), 1);
  for (int x = 0; x < w; ++x)
    for (int y = filled[static_cast<size_t>(x)]; y < h; ++y)
      r.inside[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] = 0;
  return r;
}

namespace {

// leftImg8bit/<split>/<NN_Scene>/<fid>_leftImg8bit.<png|webp|jpg> + gtCoarse/<split>/<NN_Scene>/<fid>_gtCoarse_labelIds.png
DatasetListing list_laf(const std::string& root_dir, const EvalDatasetOptions& o) {
  const fs::path root(root_dir);
  DatasetListing d;
  d.subset = o.subset.empty() ? "test" : o.subset;
  const std::string& s = d.subset;
  PIXOOD_CHECK(s == "test" || s == "testValid" || s == "testNoKnown" || s == "train" || s == "trainValid",
               "laf: unknown subset '{}' (test, testValid, testNoKnown, train, trainValid)", s);
  const std::string split = s.substr(0, 4) == "test" ? "test" : "train";
  const fs::path images = root / "leftImg8bit" / split, labels = root / "gtCoarse" / split;
  require_dir(images, "laf (leftImg8bit/<split>/<scene>/)");
  require_dir(labels, "laf (gtCoarse/<split>/<scene>/)");
  std::vector<fs::path> files;
  std::string ext_used;
  for (const char* ext : {".png", ".webp", ".jpg"}) {  // SMIYC's discovery order
    files.clear();
    for (const fs::path& rel : list_files(images, {ext}, true)) {
      const std::string stem = rel.stem().string();
      if (stem.size() > 12 && stem.substr(stem.size() - 12) == "_leftImg8bit" && rel.has_parent_path())
        files.push_back(rel);
    }
    if (!files.empty()) {
      ext_used = ext;
      break;
    }
  }
  d.layout = fmt::format("LostAndFound: leftImg8bit/{0}/<NN_Scene>/<fid>_leftImg8bit{1} + "
                         "gtCoarse/{0}/<NN_Scene>/<fid>_gtCoarse_labelIds.png",
                         split, ext_used);
  std::vector<EvalFrame> all;
  for (const fs::path& rel : files) {
    const std::string stem = rel.stem().string();
    const std::string fid = stem.substr(0, stem.size() - 12);
    PIXOOD_CHECK(parse_laf_id(fid).has_value(), "laf: '{}' is not named <NN>_<Scene>_<seq:06d>_<frame:06d>_leftImg8bit",
                 (images / rel).string());
    const fs::path label = labels / rel.parent_path() / (fid + "_gtCoarse_labelIds.png");
    PIXOOD_CHECK(fs::is_regular_file(label), "laf: image '{}' has no label '{}'", (images / rel).string(),
                 label.string());
    fs::path id = rel;
    id.replace_extension();
    all.push_back({id.generic_string(), stem, (images / rel).string(), label.string()});
  }
  // Frames sorted by frame id, as SMIYC sorts them before applying the index lists.
  std::stable_sort(all.begin(), all.end(), [](const EvalFrame& a, const EvalFrame& b) { return a.name < b.name; });
  for (const EvalFrame& f : all) d.roi_labels.push_back(f.label_path);

  std::vector<bool> keep(all.size(), true);
  if (s == "testValid" || s == "testNoKnown" || s == "trainValid") {
    const bool test = split == "test";
    const size_t expected = static_cast<size_t>(test ? kLafTestFrames : kLafTrainFrames);
    PIXOOD_CHECK(all.size() == expected,
                 "laf subset {}: its frame list holds indices into the {} LostAndFound {} frames, but {} has {}", s,
                 expected, split, images.string(), all.size());
    if (test) {
      for (int i : kLafTestInvalidIndices) keep[static_cast<size_t>(i)] = false;
    } else {
      for (int i : kLafTrainInvalidIndices) keep[static_cast<size_t>(i)] = false;
    }
  }
  for (size_t i = 0; i < all.size(); ++i) {
    if (!keep[i]) continue;
    if (s == "testNoKnown") {
      const std::string fid = all[i].name.substr(0, all[i].name.size() - 12);
      if (std::any_of(kLafNoKnownPrefixes.begin(), kLafNoKnownPrefixes.end(),
                      [&](std::string_view p) { return fid.substr(0, p.size()) == p; }))
        continue;
    }
    d.frames.push_back(all[i]);
  }
  return d;
}

class LafDataset final : public DatasetProtocol {
 public:
  std::string_view name() const override { return "laf"; }
  std::vector<std::string> protocols() const override { return {"road", "full"}; }
  Track default_track() const override { return Track::Obstacle; }
  DatasetInputs inputs() const override { return {.roi = true}; }
  DatasetListing list(const std::string& root, const EvalDatasetOptions& o) const override { return list_laf(root, o); }

  std::string describe_protocol(std::string_view protocol, const EvalDataset& d) const override {
    if (protocol == "road")
      return "road region: 0 = free space (labelIds 1), 1 = objects (labelIds 2-200), everything else void";
    return fmt::format("full frame: 0 inside the ROI ({}), 1 = objects (labelIds 2-200), void outside the ROI",
                       d.roi() ? d.roi()->source : "derived from the labels' ego-vehicle band");
  }

  bool needs_roi(std::span<const std::string> protocols) const override {
    return std::find(protocols.begin(), protocols.end(), "full") != protocols.end();
  }

  void ground_truth(const EvalDataset& d, const std::string& file, const RawImage& /*raw*/,
                    const std::vector<uint16_t>& ids, std::span<const std::string> protocols,
                    std::vector<GroundTruth>& out) const override {
    for (size_t k = 0; k < protocols.size(); ++k) {
      GroundTruth& g = out[k];
      g.labels.resize(ids.size());
      if (protocols[k] == "road") {
        laf_road_gt(ids, g.labels);
      } else {
        PIXOOD_CHECK(d.roi().has_value(), "{}: full-frame protocol without a ROI (give the roi or derive it first)",
                     file);
        PIXOOD_CHECK(d.roi()->width == g.width && d.roi()->height == g.height,
                     "{}: the label is {}x{} but the full-frame ROI ({}) is {}x{}", file, g.width, g.height,
                     d.roi()->source, d.roi()->width, d.roi()->height);
        laf_full_gt(ids, d.roi()->inside, g.labels);
      }
    }
  }

  RoiMask derive_roi(std::span<const std::string> labels,
                     const std::function<void(int64_t, int64_t)>& progress) const override {
    return derive_laf_roi(labels, progress);
  }

  std::string roi_derivation() const override {
    return fmt::format(
        "bottom 1/{} of the frame: per column, pixels below the lowest non-zero labelId of any frame of the split "
        "are void; columns without one take the nearest column's cut",
        kRoiBandDivisor);
  }

  void describe(const EvalDataset& d, nlohmann::json& j) const override {
    nlohmann::json r;
    r["source"] = d.roi() ? d.roi()->source : "not set";
    if (d.roi()) {
      const PixelCounts c = count_pixels(d.roi()->inside);
      r["size"] = {d.roi()->width, d.roi()->height};
      r["excluded_pixels"] = c.negatives;  // count_pixels counts the 0s (outside) as "negatives"
    }
    r["derivation"] = roi_derivation();
    j["roi"] = r;
  }
};

}  // namespace

const DatasetProtocol& laf_dataset() { return dataset_instance<LafDataset>(); }

}  // namespace pixood::eval
