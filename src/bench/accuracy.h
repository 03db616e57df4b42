// `pixood bench --accuracy`: one frame through every stage in the benchmarked precision and in fp32 on the same
// backend; per stage, the largest deviation from fp32 (the price of bf16, stage by stage).
#pragma once
#include <string>
#include <vector>

#include "pixood/detector.h"
#include "pixood/image.h"

namespace pixood::bench {

struct StageDeviation {
  std::string stage;        // features, logits, sims, scores, anomaly
  double max_abs = 0;       // max |x − x_fp32|
  double max_ref = 0;       // max |x_fp32|, the scale max_abs is read against
  double mean_abs = 0;      // mean |x − x_fp32|
  double argmax_agree = -1; // logits only: share of patches whose arg-max class is fp32's (−1: not applicable)
};

// options.precision is the precision under test; the reference is the same options with fp32.
std::vector<StageDeviation> compare_with_fp32(const std::string& model_path, const DetectorOptions& options,
                                              const Image& frame);

}  // namespace pixood::bench
