// The Detector end to end on small random models: output shape and range, the three scoring variants agree within
// their stated tolerances, ref and cpu backends agree, frame sizes may change, class selection.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "model/random_model.h"
#include "model/random_weights.h"
#include "pixood/detector.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

std::string small_model(const test::TempDir& tmp, int eval_scale_factor = 1) {
  RandomModelSpec s;
  s.arch = "dinov2_vits14";
  s.depth = 2;
  s.classes = 4;
  s.prototypes_per_class = 40;
  s.np_grid = 200;
  s.label = 112;
  PixoodModel m = make_random_model(s);
  m.eval_scale_factor = eval_scale_factor;
  const std::string path = (tmp / ("m" + std::to_string(eval_scale_factor) + ".pixood")).string();
  write_model(path, m);
  return path;
}

using test::random_image;

TEST(Detector, AnomalyMapHasTheImageSizeAndRange) {
  test::TempDir tmp;
  DetectorOptions opt;
  opt.class_scores = true;
  opt.class_map = true;
  Detector det = Detector::open(small_model(tmp), opt);
  EXPECT_EQ(det.classes(), (std::vector<int>{0, 1}));
  const Image img = random_image(201, 97, 1);
  Detection d = det.run(img);
  ASSERT_EQ(d.width, 201);
  ASSERT_EQ(d.height, 97);
  ASSERT_EQ(d.anomaly.size(), 201u * 97u);
  EXPECT_EQ(d.class_scores.size(), 2u * 201u * 97u);
  EXPECT_EQ(d.class_map.size(), 201u * 97u);
  // label 112 on 201×97: 112 × 54.05 → 112 × 42 (paper rounding) → 8 × 3 patches
  EXPECT_EQ(d.grid_w, 8);
  EXPECT_EQ(d.grid_h, 3);
  for (size_t i = 0; i < d.anomaly.size(); ++i) {
    ASSERT_GE(d.anomaly[i], 0.0f);
    ASSERT_LE(d.anomaly[i], 1.0f);
    // anomaly = 1 − max of the kept per-class maps
    ASSERT_NEAR(d.anomaly[i], 1.0f - std::max(d.class_scores[i], d.class_scores[d.anomaly.size() + i]), 1e-6);
  }
  EXPECT_GT(d.times.total_ms, 0.0);
  // Another size, then the first again: every size has its own buffers.
  Detection d2 = det.run(random_image(64, 150, 2));
  EXPECT_EQ(d2.anomaly.size(), 64u * 150u);
  Detection d3 = det.run(img);
  EXPECT_EQ(d3.anomaly, d.anomaly);
}

TEST(Detector, ScoringsAgree) {
  test::TempDir tmp;
  const std::string model = small_model(tmp);
  const Image img = random_image(150, 90, 3);
  std::map<std::string, std::vector<float>> maps;
  for (Scoring v : all_scorings()) {
    DetectorOptions opt;
    opt.scoring = v;
    opt.classes = ClassSelection::all();
    maps[std::string(name(v))] = Detector::open(model, opt).run(img).anomaly;
  }
  // exact vs baseline: 1e-5 on scores (the variant's stated bound, plus fp32 rounding).
  EXPECT_LE(test::compare(maps["exact"], maps["baseline"]).max_abs, 2e-5);
  // lut vs baseline: the bilinear interpolation error of a 200×200 grid; 2e-2 bounds it on this model.
  EXPECT_LE(test::compare(maps["lut"], maps["baseline"]).max_abs, 2e-2);
}

TEST(Detector, RefAndCpuBackendsAgree) {
  test::TempDir tmp;
  const std::string model = small_model(tmp);
  const Image img = random_image(120, 60, 4);
  DetectorOptions r, c;
  r.backend = BackendKind::Ref;
  r.scoring = c.scoring = Scoring::Baseline;
  const auto a = Detector::open(model, r).run(img).anomaly;
  const auto b = Detector::open(model, c).run(img).anomaly;
  EXPECT_LE(test::compare(b, a).max_abs, 1e-3);
}

