// The fit's feature cache: per frame one safetensors file (interleaved tap features + labels at the network size),
// written atomically, under a folder named by a hash of everything the features depend on. An interrupted fit
// finds the frames it already extracted and computes only the rest.
#pragma once
#include <array>
#include <optional>
#include <string>
#include <vector>

#include "data/training_dataset.h"
#include "fit/fit_types.h"
#include "io/fingerprint.h"
#include "stages/backbone.h"
#include "stages/preprocess.h"

namespace pixood {

// What the cached features of a frame depend on, besides the frame itself.
struct FeatureSpec {
  uint64_t backbone_fingerprint = 0;
  std::vector<int> taps;
  int label = 0;
  Rounding rounding = Rounding::Paper;
  std::array<float, 3> mean = kImagenetMean, std = kImagenetStd;
  std::string backend = "cpu";
  // The text hashed into the folder name.
  std::string describe() const;
};

class FeatureCache {
 public:
  // root/<hash of spec>/<role>/ is created (errors name the folder when it cannot be created or written).
  FeatureCache(const std::string& root, const FeatureSpec& spec, const std::string& role);
  const std::string& folder() const { return folder_; }
  std::string entry_path(size_t index) const;
  // The cached entry of frame `index` when it exists, belongs to this frame (name, image and label files) and is
  // well formed; otherwise nullopt (the caller recomputes it). The tensors borrow the mapped file.
  std::optional<TrainFrame> load(size_t index, const LabeledFrame& frame) const;
  // Writes the entry atomically (a temporary file renamed over the target).
  void store(size_t index, const LabeledFrame& frame, const TrainFrame& data) const;

 private:
  std::string folder_, key_;
};

struct ExtractionStats {
  int64_t reused = 0, computed = 0;
  double seconds = 0;
};

// Fills the cache for every frame of `dataset`: decode, resize (target_size + antialiased bilinear, labels nearest),
// normalise, backbone forward (interleaved taps). Frames already cached are skipped. Errors name the frame: labels
// of another size than the image, an image smaller than one patch.
ExtractionStats extract_features(const TrainingDataset& dataset, const FeatureCache& cache, BackboneStage& backbone,
                                 const FeatureSpec& spec, const FitProgress& progress = {});

// The cached entry of frame `index`, which must exist (after extract_features).
TrainFrame load_cached(const TrainingDataset& dataset, const FeatureCache& cache, size_t index);

}  // namespace pixood
