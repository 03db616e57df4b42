// Evaluation datasets: frame lists and per-protocol ground truth (0 / 1 / 255) read from the benchmarks' real layouts.
#pragma once
#include <array>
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

enum class DatasetKind : uint8_t { Laf, FsLaf, Ra21, Ro21, OsdarAr, Folder };
std::string_view dataset_kind_name(DatasetKind kind);  // laf, fs_laf, ra21, ro21, osdar_ar, folder
DatasetKind parse_dataset_kind(std::string_view name);  // an Error naming the valid kinds otherwise

// Raw mask value → GT value (0, 1 or 255). Text form "0:0,255:1,128:255"; "*:V" maps every value not listed.
// Without "*", a value not listed is an Error naming the file (a wrong guess of the encoding should not pass).
class MaskMap {
 public:
  static MaskMap parse(std::string_view text, std::string_view option = "--mask-map");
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
  std::string mask_map;     // osdar_ar, folder: "" = default (osdar_ar "0:0,*:1", folder "0:0,1:1,*:255")
  std::string mask_suffix;  // folder: the mask of images/<rel>/<stem>.<ext> is masks/<rel>/<stem><suffix>.png
  std::string laf_root;     // fs_laf: a LostAndFound root to take the images from (leftImg8bit/<split>/<scene>/)
};

// The LaF full-frame protocol's ROI: pixels outside it are void.
struct RoiMask {
  int width = 0, height = 0;
  std::vector<uint8_t> inside;  // [H, W]: 1 = evaluated
  std::string source;           // the mask file, or "derived"
};

class EvalDataset {
 public:
  // Lists the frames. Errors: a missing root or layout folder (naming what was expected), a label without its
  // image where the layout requires both, an unknown subset, no frame at all.
  static EvalDataset open(DatasetKind kind, const std::string& root, const EvalDatasetOptions& options = {});

  DatasetKind kind() const { return kind_; }
  const std::string& root() const { return root_; }
  const std::string& subset() const { return subset_; }
  const std::string& layout() const { return layout_; }
  const std::vector<EvalFrame>& frames() const { return frames_; }
  // The protocols this dataset has; the first is the default.
  const std::vector<std::string>& protocols() const { return protocols_; }
  std::string protocol_description(std::string_view protocol) const;
  void check_protocol(std::string_view protocol) const;  // an Error naming the valid ones
  // Images that have no label file (SMIYC's held-out test frames): listed here, never evaluated.
  int64_t unlabeled_images() const { return unlabeled_; }
  const std::optional<MaskMap>& mask_map() const { return mask_map_; }

  // LaF "full": the ROI (from --roi at open, or set_roi with derive_roi's result).
  bool needs_derived_roi(std::span<const std::string> protocols) const;
  const std::optional<RoiMask>& roi() const { return roi_; }
  void set_roi(RoiMask roi);
  // Derives the ROI from every label of the split (not only the subset's); `progress(done, total)` per frame.
  RoiMask derive_roi(const std::function<void(int64_t, int64_t)>& progress = {}) const;

  // GT of frame i under each protocol, from one decode of its label file. Errors name the file.
  std::vector<GroundTruth> ground_truth(size_t i, std::span<const std::string> protocols) const;

  // The distinct raw values (before conversion) of the label files of frames [first, first + count): the hint of
  // an evaluation without positives (0 / 255 masks). Unreadable files are left out.
  std::set<uint32_t> raw_label_values(size_t first, size_t count) const;
  // A digest of the sizes and times of every label file of the split (what the derived ROI comes from).
  std::string split_labels_stamp() const;

  // Layout, subset, protocols, mapping and ROI, for the report.
  nlohmann::json describe() const;

 private:
  DatasetKind kind_ = DatasetKind::Folder;
  std::string root_, subset_, layout_;
  std::vector<EvalFrame> frames_;
  std::vector<std::string> protocols_;
  std::vector<std::string> split_labels_;  // LaF: every label file of the split (ROI derivation)
  int64_t unlabeled_ = 0;
  std::optional<MaskMap> mask_map_;
  std::optional<RoiMask> roi_;

  friend struct DatasetBuilder;
};

// ---- LostAndFound (docs/ground-truth.md#lostandfound), public for the tests ----

// "04_Maurener_Weg_8_000000_000030" → scene 4, "Maurener_Weg_8", sequence 0, frame 30 (regex of SMIYC tracks.py).
struct LafId {
  int scene_id = 0;
  std::string scene_name;
  int sequence = 0, frame = 0;
  std::string scene_folder() const;  // "04_Maurener_Weg_8"
};
std::optional<LafId> parse_laf_id(std::string_view fid);

// Frames with empty labels, as indices into the split sorted by frame id. Source: SMIYC road-anomaly-benchmark
// datasets/tracks.py (LostAndFound-testValid / -trainValid `exclude_frame_indices`), docs/ground-truth.md#lostandfound.
inline constexpr std::array<int, 17> kLafTestInvalidIndices = {17,  37,  55,  72,  91,  110, 129, 153, 174,
                                                               197, 218, 353, 490, 618, 686, 792, 793};
inline constexpr std::array<int, 6> kLafTrainInvalidIndices = {44, 67, 88, 109, 131, 614};
inline constexpr int kLafTestFrames = 1203;
inline constexpr int kLafTrainFrames = 1036;
// LostAndFound-testNoKnown additionally drops known classes (same source): children and bicycles.
inline constexpr std::array<std::string_view, 4> kLafNoKnownPrefixes = {
    "15_Rechbergstr_Deckenpfronn", "01_Hanns_Klemm_Str_45_000006", "01_Hanns_Klemm_Str_45_000007",
    "10_Schlossberg_9_000004"};

// labelIds → GT. road: 0 where id == 1 (free space), 1 where 2 <= id <= 200, else void. full: 0 inside the ROI,
// then 1 where 2 <= id <= 200 (anywhere, as SMIYC's LostAndFoundAnomaly does), else void.
void laf_road_gt(std::span<const uint16_t> label_ids, std::span<uint8_t> out);
void laf_full_gt(std::span<const uint16_t> label_ids, std::span<const uint8_t> roi_inside, std::span<uint8_t> out);

// The derived ROI: the ego-vehicle band. In the bottom eighth of the frame, a column's pixels below the lowest pixel
// that any label of the split marks non-zero (free space or object) are void; a column no label reaches within
// that band takes the cut of the nearest column that has one (the left one on a tie); with no such column at all
// nothing is void. Borders and sensor artefacts are not derived: pass LAF_roi_2048.png with --roi for SMIYC's ROI.
inline constexpr int kRoiBandDivisor = 8;
RoiMask derive_laf_roi(std::span<const std::string> label_paths,
                       const std::function<void(int64_t, int64_t)>& progress = {});
RoiMask read_roi(const std::string& path);

// ---- SMIYC RoadObstacle21 scenes (SMIYC datasets/tracks.py DatasetObstacleTrack) ----
// A frame's scene is its id up to the first '_'. Subsets: all, test, validation, noNight, night, snowstorm.
bool ro21_keeps(std::string_view subset, std::string_view fid);
std::span<const std::string_view> ro21_subsets();

}  // namespace pixood::eval
