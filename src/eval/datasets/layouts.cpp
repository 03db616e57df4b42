// The layouts several datasets share: SMIYC's tracks (ra21, ro21) and image + mask folders (osdar_ar, folder).
#include <fmt/format.h>

#include "core/check.h"
#include "eval/datasets_internal.h"

namespace pixood::eval {

namespace fs = std::filesystem;

DatasetListing list_smiyc_track(const std::string& root_dir, std::string_view name,
                                const std::vector<std::string>& ext_order, const std::string& subset,
                                const std::function<bool(std::string_view)>& keep) {
  const fs::path root(root_dir);
  const std::string what = fmt::format("{} (SMIYC layout images/ + labels_masks/)", name);
  require_dir(root / "images", what);
  require_dir(root / "labels_masks", what);
  DatasetListing d;
  d.subset = subset;
  // SMIYC globs one image format per track; take the first extension that has files.
  std::vector<fs::path> images;
  std::string ext_used;
  for (const std::string& ext : ext_order) {
    images = list_files(root / "images", {ext}, false);
    if (!images.empty()) {
      ext_used = ext;
      break;
    }
  }
  d.layout = fmt::format("SMIYC: images/<fid>{} + labels_masks/<fid>_labels_semantic.png", ext_used);
  for (const fs::path& rel : images) {
    const std::string fid = rel.stem().string();
    if (!keep(fid)) continue;
    const fs::path label = root / "labels_masks" / (fid + "_labels_semantic.png");
    if (!fs::is_regular_file(label)) {
      ++d.unlabeled;
      continue;
    }
    d.frames.push_back({fid, fid, (root / "images" / rel).string(), label.string()});
  }
  return d;
}

DatasetListing list_mask_folders(const std::string& root_dir, std::string_view name, std::string_view layout,
                                 const EvalDatasetOptions& o, std::string_view default_map,
                                 const std::string& suffix) {
  const fs::path root(root_dir);
  // masks/, or labels/ (the name fit's folder dataset used): one folder dataset layout for both commands.
  std::error_code ec;
  const bool has_masks = fs::is_directory(root / "masks", ec), has_labels = fs::is_directory(root / "labels", ec);
  PIXOOD_CHECK(!(has_masks && has_labels), "{}: '{}' has both masks/ and labels/; keep one (masks/ is the name, "
               "labels/ the older one)", name, root.string());
  const std::string masks_dir = has_labels ? "labels" : "masks";
  const std::string what = fmt::format("{} ({})", name, layout);
  require_dir(root / "images", what);
  require_dir(root / masks_dir, what);
  PIXOOD_CHECK(o.subset.empty() || o.subset == "all", "{}: no subsets (got subset {})", name, o.subset);
  DatasetListing d;
  d.subset = "all";
  d.mask_map = o.mask_map ? *o.mask_map : MaskMap::parse(default_map);
  d.layout = fmt::format("images/<rel>.<png|jpg> + {}/<rel>{}.png, mask map {}", masks_dir, suffix,
                         d.mask_map->text());
  for (const fs::path& rel : list_files(root / "images", {".png", ".jpg", ".jpeg"}, true)) {
    fs::path stem = rel;
    stem.replace_extension();
    fs::path mask = root / masks_dir / stem;
    mask += suffix + ".png";
    PIXOOD_CHECK(fs::is_regular_file(mask), "{}: image '{}' has no mask '{}'", name, (root / "images" / rel).string(),
                 mask.string());
    d.frames.push_back({stem.generic_string(), rel.stem().string(), (root / "images" / rel).string(), mask.string()});
  }
  return d;
}

}  // namespace pixood::eval
