// Dataset `fs_laf`, Fishyscapes LostAndFound: RbA's `fishyscapes_lostandfound/<NNNN>_<lafid>_labels.png` +
// `laf_images/<lafid>_leftImg8bit.png`, or SMIYC's `labels/<subset>/<lafid>_fishy-labels.png` with images in
// `images/` or a LaF root. Labels: 0, 1, anything else void (the default ground truth).
#include <fmt/format.h>

#include "core/check.h"
#include "eval/datasets/laf.h"
#include "eval/datasets_internal.h"

namespace pixood::eval {

namespace fs = std::filesystem;

namespace {

DatasetListing list_fs_laf(const std::string& root_dir, const EvalDatasetOptions& o) {
  const fs::path root(root_dir);
  DatasetListing d;
  std::vector<std::pair<std::string, std::string>> found;  // (lafid, label path)
  std::vector<fs::path> image_dirs;
  if (fs::is_directory(root / "fishyscapes_lostandfound")) {
    PIXOOD_CHECK(o.subset.empty() || o.subset == "all", "fs_laf: the RbA layout has no subsets (got subset {})",
                 o.subset);
    d.layout = "RbA: fishyscapes_lostandfound/<NNNN>_<lafid>_labels.png + laf_images/<lafid>_leftImg8bit.png";
    d.subset = "all";
    for (const fs::path& rel : list_files(root / "fishyscapes_lostandfound", {".png"}, false)) {
      const std::string f = rel.filename().string();
      PIXOOD_CHECK(f.size() > 5 + 11 && f[4] == '_' && ends_with(f, "_labels.png"),
                   "fs_laf: label file '{}' is not named <NNNN>_<lafid>_labels.png", (root / rel).string());
      found.emplace_back(f.substr(5, f.size() - 5 - 11), (root / "fishyscapes_lostandfound" / rel).string());
    }
    image_dirs.push_back(root / "laf_images");
  } else if (fs::is_directory(root / "labels")) {
    d.subset = o.subset.empty() ? "val" : o.subset;
    d.layout = fmt::format("SMIYC: labels/{}/<lafid>_fishy-labels.png + images/<lafid>_leftImg8bit.*", d.subset);
    require_dir(root / "labels" / d.subset, "fs_laf (SMIYC layout, the subset names the labels/ subfolder)");
    for (const fs::path& rel : list_files(root / "labels" / d.subset, {".png"}, false)) {
      const std::string f = rel.filename().string();
      if (!ends_with(f, "_fishy-labels.png")) continue;
      found.emplace_back(f.substr(0, f.size() - 17), (root / "labels" / d.subset / rel).string());
    }
    image_dirs.push_back(root / "images");
  } else {
    fail("fs_laf: '{}' has neither fishyscapes_lostandfound/ (RbA layout) nor labels/ (SMIYC layout)", root_dir);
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
    d.frames.push_back(std::move(f));
  }
  return d;
}

class FsLafDataset final : public DatasetProtocol {
 public:
  std::string_view name() const override { return "fs_laf"; }
  std::vector<std::string> protocols() const override { return {"labels"}; }
  Track default_track() const override { return Track::Anomaly; }
  DatasetInputs inputs() const override { return {.laf_root = true}; }
  DatasetListing list(const std::string& root, const EvalDatasetOptions& o) const override {
    return list_fs_laf(root, o);
  }
  std::string describe_protocol(std::string_view, const EvalDataset&) const override {
    return "Fishyscapes labels: 0 = in-distribution, 1 = anomaly, anything else void";
  }
};

}  // namespace

const DatasetProtocol& fs_laf_dataset() { return dataset_instance<FsLafDataset>(); }

}  // namespace pixood::eval
