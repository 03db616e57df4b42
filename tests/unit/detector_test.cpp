// The Detector end to end on small de-saturated random models (tests/support/varied.h: maps that vary, every
// comparison guarded against constant outputs): output shape and range, the class map is the arg-max of the logits,
// the three scoring variants agree within their stated tolerances, ref and cpu backends agree, frame sizes may
// change, class selection.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include "bench/baseline.h"
#include "model/random_model.h"
#include "model/random_weights.h"
#include "pixood/detector.h"
#include "pixood/error.h"
#include "support/test_support.h"
#include "support/varied.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

std::string small_model(const test::TempDir& tmp, int eval_scale_factor = 1) {
  return test::write_varied_model(tmp, "m" + std::to_string(eval_scale_factor) + ".pixood", test::small_varied_spec(),
                                  eval_scale_factor);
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
  Detection d = det.detect(img);
  ASSERT_EQ(d.width, 201);
  ASSERT_EQ(d.height, 97);
  ASSERT_EQ(d.anomaly.size(), 201u * 97u);
  EXPECT_EQ(d.class_scores.size(), 2u * 201u * 97u);
  EXPECT_EQ(d.class_map.size(), 201u * 97u);
  // label 112 on 201×97: 112 × 54.05 → 112 × 42 (paper rounding) → 8 × 3 patches
  EXPECT_EQ(d.grid_w, 8);
  EXPECT_EQ(d.grid_h, 3);
  ASSERT_TRUE(test::varied(d.anomaly));
  ASSERT_TRUE(test::varied({d.class_scores.data(), d.anomaly.size()}));
  ASSERT_TRUE(test::varied({d.class_scores.data() + d.anomaly.size(), d.anomaly.size()}));
  for (size_t i = 0; i < d.anomaly.size(); ++i) {
    ASSERT_GE(d.anomaly[i], 0.0f);
    ASSERT_LE(d.anomaly[i], 1.0f);
    // anomaly = 1 − max of the kept per-class maps
    ASSERT_NEAR(d.anomaly[i], 1.0f - std::max(d.class_scores[i], d.class_scores[d.anomaly.size() + i]), 1e-6);
  }
  EXPECT_GT(d.times.total_ms, 0.0);
  // Another size, then the first again: every size has its own buffers.
  Detection d2 = det.detect(random_image(64, 150, 2));
  EXPECT_EQ(d2.anomaly.size(), 64u * 150u);
  Detection d3 = det.detect(img);
  EXPECT_EQ(d3.anomaly, d.anomaly);
}

