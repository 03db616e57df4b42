// pixood::Detector — PixOOD end to end: image → anomaly map at the image's own size.
//
// Contract:
// - open() reads a .pixood model (docs/model-format.md) and its backbone once, prepares every weight on the
//   backend, and checks the options (scoring variant, classes, precision). Errors are pixood::Error naming the
//   file, key or option.
// - run() takes an RGB image (float [0, 1], planar, any size) and fills a Detection: the anomaly map
//   1 − max_{c ∈ classes} F_c (float32 [H, W] in [0, 1]), optionally the upsampled per-class scores and the
//   arg-max class map, and per-stage times in milliseconds.
// - Buffers are sized on the first frame of each input size and reused: after that, run(image, out) allocates
//   nothing (out's vectors keep their capacity). Frames of different sizes are fine.
// - Thread safety: run() may be called from several threads on one Detector; calls are serialised by an
//   internal mutex. For parallel throughput, open one Detector per thread.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "pixood/backbone.h"
#include "pixood/image.h"

namespace pixood {

struct DetectorOptions {
  std::string scoring = "lut";     // lut | exact | baseline
  std::string classes;             // "" = the model's eval classes; "road" = {0, 1}; "all"; or a list "0,1,5"
  std::string backend = "cpu";     // cpu | ref
  std::string precision = "fp32";  // fp32 | bf16
  int threads = 0;                 // OpenMP threads for the process; 0 = leave as is
  int label = 0;                   // resolution label S; 0 = the model's
  bool class_scores = false;       // fill Detection::class_scores
  bool class_map = false;          // fill Detection::class_map
};

struct StageTimes {
  double preprocess_ms = 0, backbone_ms = 0, decoder_ms = 0, prototypes_ms = 0, scoring_ms = 0, upsample_ms = 0;
  double total_ms = 0;
};

struct Detection {
  int width = 0, height = 0;          // the input image's size
  std::vector<float> anomaly;         // [H, W], higher = more anomalous
  std::vector<int> classes;           // the classes the max ran over, in order
  std::vector<float> class_scores;    // [classes.size(), H, W] when asked for
  std::vector<uint8_t> class_map;     // [H, W] arg-max of the logits (nearest-upsampled) when asked for
  int grid_h = 0, grid_w = 0;         // patch grid the head ran on
  StageTimes times;
};

struct ModelInfo {
  std::vector<std::string> classes;
  std::vector<int> eval_classes;  // the model's defaults
  std::vector<int> taps;
  int label = 0;
  std::string rounding;  // paper | original
  float threshold = 0;   // default overlay threshold
  int eval_scale_factor = 1;
  BackboneInfo backbone;
};

class Detector {
 public:
  static Detector open(const std::string& model_path, const DetectorOptions& options = {});
  Detector(Detector&&) noexcept;
  Detector& operator=(Detector&&) noexcept;
  ~Detector();

  const ModelInfo& info() const;
  // The classes chosen by the options (model defaults, road, all or a list).
  const std::vector<int>& classes() const;
  void run(const Image& image, Detection& out);
  Detection run(const Image& image);

 private:
  struct Impl;
  explicit Detector(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Parses a --classes value against a model's class names: "road" → {0, 1}, "all", a list of indices or names.
std::vector<int> parse_class_selection(const std::string& text, const std::vector<std::string>& names,
                                       const std::vector<int>& defaults);

}  // namespace pixood
