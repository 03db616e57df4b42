// Helpers for the dataset implementations (eval/datasets/*.cpp): file listing and the layouts several share.
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "eval/dataset_protocol.h"
#include "pixood/image.h"

namespace pixood::eval {

// A dataset's one instance, for its NAME_dataset() registration function (datasets.cpp).
template <class Dataset>
const DatasetProtocol& dataset_instance() {
  static const Dataset d;
  return d;
}

// The image extensions the layouts accept, in SMIYC's discovery order.
inline const std::vector<std::string> kImageExts = {".png", ".jpg", ".jpeg", ".webp"};

// Regular files below `dir` (recursively when `recursive`) whose lower-cased extension is one of `exts` (".png"),
// as paths relative to `dir`, sorted.
std::vector<std::filesystem::path> list_files(const std::filesystem::path& dir, const std::vector<std::string>& exts,
                                              bool recursive);
std::string lower(std::string s);
bool ends_with(std::string_view s, std::string_view suffix);
// Checks that `path` is a folder, naming the layout that expected it.
void require_dir(const std::filesystem::path& path, std::string_view what);
// The first existing file among `stem + ext` for ext in `exts`, or "".
std::string first_existing(const std::filesystem::path& stem, const std::vector<std::string>& exts);
// The label's samples of channel 0 (the label value), [H, W].
std::vector<uint16_t> label_values(const RawImage& raw);

// SMIYC's `dataset_AnomalyTrack` / `dataset_ObstacleTrack` layout: images/<fid>.<ext> (the first of `ext_order`
// that has files) + labels_masks/<fid>_labels_semantic.png; images without a label are counted as unlabeled.
// `keep(fid)` selects the subset's frames.
DatasetListing list_smiyc_track(const std::string& root, std::string_view name,
                                const std::vector<std::string>& ext_order, const std::string& subset,
                                const std::function<bool(std::string_view)>& keep);
// images/<rel>.<png|jpg> + masks/<rel><mask_suffix>.png (or labels/, the name `pixood fit` used; not both), mask
// values mapped by options.mask_map or `default_map`. `layout` names the expected layout in errors.
DatasetListing list_mask_folders(const std::string& root, std::string_view name, std::string_view layout,
                                 const EvalDatasetOptions& options, std::string_view default_map,
                                 const std::string& mask_suffix);

}  // namespace pixood::eval
