// pixood::Session — one execution context over a shared pixood::Model: image → anomaly map at the image's size.
//
// Contract:
// - A Session is made by Model::session(options). It holds its backend's execution state (threads or stream),
//   its buffers and one plan per input size (every buffer allocated, every kernel's arguments fixed), kept in an
//   LRU bounded by count and bytes (SessionOptions::plans). The Model's prepared weights are shared, never copied.
// - detect() takes an RGB image (8-bit interleaved or float planar, any size) and fills a Detection: the anomaly
//   map 1 − max_{c ∈ classes} F_c (float32 [H, W] in [0, 1]), optionally the upsampled per-class scores and the
//   arg-max class map, and per-stage times in milliseconds. After the first frame of a size it allocates nothing
//   (out's vectors keep their capacity), unless that size's plan was evicted.
// - Thread safety: one Session is used by one thread at a time (calls on one Session from several threads are
//   serialised by an internal mutex). Sessions of one Model run in parallel from any threads; each gives the
//   same maps as a serial run, bit for bit.
// - Threads: SessionOptions::threads applies to this Session's calls only (0 = the process default,
//   set_default_threads()); nothing here changes process-wide state.
// - Errors are pixood::Error naming the option or the input at fault.
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pixood/image.h"
#include "pixood/options.h"

namespace pixood {

struct SessionOptions {
  BackendKind backend = BackendKind::Cpu;
  Precision precision = Precision::FP32;
  Scoring scoring = Scoring::Lut;
  ClassSelection classes;     // default: the model's evaluation classes
  int label = 0;              // resolution label S; 0 = the model's
  int threads = 0;            // threads of this Session's calls (CPU backends); 0 = the process default
  bool class_scores = false;  // fill Detection::class_scores
  bool class_map = false;     // fill Detection::class_map
  AttentionKernel attention = AttentionKernel::Own;  // cudnn: the cuda backend in fp16/bf16, DINOv2 models
  PlanLimits plans;
};

struct StageTimes {
  double preprocess_ms = 0, backbone_ms = 0, decoder_ms = 0, prototypes_ms = 0, scoring_ms = 0, upsample_ms = 0;
  double total_ms = 0;
  bool graph_replay = false;  // a GPU backend ran the frame as a replay of its plan's captured graph
};

// StageTimes' per-stage fields in pipeline order, with their names: the one list that reports and conversions
// iterate (the library fills them in this order, the CLI and Python name them so).
struct StageTimeField {
  const char* name;  // "preprocess", "backbone", ...
  double StageTimes::*ms;
};
inline constexpr StageTimeField kStageTimeFields[] = {
    {"preprocess", &StageTimes::preprocess_ms}, {"backbone", &StageTimes::backbone_ms},
    {"decoder", &StageTimes::decoder_ms},       {"prototypes", &StageTimes::prototypes_ms},
    {"scoring", &StageTimes::scoring_ms},       {"upsample", &StageTimes::upsample_ms},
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

struct PlanStats {
  size_t plans = 0;       // kept now
  size_t bytes = 0;       // their buffers
  uint64_t built = 0;     // plans built so far (a miss each)
  uint64_t reused = 0;    // frames that found their plan
  uint64_t evicted = 0;
  // GPU backends (CUDA graphs): plans whose frame was captured, frames replayed, captures that failed (those
  // plans run kernel by kernel) and the first failure's reason. Host backends: all zero.
  uint64_t graphs_captured = 0;
  uint64_t graph_replays = 0;
  uint64_t graph_failures = 0;
  std::string graph_error;
};

class Model;

class Session {
 public:
  Session(Session&&) noexcept;
  Session& operator=(Session&&) noexcept;
  ~Session();

  const SessionOptions& options() const;
  // The classes the options select (resolved against the model), in order.
  const std::vector<int>& classes() const;
  // The resolution label in effect.
  int label() const;

  void detect(const ImageView& image, Detection& out);
  Detection detect(const ImageView& image);

  PlanStats plan_stats() const;
  // Bytes of the buffers this Session holds (its plans); the shared weights are not counted.
  size_t memory_bytes() const;

 private:
  friend class Model;
  struct Impl;
  explicit Session(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood
