// Graph 2 of the export: logits + squared distances [P, C] → similarity → Neyman–Pearson class scores (grid LUT
// through GridSample, or the exact float32 log-space form with a two-level table search) → bilinear upsampling
// to the image size → anomaly = 1 − max over the chosen classes, [H, W] float32.
#pragma once
#include <string>
#include <vector>

#include "backend/scoring.h"
#include "export/onnx_graph.h"
#include "model/np_params.h"
#include "pixood/options.h"

namespace pixood::onnx_export {

struct ScoringGraphSpec {
  Scoring variant = Scoring::Lut;  // Lut or Exact
  std::vector<int> classes;                      // the max runs over these
  double sim_slope = 0.5;
  int head_h = 0, head_w = 0;    // grid of the logits / distances rows
  int image_h = 0, image_w = 0;  // anomaly map size
};

// Names the result exactly "anomaly". Variant Lut needs np.lut: export_model refuses a model without one first (the
// one check, naming the file).
std::string add_scoring_graph(GraphBuilder& b, const std::string& logits, const std::string& distances,
                              const NpParams& np, const ScoringGraphSpec& spec);

}  // namespace pixood::onnx_export
