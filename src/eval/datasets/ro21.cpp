// Dataset `ro21`, SMIYC RoadObstacle21 (`dataset_ObstacleTrack`): images/<fid>.webp + labels_masks/, subsets by
// scene (SMIYC datasets/tracks.py DatasetObstacleTrack).
#include "eval/datasets/ro21.h"

#include <algorithm>
#include <array>

#include "core/check.h"
#include "eval/datasets_internal.h"

namespace pixood::eval {

namespace {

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

class Ro21Dataset final : public DatasetProtocol {
 public:
  std::string_view name() const override { return "ro21"; }
  std::vector<std::string> protocols() const override { return {"labels"}; }
  Track default_track() const override { return Track::Obstacle; }
  DatasetListing list(const std::string& root, const EvalDatasetOptions& o) const override {
    const std::string subset = o.subset.empty() ? "all" : o.subset;
    PIXOOD_CHECK(std::find(kRo21Subsets.begin(), kRo21Subsets.end(), subset) != kRo21Subsets.end(),
                 "ro21: unknown subset '{}' (all, test, validation, noNight, night, snowstorm)", subset);
    return list_smiyc_track(root, name(), {".webp", ".png", ".jpg", ".jpeg"}, subset,
                            [&](std::string_view fid) { return ro21_keeps(subset, fid); });
  }
  std::string describe_protocol(std::string_view, const EvalDataset&) const override {
    return "SMIYC labels_semantic: 0 = usual, 1 = anomaly, anything else void";
  }
};

}  // namespace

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
      if (fid.substr(0, p.size()) == p) return false;
    return true;
  }
  fail("ro21: unknown subset '{}'", subset);
}

std::span<const std::string_view> ro21_subsets() { return kRo21Subsets; }

const DatasetProtocol& ro21_dataset() { return dataset_instance<Ro21Dataset>(); }

}  // namespace pixood::eval
