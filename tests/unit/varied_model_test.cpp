// The shared test models (tests/support/varied.h) give maps that vary on the kinds of input the tests feed them,
// and the vacuity guard rejects constant, saturated and barely varying values: a comparison through it can fail.
#include <gtest/gtest.h>

#include <vector>

#include "pixood/detector.h"
#include "support/test_support.h"
#include "support/varied.h"

namespace pixood {
namespace {

// The inputs of the suite: uniform noise (test::random_image) and the byte patterns the CLI tests write.
Image input(int kind, int w, int h) {
  Image img = test::random_image(w, h, 3);
  const size_t n = static_cast<size_t>(w) * static_cast<size_t>(h);
  for (size_t i = 0; i < 3 * n && kind > 0; ++i) {
    const size_t byte = (i % n) * 3 + i / n;  // the RGB8 byte this plane value comes from
    img.planes[i] = static_cast<float>(kind == 1 ? (byte * 31 + 51) % 253 : (byte * 7 + 31) % 251) / 255.0f;
  }
  return img;
}

TEST(VariedModel, MapsVaryOnTheSuitesInputs) {
  test::TempDir tmp;
  const std::vector<std::pair<RandomModelSpec, std::pair<int, int>>> cases = {
      {test::small_varied_spec(), {201, 97}}, {test::cli_model_spec(), {128, 64}},
      {test::tiny_cli_model_spec(), {72, 48}}};
  int k = 0;
  for (const auto& [spec, size] : cases) {
    const std::string path = test::write_varied_model(tmp, "m" + std::to_string(k++) + ".pixood", spec);
    for (const char* classes : {"", "all"}) {
      DetectorOptions o;
      o.class_map = true;
      o.classes = ClassSelection::parse(classes);
      Detector det = Detector::open(path, o);
      for (int kind = 0; kind < 3; ++kind) {
        SCOPED_TRACE(spec.arch + " D " + std::to_string(spec.embed_dim) + " classes '" + classes + "' input " +
                     std::to_string(kind));
        const Detection d = det.detect(input(kind, size.first, size.second));
        EXPECT_TRUE(test::varied(d.anomaly));
        EXPECT_TRUE(test::varied_labels(d.class_map));
      }
    }
  }
}

TEST(VacuityGuard, RejectsConstantSaturatedAndNarrowValues) {
  std::vector<float> ramp(1000);
  for (size_t i = 0; i < ramp.size(); ++i) ramp[i] = static_cast<float>(i) / 999.0f;
  EXPECT_TRUE(test::varied(ramp));
  EXPECT_FALSE(test::varied(std::vector<float>(1000, 1.0f)));  // constant
  std::vector<float> narrow = ramp;                             // the old test model's 0.999999344 .. 1
  for (float& v : narrow) v = 0.999999344f + v * 6.56e-7f;
  EXPECT_FALSE(test::varied(narrow));
  std::vector<float> clamped = ramp;  // saturated: most values at the top, a few below
  for (size_t i = 100; i < clamped.size(); ++i) clamped[i] = 1.0f;
  EXPECT_FALSE(test::varied(clamped));
  std::vector<float> few(1000);  // two levels only
  for (size_t i = 0; i < few.size(); ++i) few[i] = static_cast<float>(i % 2);
  EXPECT_FALSE(test::varied(few));
  EXPECT_FALSE(test::varied(std::vector<float>{}));
  // Equal constant maps agree, and the agreement is refused.
  const std::vector<float> ones(500, 1.0f);
  EXPECT_FALSE(test::close_and_varied(ones, ones, 1e-6));
  EXPECT_TRUE(test::close_and_varied(ramp, ramp, 0.0));
  std::vector<float> off = ramp;
  off[7] += 0.01f;
  EXPECT_FALSE(test::close_and_varied(off, ramp, 1e-3));

  std::vector<uint8_t> labels(1000, 2);
  EXPECT_FALSE(test::varied_labels(labels));
  for (size_t i = 0; i < 10; ++i) labels[i] = 1;  // 1 %: below the 5 % share
  EXPECT_FALSE(test::varied_labels(labels));
  for (size_t i = 0; i < 300; ++i) labels[i] = 1;
  EXPECT_TRUE(test::varied_labels(labels));
  EXPECT_FALSE(test::varied_labels(labels, 3));
}

}  // namespace
}  // namespace pixood
