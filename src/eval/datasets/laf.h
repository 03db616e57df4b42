// LostAndFound's frame ids, frame lists, ground truth and ROI (docs/eval.md; the dataset itself: laf.cpp),
// public for the tests and for fs_laf, whose frames are LaF frames.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "eval/datasets.h"

namespace pixood::eval {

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

}  // namespace pixood::eval