// The class map against an independent arg-max: the logits computed here in double from the backbone features
// (the decoder L·D → L·D, exact GELU, → C, from the model file's weights), nearest-upsampled with PyTorch's legacy
// rule src = min(floor(dst · in / out), in − 1). Pixels whose two best logits are within 1e-3 (float rounding of
// the decoder on either side) may differ; all others must agree.
TEST(Detector, ClassMapIsTheArgMaxOfTheLogits) {
  test::TempDir tmp;
  const std::string path = small_model(tmp);
  const PixoodFile m = read_model(path);
  const Image img = random_image(201, 97, 11);
  DetectorOptions ro;
  ro.backend = BackendKind::Ref;
  bench::StageOutputs stages;
  bench::BaselinePipeline(path, ro).run(img, stages);
  const int64_t C = static_cast<int64_t>(m.classes.size());
  const std::vector<float> w1 = m.decoder[0].weight.to_f32_vector(), b1 = m.decoder[0].bias.to_f32_vector();
  const std::vector<float> w2 = m.decoder[1].weight.to_f32_vector(), b2 = m.decoder[1].bias.to_f32_vector();
  const int64_t in = m.decoder[0].weight.shape()[1], hidden = m.decoder[0].weight.shape()[0];
  const int64_t P = static_cast<int64_t>(stages.features.size()) / in;
  std::vector<int> best(static_cast<size_t>(P));
  std::vector<double> margin(static_cast<size_t>(P));
  for (int64_t p = 0; p < P; ++p) {
    const float* x = stages.features.data() + p * in;
    std::vector<double> h(static_cast<size_t>(hidden)), logit(static_cast<size_t>(C));
    for (int64_t j = 0; j < hidden; ++j) {
      double a = b1[static_cast<size_t>(j)];
      for (int64_t i = 0; i < in; ++i) a += static_cast<double>(w1[static_cast<size_t>(j * in + i)]) * x[i];
      h[static_cast<size_t>(j)] = 0.5 * a * (1.0 + std::erf(a / std::sqrt(2.0)));
    }
    for (int64_t c = 0; c < C; ++c) {
      double a = b2[static_cast<size_t>(c)];
      for (int64_t j = 0; j < hidden; ++j) a += static_cast<double>(w2[static_cast<size_t>(c * hidden + j)]) * h[static_cast<size_t>(j)];
      logit[static_cast<size_t>(c)] = a;
    }
    std::vector<double> sorted = logit;
    std::sort(sorted.rbegin(), sorted.rend());
    best[static_cast<size_t>(p)] = static_cast<int>(std::max_element(logit.begin(), logit.end()) - logit.begin());
    margin[static_cast<size_t>(p)] = sorted[0] - sorted[1];
  }
  auto nearest = [](int dst, int in_size, int out_size) {
    const float scale = static_cast<float>(in_size) / static_cast<float>(out_size);
    return std::min(static_cast<int>(std::floor(static_cast<float>(dst) * scale)), in_size - 1);
  };
  for (BackendKind backend : {BackendKind::Ref, BackendKind::Cpu}) {
    DetectorOptions o;
    o.backend = backend;
    o.class_map = true;
    const Detection d = Detector::open(path, o).detect(img);
    ASSERT_EQ(static_cast<int64_t>(d.grid_h) * d.grid_w, P);
    ASSERT_EQ(d.class_map.size(), static_cast<size_t>(img.width * img.height));
    ASSERT_TRUE(test::varied_labels(d.class_map, 3));
    size_t checked = 0, wrong = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = 0; x < img.width; ++x) {
        const size_t p = static_cast<size_t>(nearest(y, d.grid_h, img.height) * d.grid_w + nearest(x, d.grid_w, img.width));
        if (margin[p] < 1e-3) continue;
        ++checked;
        wrong += d.class_map[static_cast<size_t>(y * img.width + x)] != best[p] ? 1 : 0;
      }
    EXPECT_EQ(wrong, 0u) << name(backend) << ": " << wrong << " of " << checked << " pixels";
    EXPECT_GE(checked, d.class_map.size() * 9 / 10) << name(backend);
  }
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
    maps[std::string(name(v))] = Detector::open(model, opt).detect(img).anomaly;
  }
  // exact vs baseline: 1e-5 on scores (the variant's stated bound, plus fp32 rounding).
  EXPECT_TRUE(test::close_and_varied(maps["exact"], maps["baseline"], 2e-5));
  // lut vs baseline: the bilinear interpolation error of a 200×200 grid; 2e-2 bounds it on this model.
  EXPECT_TRUE(test::close_and_varied(maps["lut"], maps["baseline"], 2e-2));
  // The variants are not one another: lut's interpolation error shows on a varied map (a scoring option that
  // silently ran another variant would pass the bounds above).
  EXPECT_GT(test::compare(maps["lut"], maps["exact"]).max_abs, 1e-4);
}

TEST(Detector, RefAndCpuBackendsAgree) {
  test::TempDir tmp;
  const std::string model = small_model(tmp);
  const Image img = random_image(120, 60, 4);
  DetectorOptions r, c;
  r.backend = BackendKind::Ref;
  r.scoring = c.scoring = Scoring::Baseline;
  const auto a = Detector::open(model, r).detect(img).anomaly;
  const auto b = Detector::open(model, c).detect(img).anomaly;
  // ref (double accumulation) vs cpu (float kernels): 1e-4 on scores in [0, 1].
  EXPECT_TRUE(test::close_and_varied(b, a, 1e-4));
}

TEST(Detector, EvalScaleFactorRunsTheHeadOnAFinerGrid) {
  test::TempDir tmp;
  Detector det = Detector::open(small_model(tmp, 3));
  const Detection d = det.detect(random_image(112, 56, 5));
  EXPECT_EQ(d.grid_h, 3 * 4);
  EXPECT_EQ(d.grid_w, 3 * 8);
  EXPECT_EQ(d.anomaly.size(), 112u * 56u);
  EXPECT_TRUE(test::varied(d.anomaly));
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
    const std::vector<float> expected = Detector::open(model, opt).detect(img).anomaly;
    ASSERT_TRUE(test::varied(expected)) << name(precision);
    Detector shared = Detector::open(model, opt);
    std::vector<std::vector<float>> got(4);
    std::vector<std::thread> threads;
    for (int i = 0; i < 4; ++i) {
      threads.emplace_back([&, i] {
        if (i % 2 == 0) {
          got[static_cast<size_t>(i)] = shared.detect(img).anomaly;
        } else {
          Detector own = Detector::open(model, opt);
          got[static_cast<size_t>(i)] = own.detect(img).anomaly;
        }
      });
    }
    for (auto& t : threads) t.join();
    for (const auto& g : got) EXPECT_EQ(g, expected) << name(precision);
  }
}

}  // namespace
}  // namespace pixood
