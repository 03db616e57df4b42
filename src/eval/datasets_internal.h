// Internals shared by the dataset listers (datasets.cpp, laf.cpp): file listing and the builder that fills EvalDataset.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "eval/datasets.h"
#include "pixood/image.h"

namespace pixood::eval {

// Regular files below `dir` (recursively when `recursive`) whose lower-cased extension is one of `exts` (".png"),
// as paths relative to `dir`, sorted.
std::vector<std::filesystem::path> list_files(const std::filesystem::path& dir, const std::vector<std::string>& exts,
                                              bool recursive);
std::string lower(std::string s);
// Checks that `path` is a folder, naming the layout that expected it.
void require_dir(const std::filesystem::path& path, std::string_view what);
// The first existing file among `stem + ext` for ext in `exts`, or "".
std::string first_existing(const std::filesystem::path& stem, const std::vector<std::string>& exts);
// The label's samples of channel 0 (the label value), [H, W].
std::vector<uint16_t> label_values(const RawImage& raw);

struct DatasetBuilder {
  static void laf(EvalDataset& d, const EvalDatasetOptions& o);
  static void fs_laf(EvalDataset& d, const EvalDatasetOptions& o);
  static void smiyc(EvalDataset& d, const EvalDatasetOptions& o);
  static void folder(EvalDataset& d, const EvalDatasetOptions& o);
  static void laf_ground_truth(const EvalDataset& d, const std::string& file, const std::vector<uint16_t>& ids,
                               std::span<const std::string> protocols, std::vector<GroundTruth>& out);
};

}  // namespace pixood::eval