TEST(Detector, EvalScaleFactorRunsTheHeadOnAFinerGrid) {
  test::TempDir tmp;
  Detector det = Detector::open(small_model(tmp, 3));
  const Detection d = det.run(random_image(112, 56, 5));
  EXPECT_EQ(d.grid_h, 3 * 4);
  EXPECT_EQ(d.grid_w, 3 * 8);
  EXPECT_EQ(d.anomaly.size(), 112u * 56u);
}

TEST(Detector, ClassSelection) {
  const std::vector<std::string> names = {"road", "sidewalk", "building"};
  auto sel = [&](const char* text, const std::vector<int>& defaults) {
    return ClassSelection::parse(text).resolve(names, defaults);
  };
  EXPECT_EQ(sel("", {1}), (std::vector<int>{1}));
  EXPECT_EQ(sel("", {}), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(sel("all", {1}), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(sel("road", {}), (std::vector<int>{0, 1}));
  // In order, a class listed twice counted once; the aliases mean the same in a list as alone.
  EXPECT_EQ(sel("2,building,0", {}), (std::vector<int>{2, 0}));
  EXPECT_EQ(sel("building,road", {}), (std::vector<int>{2, 0, 1}));
  EXPECT_EQ(sel("road,0", {}), (std::vector<int>{0, 1}));
  EXPECT_EQ(sel("1,all", {}), (std::vector<int>{1, 0, 2}));
  // "road" is the classes named road and sidewalk; a model without a class named road: train ids 0 and 1.
  EXPECT_EQ(ClassSelection::road().resolve({"sky", "road", "grass"}, {}), (std::vector<int>{1}));
  EXPECT_EQ(ClassSelection::road().resolve({"a", "b", "c"}, {}), (std::vector<int>{0, 1}));
  EXPECT_THROW(sel("3", {}), Error);
  EXPECT_THROW(sel("sky", {}), Error);
  EXPECT_THROW(ClassSelection::road().resolve({"only"}, {}), Error);
  EXPECT_THROW(ClassSelection::parse("road,,0"), Error);
  // The message names the item at fault and the model's classes.
  test::expect_error([&] { sel("road,banana", {}); }, "'banana' is neither a class name of this model nor an index");
  EXPECT_EQ(ClassSelection::parse("2,building").text(), "2,building");
  EXPECT_EQ(ClassSelection::list({"0", "1"}).resolve(names, {}), (std::vector<int>{0, 1}));
}

TEST(Detector, BadOptions) {
  test::TempDir tmp;
  const std::string model = small_model(tmp);
  EXPECT_THROW(parse_scoring("magic"), Error);
  DetectorOptions opt;
  opt.label = -1;
  test::expect_error([&] { Detector::open(model, opt); }, "SessionOptions::label");
  opt = {};
  opt.precision = Precision::FP16;
  test::expect_error([&] { Detector::open(model, opt); }, "does not compute in fp16");
  opt = {};
  opt.classes = ClassSelection::parse("9");
  try {
    Detector::open(model, opt);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("out of range"));
  }
}

}  // namespace
}  // namespace pixood

namespace pixood {
namespace {

// One Detector shared by threads (serialised internally) and one Detector per thread (concurrent) both give the
// single-threaded answer.
TEST(Detector, SafeFromSeveralThreads) {
  test::TempDir tmp;
  const std::string model = small_model(tmp);
  const Image img = random_image(112, 56, 9);
  for (Precision precision : {Precision::FP32, Precision::BF16}) {
    DetectorOptions opt;
    opt.precision = precision;
    const std::vector<float> expected = Detector::open(model, opt).run(img).anomaly;
    Detector shared = Detector::open(model, opt);
    std::vector<std::vector<float>> got(4);
    std::vector<std::thread> threads;
    for (int i = 0; i < 4; ++i) {
      threads.emplace_back([&, i] {
        if (i % 2 == 0) {
          got[static_cast<size_t>(i)] = shared.run(img).anomaly;
        } else {
          Detector own = Detector::open(model, opt);
          got[static_cast<size_t>(i)] = own.run(img).anomaly;
        }
      });
    }
    for (auto& t : threads) t.join();
    for (const auto& g : got) EXPECT_EQ(g, expected) << name(precision);
  }
}

}  // namespace
}  // namespace pixood
