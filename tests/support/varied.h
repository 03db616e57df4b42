// Tests that can fail: a random model whose maps vary (a saturated model's maps are all 1.0 whatever the code does),
// and the guard every comparison of maps or scores goes through: the compared values must span a stated range with
// many distinct values, else the comparison is reported as vacuous (a test failure).
#pragma once
#include <gtest/gtest.h>

#include <cstdint>
#include <span>
#include <string>

#include "model/pixood_file.h"
#include "model/random_model.h"

namespace pixood::test {

class TempDir;

// What "varied" means for a comparison: max − min ≥ min_span, at least min_distinct distinct values, and at most
// max_extreme_share of the values equal to the smallest or the largest (a map clamped at 1.0 on most pixels is
// saturated even when a few pixels differ).
struct Spread {
  double min_span = 0.1;
  size_t min_distinct = 50;
  double max_extreme_share = 0.5;
};

// Whether `values` are varied by `spread`; the failure message gives their range, distinct count and extreme share.
::testing::AssertionResult varied(std::span<const float> values, const Spread& spread = {});
// A label map (class map) is varied when at least `min_labels` labels each cover `min_share` of the pixels.
::testing::AssertionResult varied_labels(std::span<const uint8_t> labels, int min_labels = 2, double min_share = 0.05);
// |actual − reference| ≤ tol everywhere, and the reference varied by `spread` (else the agreement proves nothing).
::testing::AssertionResult close_and_varied(std::span<const float> actual, std::span<const float> reference,
                                            double tol, const Spread& spread = {});

// A random model (make_random_model) de-saturated so that its anomaly map, class scores and class map vary over
// an image. The random model's logits and nearest-prototype distances are measured on two calibration images
// (noise and a smooth pattern); the decoder's last layer is then rescaled so that each class's logits have the
// mean of that class's N–P Gaussian and twice its standard deviation (no class wins everywhere, the scores spread
// over (0, 1) instead of sitting at 0), and the similarity slope is set so that the median distance gives the
// classes' mean similarity. Deterministic per spec (the calibration runs the cpu backend in fp32 on one thread);
// made once per spec and process.
PixoodFile make_varied_model(const RandomModelSpec& spec);
// The model of most end-to-end tests: DINOv2-S/14 of `depth` blocks, 4 classes × 40 prototypes, N–P grid 200,
// label 112.
RandomModelSpec small_varied_spec(int depth = 2);
// The CLI tests' models (test::make_cli_model, make_tiny_cli_model): DINOv3-S/16 of 2 blocks, 3 classes × 8
// prototypes, label 128; and the same with 32-wide blocks (2 heads, MLP 64), 3 × 4 prototypes, label 64.
RandomModelSpec cli_model_spec();
RandomModelSpec tiny_cli_model_spec();
// make_varied_model(spec) written to tmp/<name>; returns the path.
std::string write_varied_model(const TempDir& tmp, const std::string& name, const RandomModelSpec& spec,
                               int eval_scale_factor = 1);

}  // namespace pixood::test
