// In-distribution training data for `pixood fit`: images with per-pixel train-id labels, read from the real
// layouts (Cityscapes, RailSem19) or a generic image/label folder pair (docs/ground-truth.md#cityscapes, #railsem19).
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pixood/image.h"

namespace pixood {

// The train id of pixels that take no part in training.
inline constexpr uint8_t kIgnoreLabel = 255;

enum class DatasetKind { Cityscapes, RailSem19, Folder };
// "cityscapes" | "railsem19" | "folder"; throws naming the valid kinds.
DatasetKind parse_dataset_kind(const std::string& name);
const char* dataset_kind_name(DatasetKind kind);

struct TrainingDatasetOptions {
  // Cityscapes: the leftImg8bit/<split> folder. RailSem19: <root>/splits/<split>.txt when a splits/ folder exists
  // (as `pixood synth` writes it), else every frame (then only "train" is accepted). Folder: images/<split>/ +
  // labels/<split>/ when images/<split>/ exists, else the flat images/ + labels/ (then only "train", or a split
  // file, is accepted: any other split of one flat set would be the same frames).
  std::string split = "train";
  // Optional, every kind: a text file of frame names (one per line, '#' comments; a path or a file name is cut
  // to its frame name) to keep, in that order. Takes precedence over `split` for RailSem19.
  std::string split_file;
  // Folder (required): JSON {"classes": [names...], "ignore": [values...], "map": {"raw": id, ...}}. "ignore"
  // defaults to [255]; without "map" a raw value v < classes is train id v. With a "map", only the mapped and
  // ignored raw values are valid; a map target of 255 ignores that raw value.
  std::string classes_file;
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
  // without its label, an empty dataset, an unknown name in the split file, a bad classes file.
  static std::unique_ptr<TrainingDataset> open(DatasetKind kind, const std::string& root,
                                               const TrainingDatasetOptions& options = {});
  virtual ~TrainingDataset() = default;

  virtual const std::vector<std::string>& class_names() const = 0;
  int num_classes() const { return static_cast<int>(class_names().size()); }
  size_t size() const { return frames_.size(); }
  const LabeledFrame& frame(size_t i) const { return frames_.at(i); }
  // Decodes frame i and maps its label to train ids. Errors name the file: a label of another size than its
  // image, a label that is not single-channel, a raw id outside the class list (not mapped and not ignored).
  virtual LabeledSample load(size_t i) const = 0;
  // Only the label of frame i, mapped to train ids ([H, W], with its size), without decoding the image.
  virtual std::vector<uint8_t> load_labels(size_t i, int* width = nullptr, int* height = nullptr) const = 0;

 protected:
  std::vector<LabeledFrame> frames_;
};

// The 19 Cityscapes train-id names (road … bicycle) and RailSem19 names (road … rail-embedded), in id order.
const std::vector<std::string>& cityscapes_class_names();
const std::vector<std::string>& railsem19_class_names();
// Cityscapes labelId → trainId (docs/ground-truth.md#cityscapes); 255 for every id not in the table.
uint8_t cityscapes_train_id(int label_id);

}  // namespace pixood
