// In-distribution training data for `pixood fit`: images with per-pixel train-id labels, read from the real
// layouts (Cityscapes, RailSem19) or a generic image/label folder pair (evaluation.md §3).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pixood/image.h"

namespace pixood {

enum class DatasetKind { Cityscapes, RailSem19, Folder };
// "cityscapes" | "railsem19" | "folder"; throws naming the valid kinds.
DatasetKind parse_dataset_kind(const std::string& name);

struct TrainingDatasetOptions {
  std::string split = "train";  // Cityscapes: the leftImg8bit/<split> folder; others: see split_file
  std::string split_file;       // optional: a text file of frame names (one per line) to keep, in that order
  std::string classes_file;     // Folder: JSON {"classes": [names...], "ignore": [values...], "map": {raw: id}}
};

struct LabeledFrame {
  std::string name;        // frame id, e.g. "aachen_000000_000019" or "rs00042"
  std::string image_path;  // PNG / JPEG
  std::string label_path;  // single-channel PNG of raw ids (mapped to train ids on load)
};

struct LabeledSample {
  Image image;                  // RGB float [0, 1], planar
  std::vector<uint8_t> labels;  // [H, W] train ids 0..C−1, 255 = ignore
};

class TrainingDataset {
 public:
  // Lists the frames (sorted by name, or in split-file order). Errors: missing root / split folder, an image
  // without its label, an empty dataset, an unknown name in the split file.
  static std::unique_ptr<TrainingDataset> open(DatasetKind kind, const std::string& root,
                                               const TrainingDatasetOptions& options = {});
  virtual ~TrainingDataset() = default;

  virtual const std::vector<std::string>& class_names() const = 0;
  size_t size() const { return frames_.size(); }
  const LabeledFrame& frame(size_t i) const { return frames_.at(i); }
  // Decodes frame i and maps its label to train ids. Errors name the file: a label of another size than its
  // image, a raw id outside the class list (not mapped and not ignored).
  virtual LabeledSample load(size_t i) const = 0;

 protected:
  std::vector<LabeledFrame> frames_;
};

}  // namespace pixood
