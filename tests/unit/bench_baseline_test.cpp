// The baseline pipeline of `pixood bench --baseline` computes what the Detector computes with scoring "baseline"
// (same backbone, decoder, prototypes; serial float64 reference scoring; single-threaded upsample), with and
// without eval_scale_factor, and leaves the thread count as it found it. Also the generated benchmark frame.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "bench/baseline.h"
#include "bench/runner.h"
#include "model/random_model.h"
#include "model/random_weights.h"
#include "pixood/detector.h"
#include "pixood/error.h"
#include "support/test_support.h"
#include "support/varied.h"
#include "core/threads.h"

namespace pixood::bench {
namespace {

// The shared de-saturated test model (support/varied.h): scores that vary between patches instead of saturating,
// since a comparison of saturated maps would prove nothing.
std::string small_model(const test::TempDir& tmp, int eval_scale_factor) {
  RandomModelSpec s = test::small_varied_spec();
  s.prototypes_per_class = 30;
  return test::write_varied_model(tmp, "m" + std::to_string(eval_scale_factor) + ".pixood", s, eval_scale_factor);
}

using test::random_image;

class BaselineVsDetector : public ::testing::TestWithParam<int> {};

TEST_P(BaselineVsDetector, SameAnomalyMap) {
  test::TempDir tmp;
  const std::string model = small_model(tmp, GetParam());
  DetectorOptions opt;
  opt.scoring = Scoring::Baseline;
  opt.classes = ClassSelection::all();
  Detector det = Detector::open(model, opt);
  BaselinePipeline base(model, opt);
  EXPECT_EQ(base.classes(), det.classes());
  const int threads = max_thread_count();
  for (uint64_t seed : {1, 2}) {
    const Image img = random_image(150 + static_cast<int>(seed) * 13, 70, seed);
    const Detection d = det.detect(img);
    std::vector<float> anomaly;
    StageTimes t;
    base.run(img, anomaly, t);
    ASSERT_EQ(anomaly.size(), d.anomaly.size());
    EXPECT_TRUE(test::close_and_varied(anomaly, d.anomaly, 1e-6)) << "seed " << seed;
    EXPECT_EQ(max_thread_count(), threads);
    EXPECT_GT(t.backbone_ms, 0.0);
    EXPECT_GE(t.total_ms, t.preprocess_ms + t.backbone_ms + t.decoder_ms + t.prototypes_ms + t.scoring_ms + t.upsample_ms - 1e-6);
  }
}

INSTANTIATE_TEST_SUITE_P(EvalScale, BaselineVsDetector, ::testing::Values(1, 2));

TEST(BaselinePipeline, ModelArchitecture) {
  test::TempDir tmp;
  const std::string model = small_model(tmp, 1);
  const PixoodFile m = read_model(model);
  const ArchConfig a = model_backbone_arch(model, m);
  EXPECT_EQ(a.family, Family::DINOv2);
  EXPECT_EQ(a.depth, 2);
  EXPECT_EQ(a.embed_dim, 384);
  EXPECT_EQ(a.patch, 14);
  EXPECT_EQ(load_model_backbone(model, m).weights.arch.depth, 2);
}

TEST(BenchFrame, GeneratedFrameIsADeterministicPng) {
  const std::vector<uint8_t> a = generated_frame_png(256, 128), b = generated_frame_png(256, 128);
  EXPECT_EQ(a, b);
  const RawImage img = decode_image(a, "generated");
  EXPECT_EQ(img.width, 256);
  EXPECT_EQ(img.height, 128);
  EXPECT_EQ(img.channels, 3);
  // Not flat: sky, road and verges differ, and the noise keeps the PNG from compressing to nothing.
  EXPECT_GT(a.size(), 256u * 128u);
  EXPECT_NE(img.at(5, 128, 2), img.at(120, 128, 2));
  EXPECT_THROW(generated_frame_png(8, 8), Error);
}

TEST(RunBench, RejectsBadOptionsBeforeAnyWork) {
  BenchOptions o;
  o.model = "/nonexistent/m.pixood";
  o.iters = 0;
  EXPECT_THROW(run_bench(o), Error);
  o.iters = 1;
  EXPECT_THROW(run_bench(o), Error);  // missing model
  o.warmup = -1;
  EXPECT_THROW(run_bench(o), Error);
}

}  // namespace
}  // namespace pixood::bench
