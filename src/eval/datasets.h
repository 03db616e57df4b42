// Evaluation datasets: frame lists and per-protocol ground truth (0 / 1 / 255) read from the benchmarks' real layouts.
#pragma once
#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace pixood::eval {

// Ground-truth values after conversion (docs/ground-truth.md#conventions).
inline constexpr uint8_t kNegative = 0;
inline constexpr uint8_t kPositive = 1;
inline constexpr uint8_t kVoid = 255;

class DatasetProtocol;  // eval/dataset_protocol.h: one per benchmark, registered by name

// Raw mask value → GT value (0, 1 or 255). Text form "0:0,255:1,128:255"; "*:V" maps every value not listed.
// Without "*", a value not listed is an Error naming the file (a wrong guess of the encoding should not pass).
class MaskMap {
 public:
  static MaskMap parse(std::string_view text);  // an Error "bad mask map ..." saying what is wrong
  std::optional<uint8_t> lookup(uint32_t value) const;
  std::string text() const;  // canonical form

 private:
  std::map<uint32_t, uint8_t> values_;
  std::optional<uint8_t> other_;
};

struct GroundTruth {
  int width = 0, height = 0;
  std::vector<uint8_t> labels;  // [H, W]: 0, 1 or 255
};

struct PixelCounts {
  uint64_t negatives = 0, positives = 0, void_pixels = 0;
};
PixelCounts count_pixels(std::span<const uint8_t> labels);

struct EvalFrame {
  std::string id;          // unique in the dataset: the image's path below its image folder, without extension
  std::string name;        // the image file's name without its extension: NAME of NAME.anomaly.npy
  std::string image_path;  // empty when the image is not on disk (then only --scores can evaluate the frame)
  std::string label_path;
};

struct EvalDatasetOptions {
  std::string subset;       // "" = the dataset's default (laf: test, fs_laf: val, ro21: all, others: all)
  std::string roi_path;     // laf, protocol full: ROI mask, non-zero = evaluated; "" = derive it from the labels
  std::optional<MaskMap> mask_map;  // osdar_ar, folder: unset = default (osdar_ar 0:0,*:1, folder 0:0,1:1,*:255)
  std::string mask_suffix;  // folder: the mask of images/<rel>/<stem>.<ext> is masks/<rel>/<stem><suffix>.png
  std::string laf_root;     // fs_laf: a LostAndFound root to take the images from (leftImg8bit/<split>/<scene>/)
};

// The LaF full-frame protocol's ROI: pixels outside it are void.
struct RoiMask {
  int width = 0, height = 0;
  std::vector<uint8_t> inside;  // [H, W]: 1 = evaluated
  std::string source;           // the mask file, or "derived"
};

// A ROI mask file: any image, non-zero = inside.
RoiMask read_roi(const std::string& path);

class EvalDataset {
 public:
  // Lists the frames of the dataset registered as `name` (find_dataset). Errors: an unknown dataset, an option the
  // dataset does not read, a missing root or layout folder (naming what was expected), a label without its image
  // where the layout requires both, an unknown subset, no frame at all.
  static EvalDataset open(std::string_view name, const std::string& root, const EvalDatasetOptions& options = {});

  const DatasetProtocol& definition() const { return *definition_; }
  std::string_view name() const;
  const std::string& root() const { return root_; }
  const std::string& subset() const { return subset_; }
  const std::string& layout() const { return layout_; }
  const std::vector<EvalFrame>& frames() const { return frames_; }
  // The protocols this dataset has; the first is the default.
  const std::vector<std::string>& protocols() const { return protocols_; }
  std::string protocol_description(std::string_view protocol) const;
  // Images that have no label file (SMIYC's held-out test frames): listed here, never evaluated.
  int64_t unlabeled_images() const { return unlabeled_; }
  const std::optional<MaskMap>& mask_map() const { return mask_map_; }

  // LaF "full": the ROI (from the roi option at open, or set_roi with derive_roi's result).
  bool needs_derived_roi(std::span<const std::string> protocols) const;
  const std::optional<RoiMask>& roi() const { return roi_; }
  void set_roi(RoiMask roi);
  // Derives the ROI from the listing's roi_labels (LaF: every label of the split, not only the subset's);
  // `progress(done, total)` per frame.
  RoiMask derive_roi(const std::function<void(int64_t, int64_t)>& progress = {}) const;

  // GT of frame i under each protocol, from one decode of its label file. Errors name the file.
  std::vector<GroundTruth> ground_truth(size_t i, std::span<const std::string> protocols) const;

  // The distinct raw values (before conversion) of the label files of frames [first, first + count): the hint of
  // an evaluation without positives (0 / 255 masks). Unreadable files are left out.
  std::set<uint32_t> raw_label_values(size_t first, size_t count) const;
  // A digest of the sizes and times of the label files the derived ROI comes from (LaF: the split's).
  std::string roi_labels_stamp() const;

  // Layout, subset, protocols, mapping and ROI, for the report.
  nlohmann::json describe() const;

 private:
  const DatasetProtocol* definition_ = nullptr;
  std::string root_, subset_, layout_;
  std::vector<EvalFrame> frames_;
  std::vector<std::string> protocols_;
  std::vector<std::string> roi_labels_;  // LaF: every label file of the split (ROI derivation)
  int64_t unlabeled_ = 0;
  std::optional<MaskMap> mask_map_;
  std::optional<RoiMask> roi_;
};

}  // namespace pixood::eval
