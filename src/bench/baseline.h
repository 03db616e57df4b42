// The original pipeline's structure on this machine, for `pixood bench --baseline`: the same backbone, decoder and
// prototype distances as the Detector, then the N–P scoring in float64 serialised class by class (the original's
// SciPy code path: the serial reference baseline scorer) and a single-threaded upsample to the image size.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "model/model_backbone.h"
#include "pixood/detector.h"

namespace pixood {
struct PixoodFile;
}

namespace pixood::bench {

// Every stage's output for one frame, kept for comparing precisions (`pixood bench --accuracy`).
struct StageOutputs {
  std::vector<float> features;  // [P, L·D] the tapped, normalised patch tokens
  std::vector<float> logits;    // [Ph, C] decoder logits (at the head's grid)
  std::vector<float> sims;      // [Ph, C] nearest-prototype similarities
  std::vector<float> scores;    // [Ph, C] N–P scores
  std::vector<float> anomaly;   // [H, W]
  int classes = 0;              // C
};

class BaselinePipeline {
 public:
  // options: precision, classes, label, backend and threads as for Detector::open (scoring is ignored).
  BaselinePipeline(const std::string& model_path, const DetectorOptions& options);
  ~BaselinePipeline();
  BaselinePipeline(const BaselinePipeline&) = delete;
  BaselinePipeline& operator=(const BaselinePipeline&) = delete;

  const std::vector<int>& classes() const;
  // image → anomaly [H, W] (1 − max over the classes), stage times as the Detector reports them.
  void run(const Image& image, std::vector<float>& anomaly, StageTimes& times);
  // The same, keeping every stage's output (untimed).
  void run(const Image& image, StageOutputs& out);

 private:
  void run_impl(const Image& image, std::vector<float>& anomaly, StageTimes& times, StageOutputs* keep);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood::bench
