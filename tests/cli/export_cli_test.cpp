// `pixood export` on a tiny random model: the files it writes, the manifest, export_preprocess against the
// reference input, and bad input (unknown option, sizes, a model without a LUT, a wrong reference image). The
// numerical checks against ONNX Runtime are in tests/python/test_export.py.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <tuple>
#include <nlohmann/json.hpp>

#include "export/exporter.h"
#include "io/npy.h"
#include "model/pixood_file.h"
#include "model/random_model.h"
#include "export/export.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

nlohmann::json read_json(const fs::path& p) {
  std::ifstream f(p);
  return nlohmann::json::parse(f);
}

TEST(ExportCli, WritesCheckedGraphsManifestAndReference) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);  // DINOv3-S/16, 2 blocks, label 128
  const Image img = test::random_image(200, 100, 3);
  std::vector<uint8_t> rgb(static_cast<size_t>(img.width) * img.height * 3);
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < img.width * img.height; ++i)
      rgb[static_cast<size_t>(i) * 3 + c] = static_cast<uint8_t>(img.planes[static_cast<size_t>(c * img.width * img.height + i)] * 255.0f);
  const std::string png = (tmp / "frame.png").string();
  write_png_rgb8(png, img.width, img.height, rgb);
  const fs::path out = tmp / "export";
  const auto r = test::run_cli({"export", "--model", model, "--input-size", "200x100", "--reference-image", png,
                                "--out", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("network input 128x64"));
  for (const char* f : {"pixood_head.onnx", "pixood_scoring.onnx", "pixood-export.json", "reference/input.npy",
                        "reference/logits.npy", "reference/distances.npy", "reference/anomaly.npy"})
    EXPECT_TRUE(fs::is_regular_file(out / f)) << f;
  const auto j = read_json(out / "pixood-export.json");
  EXPECT_EQ(j["format"], "pixood-onnx-export");
  EXPECT_EQ(j["preprocess"]["input_width"], 128);
  EXPECT_EQ(j["preprocess"]["input_height"], 64);
  EXPECT_EQ(j["graphs"][0]["outputs"][0]["name"], "logits");
  EXPECT_EQ(j["graphs"][0]["outputs"][0]["shape"], nlohmann::json::array({8 * 4, 3}));  // 16-px patches
  EXPECT_EQ(j["graphs"][1]["outputs"][0]["shape"], nlohmann::json::array({100, 200}));
  EXPECT_EQ(j["model"]["fnv1a64"].get<std::string>().size(), 16u);

  // The public preprocessing reproduces the reference input bit for bit (same code path as the Detector).
  const Image frame = load_rgb(png);
  const std::vector<float> x = export_preprocess(frame, read_export_preprocess((out / "pixood-export.json").string()));
  const Tensor ref = read_npy((out / "reference/input.npy").string());
  ASSERT_EQ(ref.numel(), static_cast<int64_t>(x.size()));
  const test::Diff d = test::compare(x, {ref.data_as<float>(), x.size()});
  EXPECT_EQ(d.max_abs, 0.0);
  test::expect_error([&] { export_preprocess(test::random_image(100, 100, 1), read_export_preprocess((out / "pixood-export.json").string())); },
               "the export expects 200x100");
  // An edited manifest (issue 24): the model loader's bounds, not only "positive", and a number beyond float32.
  for (const auto& [key, value, message] :
       {std::tuple{"std", nlohmann::json(1e-44), "preprocess.std[1] = 9.80909e-45 is outside [0.0001, 10000]"},
        std::tuple{"mean", nlohmann::json(3e38), "preprocess.mean[1] = 3e+38 is outside [-100, 100]"},
        std::tuple{"mean", nlohmann::json(1e300), "preprocess.mean[1] holds 1e+300, not a finite 32-bit float"}}) {
    nlohmann::json edited = j;
    edited["preprocess"][key][1] = value;
    std::ofstream(out / "edited.json") << edited.dump();
    test::expect_error([&] { read_export_preprocess((out / "edited.json").string()); }, message);
  }
}

