// estimate_frame_bytes (stages/frame.h) against the plans actually built: an upper bound of every plan's bytes
// plus the Detection's maps, and not a loose one (within 1.6x), for both backbone families, with and without a
// resize, the class maps and prototype upsampling; and the frame budget refusing before anything is built.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "backend/backend.h"
#include "model/backbone_loader.h"
#include "model/pixood_file.h"
#include "model/random_model.h"
#include "pixood/model.h"
#include "stages/frame.h"
#include "support/test_support.h"

namespace pixood {
namespace {

struct Case {
  const char* arch;
  int scale;  // eval_scale_factor (prototype upsampling)
  bool maps;
};

class FrameBudget : public ::testing::TestWithParam<Case> {};

TEST_P(FrameBudget, EstimateBoundsTheBuiltPlan) {
  const Case c = GetParam();
  RandomModelSpec spec;
  spec.arch = c.arch;
  spec.depth = 2;
  spec.embed_dim = 64;
  spec.heads = 2;
  spec.mlp = 128;
  spec.classes = 5;
  spec.prototypes_per_class = 16;
  spec.np_grid = 200;
  spec.label = 112;
  PixoodFile pm = make_random_model(spec);
  pm.eval_scale_factor = c.scale;
  BackboneLoadOptions bo;
  bo.heads = pm.backbone.heads;
  if (!pm.backbone.pos_interp.empty()) bo.pos_interp = parse_pos_interp(pm.backbone.pos_interp);
  bo.sibling_config = false;
  const LoadedBackbone bb = load_backbone_tensors(pm.backbone.embedded, "random", "embedded", bo);
  const std::unique_ptr<PreparedNetwork> m = prepare_network(get_backend(BackendKind::Ref), bb.weights, pm,
                                                         Precision::FP32, "random model");
  FrameSpec fs;
  fs.label = 112;
  fs.taps = pm.backbone.taps;
  fs.classes = {0, 2, 4};
  fs.class_scores = c.maps;
  fs.class_map = c.maps;
  for (const auto& [h, w] : std::vector<std::pair<int, int>>{{112, 112}, {100, 300}, {480, 640}, {64, 40}}) {
    for (PixelFormat f : {PixelFormat::RGB8, PixelFormat::PlanarF32}) {
      SCOPED_TRACE(testing::Message() << c.arch << " " << w << "x" << h << " format " << static_cast<int>(f));
      const auto plan = build_frame_plan(*m, fs, h, w, f);
      const size_t pixels = static_cast<size_t>(h) * w;
      const size_t outputs = pixels * sizeof(float) * (1 + (c.maps ? fs.classes.size() : 0)) + (c.maps ? pixels : 0);
      const size_t actual = plan->bytes() + outputs;
      const size_t estimate = estimate_frame_bytes(*m, fs, h, w, f);
      EXPECT_GE(estimate, actual);
      EXPECT_LE(static_cast<double>(estimate), 1.6 * static_cast<double>(actual));
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Archs, FrameBudget,
                         ::testing::Values(Case{"dinov2_vits14", 1, false}, Case{"dinov3_vits16", 1, true},
                                           Case{"dinov2_vits14", 2, true}),
                         [](const auto& info) {
                           return std::string(info.param.arch) + "_scale" + std::to_string(info.param.scale) +
                                  (info.param.maps ? "_maps" : "");
                         });

TEST(FrameBudget, SessionRefusesAFrameOverItsBudgetBeforeBuildingAPlan) {
  test::TempDir tmp;
  RandomModelSpec spec;
  spec.arch = "dinov2_vits14";
  spec.depth = 1;
  spec.embed_dim = 32;
  spec.heads = 1;
  spec.mlp = 64;
  spec.classes = 3;
  spec.prototypes_per_class = 4;
  spec.np_grid = 200;
  spec.label = 112;
  const std::string path = (tmp / "m.pixood").string();
  write_model(path, make_random_model(spec));
  SessionOptions o;
  o.backend = BackendKind::Ref;
  o.plans.max_frame_bytes = size_t{2} << 20;  // 2 MiB: a 112x112 frame fits, 1000x1000 does not
  Session s = Model::open(path).session(o);
  std::vector<uint8_t> small(112 * 112 * 3, 100), big(1000 * 1000 * 3, 100);
  EXPECT_NO_THROW(s.detect(ImageView::rgb8(small.data(), 112, 112)));
  try {
    s.detect(ImageView::rgb8(big.data(), 1000, 1000));
    FAIL() << "a frame over the budget was run";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("a 1000x1000 image needs about"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("over the frame budget of 2.0 MiB"));
    EXPECT_THAT(e.what(), ::testing::HasSubstr("max_frame_bytes"));
  }
  EXPECT_EQ(s.plan_stats().plans, 1u) << "no plan was built for the refused frame";
}

}  // namespace
}  // namespace pixood
