// check_frame_finite (stages/frame.h): a map of NaN never leaves pixood as a result (issue 24: models that pass
// verify gave 100 % NaN maps with exit 0). The error names the frame's size and the first stage whose output holds a
// non-finite value, found by inspecting the plan's buffers in pipeline order. And check_image: float input in [0, 1].
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "backend/backend.h"
#include "model/backbone_loader.h"
#include "model/random_model.h"
#include "pixood/session.h"
#include "stages/frame.h"
#include "support/test_support.h"

namespace pixood {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

TEST(FrameFinite, NonFiniteMapsAreRefusedNamingTheFirstStage) {
  RandomModelSpec spec;
  spec.arch = "dinov2_vits14";
  spec.depth = 1, spec.embed_dim = 32, spec.heads = 2, spec.mlp = 64, spec.classes = 3;
  spec.prototypes_per_class = 4, spec.np_grid = 50, spec.label = 56;
  const PixoodFile pm = make_random_model(spec);
  BackboneLoadOptions bo;
  bo.heads = pm.backbone.heads;
  bo.sibling_config = false;
  const LoadedBackbone bb = load_backbone_tensors(pm.backbone.embedded, "random", "embedded", bo);
  const auto m = prepare_network(get_backend(BackendKind::Ref), bb.weights, pm, Precision::FP32, "random model");
  FrameSpec fs;
  fs.label = 56;
  fs.norm = Normalization{pm.mean, pm.std};
  fs.taps = pm.backbone.taps;
  fs.classes = {0, 1};
  const Image img = test::random_image(70, 56, 3);
  auto plan = build_frame_plan(*m, fs, img.height, img.width, PixelFormat::PlanarF32);
  Detection d;
  run_frame(*m, fs, *plan, ImageView(img), d);
  EXPECT_NO_THROW(check_frame_finite(*m, *plan, d));

  const std::string what = "the anomaly map of this 70x56 frame holds NaN or Inf (1 of 3920 anomaly-map pixels)";
  d.anomaly[17] = kNaN;
  test::expect_error([&] { check_frame_finite(*m, *plan, d); }, what + "; the first stage whose output does: upsample");
  plan->head.scores.floats()[0] = INFINITY;
  test::expect_error([&] { check_frame_finite(*m, *plan, d); }, "first stage whose output does: scoring");
  plan->head.logits.floats()[3] = kNaN;
  test::expect_error([&] { check_frame_finite(*m, *plan, d); }, "first stage whose output does: decoder");
  plan->features.floats()[5] = kNaN;
  test::expect_error([&] { check_frame_finite(*m, *plan, d); }, "first stage whose output does: backbone");
  plan->input.floats()[0] = kNaN;
  test::expect_error([&] { check_frame_finite(*m, *plan, d); }, "first stage whose output does: preprocess");
}

TEST(FrameFinite, FloatImagesMustBeInTheUnitRange) {
  Image img = test::random_image(8, 4, 1);
  img.planes[3] = -0.0f, img.planes[4] = 1.0f, img.planes[5] = 0.0f;  // the ends of the range, -0 included
  EXPECT_NO_THROW(check_image(ImageView(img)));
  for (float& v : img.planes) v *= 255.0f;  // an 8-bit image passed as float without / 255: a different map before
  try {
    check_image(ImageView(img));
    ADD_FAILURE() << "0-255 floats were accepted";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("image: float values must lie in [0, 1] (RGB / 255), but they span ["));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("an 8-bit image? divide it by 255, or pass it as uint8"));
  }
  img = test::random_image(8, 4, 1);
  img.planes[40] = -0.25f;
  test::expect_error([&] { check_image(ImageView(img)); }, "first outside: -0.25 at channel 1, pixel (0, 1)");
  img.planes[40] = kNaN;
  test::expect_error([&] { check_image(ImageView(img)); }, "image: value nan at channel 1, pixel (0, 1) is not finite");
}

}  // namespace
}  // namespace pixood