TEST(ExportCli, BadInputGivesClearErrors) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const std::string out = (tmp / "o").string();
  auto run = [&](std::vector<std::string> extra, const std::string& m = "") {
    std::vector<std::string> args{"export", "--model", m.empty() ? model : m, "--out", out};
    args.insert(args.end(), extra.begin(), extra.end());
    return test::run_cli(args);
  };
  auto unknown = run({"--input-size", "200x100", "--bogus", "1"});
  EXPECT_NE(unknown.exit_code, 0);
  EXPECT_THAT(unknown.out, HasSubstr("--bogus"));
  test::expect_error(run({"--input-size", "200x100", "--no-resize"}), "multiples of the patch size 16");
  test::expect_error(run({"--input-size", "200-100"}), "expected WIDTHxHEIGHT");
  test::expect_error(run({"--input-size", "0x100"}), "expected WIDTHxHEIGHT");
  test::expect_error(run({"--input-size", "200x100", "--classes", "nope"}), "'nope' is neither a class name");
  auto bad_precision = run({"--input-size", "200x100", "--precision", "fp8"});
  EXPECT_NE(bad_precision.exit_code, 0);
  EXPECT_THAT(bad_precision.out, HasSubstr("fp8"));
  auto bad_format = run({"--input-size", "200x100", "--format", "tflite"});
  EXPECT_NE(bad_format.exit_code, 0);
  EXPECT_THAT(bad_format.out, HasSubstr("tflite"));
  const std::string png = (tmp / "small.png").string();
  write_png_rgb8(png, 4, 4, std::vector<uint8_t>(48, 100));
  test::expect_error(run({"--input-size", "200x100", "--reference-image", png}), "is 4x4, but the export is for 200x100");
  test::expect_error(run({"--input-size", "200x100"}, (tmp / "missing.pixood").string()), "missing.pixood");
  EXPECT_FALSE(fs::exists(tmp / "o" / "pixood-export.json"));  // nothing half-written on error

}

// A model without a LUT (the file format always stores one, so this is an in-memory model): --scoring lut is
// refused before anything is built or written, --scoring exact exports.
TEST(ExportCli, ModelWithoutLutNeedsExactScoring) {
  test::TempDir tmp;
  RandomModelSpec spec;
  spec.arch = "dinov3_vits16";
  spec.depth = 1;
  spec.classes = 3;
  spec.prototypes_per_class = 4;
  spec.label = 64;
  PixoodFile m = make_random_model(spec);
  m.np.lut = LutGrid{};
  BackboneLoadOptions bo;
  bo.heads = m.backbone.heads;
  bo.sibling_config = false;
  const LoadedBackbone lb = load_backbone_tensors(m.backbone.embedded, "embedded", "embedded", bo);
  ExportOptions o;
  o.model_path = test::make_cli_model(tmp);  // names a file for the fingerprint
  o.out_dir = (tmp / "o").string();
  o.image_width = o.image_height = 64;
  test::expect_error([&] { export_model(m, lb, o); }, "has no LUT (np.lut), so scoring lut cannot be exported; use scoring exact");
  EXPECT_FALSE(fs::exists(tmp / "o"));
  o.scoring = Scoring::Exact;
  const ExportResult r = export_model(m, lb, o);
  EXPECT_EQ(r.input_width, 64);
  EXPECT_TRUE(fs::is_regular_file(tmp / "o" / "pixood_scoring.onnx"));
}

TEST(ExportCli, Help) {
  const auto r = test::run_cli({"export", "--help"});
  EXPECT_EQ(r.exit_code, 0);
  for (const char* opt : {"--input-size", "--label", "--precision", "--graphs", "--scoring", "--classes", "--out",
                          "--reference-image", "--no-resize"})
    EXPECT_THAT(r.out, HasSubstr(opt));
}

}  // namespace
}  // namespace pixood
