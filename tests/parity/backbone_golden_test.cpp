// Backbone features against golden outputs of the real references (tests/fixtures/backbones, made by
// scripts/make_backbone_fixtures.py: transformers for the Hugging Face layout, the torch-hub DINOv2/DINOv3 code for
// the original layout). Tolerance: max abs error ≤ 1e-4 × the reference's max abs value (fp32), on every backend.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/npy.h"
#include "pixood/image.h"
#include "stages/preprocess.h"
#include "model/backbone_loader.h"
#include "pixood/backbone.h"
#include "pixood/runtime.h"
#include "support/backends.h"
#include "support/test_support.h"

namespace pixood {
namespace {

struct GoldenCase {
  std::string family, name, layout, input, features;
  std::vector<int> taps;
  int grid_h = 0, grid_w = 0;
  // Image cases: the PNG and the label / rounding torch preprocessed it with.
  std::string image, rounding;
  int label = 0;
};

void PrintTo(const GoldenCase& c, std::ostream* os) { *os << c.family << "/" << c.name; }

std::vector<GoldenCase> load_cases() {
  std::vector<GoldenCase> out;
  for (const char* family : {"dinov2", "dinov2_reg", "dinov3"}) {
    std::ifstream f(test::fixture(std::string("backbones/") + family + "/cases.json"));
    const auto j = nlohmann::json::parse(f);
    for (const auto& c : j.at("cases")) {
      GoldenCase g;
      g.family = family;
      g.name = c.at("name");
      g.layout = c.at("layout");
      g.input = c.at("input");
      g.features = c.at("features");
      g.taps = c.at("taps").get<std::vector<int>>();
      g.grid_h = c.at("grid")[0];
      g.grid_w = c.at("grid")[1];
      if (c.contains("image")) {
        g.image = c.at("image");
        g.label = c.at("label");
        g.rounding = c.at("rounding");
      }
      out.push_back(g);
    }
  }
  return out;
}

std::string weights_path(const GoldenCase& c) {
  return test::fixture("backbones/" + c.family + "/" + (c.layout == "hf" ? "model.safetensors" : "original.pth"));
}

class BackboneGolden : public ::testing::TestWithParam<std::tuple<GoldenCase, BackendKind>> {};

TEST_P(BackboneGolden, MatchesReference) {
  const auto& [c, backend] = GetParam();
  const std::string dir = test::fixture("backbones/" + c.family + "/");
  BackboneOptions opt;
  opt.backend = backend;
  Backbone bb = Backbone::load(weights_path(c), opt);
  const Tensor input = read_npy(dir + c.input);
  ASSERT_EQ(input.rank(), 3);
  const int H = static_cast<int>(input.dim(1)), W = static_cast<int>(input.dim(2));
  EXPECT_EQ(bb.grid(H, W), std::make_pair(c.grid_h, c.grid_w));
  std::vector<float> out;
  bb.extract(input.data_as<float>(), H, W, c.taps, out);
  const Tensor ref = read_npy(dir + c.features);
  ASSERT_EQ(ref.shape(), (Shape{static_cast<int64_t>(c.taps.size()), c.grid_h, c.grid_w, bb.info().embed_dim}));
  const test::Diff d = test::compare(out, ref.to_f32_vector());
  EXPECT_LE(d.max_abs, 1e-4 * d.ref_max_abs) << c.name << ": max abs err " << d.max_abs << ", ref max " << d.ref_max_abs;
}

// Every registered backend in fp32.
std::vector<std::tuple<GoldenCase, BackendKind>> all_cases() {
  test::register_test_backends();  // cuda-emu too, where built
  std::vector<std::tuple<GoldenCase, BackendKind>> v;
  for (const GoldenCase& c : load_cases()) {
    for (BackendKind k : available_backends()) {
      // The ref backend is slow: check it on the small inputs only.
      if (k != BackendKind::Ref || c.grid_h * c.grid_w <= 100) v.emplace_back(c, k);
    }
  }
  return v;
}

std::string case_name(const ::testing::TestParamInfo<std::tuple<GoldenCase, BackendKind>>& info) {
  const GoldenCase& c = std::get<0>(info.param);
  std::string backend(name(std::get<1>(info.param)));
  std::replace(backend.begin(), backend.end(), '-', '_');  // cuda-emu → cuda_emu (test names are identifiers)
  return c.family + "_" + c.name + "_" + backend;
}

INSTANTIATE_TEST_SUITE_P(Fixtures, BackboneGolden, ::testing::ValuesIn(all_cases()), case_name);

// The C++ preprocessing of the fixture image against torch's (F.interpolate bilinear antialias + ImageNet
// normalisation), to 1e-5 absolute, and the CLI end to end on it against the golden features.
TEST(BackboneGoldenImage, PreprocessAndCliMatchReference) {
  int checked = 0;
  for (const GoldenCase& c : load_cases()) {
    if (c.image.empty()) continue;
    const std::string dir = test::fixture("backbones/" + c.family + "/");
    const Image img = load_rgb(dir + c.image);
    const int patch = c.family == "dinov3" ? 16 : 14;
    const InputSize size = target_size(img.height, img.width, c.label, patch,
                                       c.rounding == "paper" ? Rounding::Paper : Rounding::Original);
    const Tensor ref_input = read_npy(dir + c.input);
    ASSERT_EQ(ref_input.shape(), (Shape{3, size.height, size.width})) << c.name;
    const Tensor input = preprocess(img, size, kImagenetMean, kImagenetStd);
    const test::Diff d = test::compare(std::span(input.data_as<float>(), static_cast<size_t>(input.numel())),
                                       ref_input.to_f32_vector());
    EXPECT_LE(d.max_abs, 1e-5) << c.name;

    test::TempDir tmp;
    const auto out = tmp / "f.npy";
    std::string taps;
    for (int t : c.taps) {
      if (!taps.empty()) taps += ',';
      taps += std::to_string(t);
    }
    const auto r = test::run_cli({"features", "--backbone", weights_path(c), "--image", dir + c.image, "--size",
                                  std::to_string(c.label), "--rounding", c.rounding, "--taps", taps, "--out",
                                  out.string()});
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_NE(r.out.find("grid: " + std::to_string(c.grid_h) + " " + std::to_string(c.grid_w)), std::string::npos)
        << r.out;
    const Tensor feats = read_npy(out.string());
    const test::Diff f = test::compare(feats.to_f32_vector(), read_npy(dir + c.features).to_f32_vector());
    EXPECT_LE(f.max_abs, 1e-4 * f.ref_max_abs) << c.name;
    ++checked;
  }
  EXPECT_GE(checked, 8);
}

TEST(BackboneLoad, ResolvesFixtureArchitectures) {
  const auto v2 = load_backbone(test::fixture("backbones/dinov2/original.pth"));
  EXPECT_EQ(v2.weights.arch.heads, 2);  // from config.json beside the file
  EXPECT_EQ(v2.weights.arch.depth, 3);
  EXPECT_EQ(v2.weights.arch.pos_interp, PosInterp::ScaleOffset);
  const auto v2hf = load_backbone(test::fixture("backbones/dinov2/model.safetensors"));
  EXPECT_EQ(v2hf.weights.arch.pos_interp, PosInterp::Size);
  const auto reg = load_backbone(test::fixture("backbones/dinov2_reg/original.pth"));
  EXPECT_EQ(reg.weights.arch.registers, 4);
  EXPECT_EQ(reg.weights.arch.pos_interp, PosInterp::SizeAntialias);
  const auto v3 = load_backbone(test::fixture("backbones/dinov3/original.pth"));
  EXPECT_EQ(v3.weights.arch.ln_eps, 1e-5f);
  ASSERT_EQ(v3.weights.arch.rope_periods.size(), 16u);
  EXPECT_EQ(v3.weights.arch.rope_periods[1], 1.3359375f);  // bf16-rounded, as stored in the file
  const auto v3hf = load_backbone(test::fixture("backbones/dinov3/model.safetensors"));
  EXPECT_NEAR(v3hf.weights.arch.rope_periods[1], 1.3335215f, 1e-6);  // computed
}

}  // namespace
}  // namespace pixood
