// The whole frame: preprocess → backbone → head (decoder → prototypes → scoring → upsample), built once per
// input size as a FramePlan (every buffer, table and execution context) and replayed for every frame of that size.
// PreparedNetwork is the weights of one (backend, precision) pair, shared read-only by every plan.
#pragma once
#include <array>
#include <memory>
#include <vector>

#include "backend/backend.h"
#include "pixood/session.h"
#include "stages/backbone.h"
#include "stages/head.h"
#include "stages/preprocess.h"

namespace pixood {

struct PixoodFile;

struct PreparedNetwork {
  std::shared_ptr<Backend> backend;
  Precision precision = Precision::FP32;
  std::unique_ptr<PreparedBackbone> backbone;
  PreparedHead head;
  size_t bytes() const { return backbone->bytes + head.bytes(); }
};

// Throws naming `what` when the head does not fit the backbone (taps inside its depth, the decoder's input width
// = taps × D, the prototypes' width = D). Model::open checks it up front; prepare_network again.
void check_head_fits_backbone(const PixoodFile& model, const ArchConfig& arch, const std::string& what);
// Checks the head against the backbone (check_head_fits_backbone) and prepares both.
std::unique_ptr<PreparedNetwork> prepare_network(std::shared_ptr<Backend> backend, const BackboneWeights& backbone,
                                             const PixoodFile& model, Precision precision, const std::string& what);

// What a plan needs from the session besides the image size.
struct FrameSpec {
  int label = 0;
  Rounding rounding = Rounding::Paper;
  Normalization norm;
  std::vector<int> taps;
  Scoring scoring = Scoring::Lut;
  std::vector<int> classes;
  bool class_scores = false, class_map = false;
  AttentionKernel attention = AttentionKernel::Own;
};

struct FramePlan {
  int in_h = 0, in_w = 0;
  PixelFormat format = PixelFormat::PlanarF32;
  InputSize size;
  std::unique_ptr<Resampler> resize;  // null when the image already has the network's size
  std::unique_ptr<ExecContext> ctx;
  Buffer staging, input, features;
  BackbonePlan backbone;
  HeadPlan head;
  Buffer anomaly, class_scores, class_map;  // device backends: the outputs before download
  bool graph_counted = false;               // Session's graph statistics have this plan's capture
  size_t bytes() const;
};

std::unique_ptr<FramePlan> build_frame_plan(const PreparedNetwork& model, const FrameSpec& spec, int height, int width,
                                            PixelFormat format);
// The working set of a frame of this size, computed from the shapes alone (nothing allocated): the plan's
// buffers and tables (what FramePlan::bytes() will count) and the Detection's maps. An upper bound of what the
// frame allocates, tested against the built plans (tests/unit/frame_budget_test.cpp); what a frame budget
// (PlanLimits::max_frame_bytes) is checked against before the plan is built.
size_t estimate_frame_bytes(const PreparedNetwork& model, const FrameSpec& spec, int height, int width,
                            PixelFormat format);
// Runs the frame and fills `out` (sizes, classes, grid, times and the wanted maps).
void run_frame(const PreparedNetwork& model, const FrameSpec& spec, FramePlan& plan, const ImageView& image,
               Detection& out);
// Throws naming what is wrong with the view (empty, null, a row stride below 3·width).
void check_image(const ImageView& image);
// After run_frame: an Error when the maps hold NaN or Inf, naming the first stage whose output does (its buffers
// are inspected only then), so a non-finite map never leaves pixood as a result.
void check_frame_finite(const PreparedNetwork& model, FramePlan& plan, const Detection& out);

}  // namespace pixood
