// `pixood detect` and `pixood random-model` end to end: outputs per image, scoring variants within tolerance, and
// bad input as clear errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io/npy.h"
#include "model/random_model.h"
#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using test::expect_error;

using ::testing::HasSubstr;

void write_rgb(const std::string& path, int w, int h, int seed) {
  std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 31 + seed * 17) % 253);
  write_png_rgb8(path, w, h, rgb);
}

TEST(DetectCli, FolderOfImagesOfDifferentSizes) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  std::filesystem::create_directory(tmp / "in");
  write_rgb((tmp / "in" / "a.png").string(), 160, 96, 1);
  write_rgb((tmp / "in" / "b.png").string(), 90, 140, 2);
  const auto r = test::run_cli({"detect", "--model", model, "--input", (tmp / "in").string(), "--output",
                                (tmp / "out").string(), "--save-classes"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("median ms over 2 frame(s)"));
  EXPECT_EQ(read_npy((tmp / "out" / "a.anomaly.npy").string()).shape(), (Shape{96, 160}));
  EXPECT_EQ(read_npy((tmp / "out" / "b.anomaly.npy").string()).shape(), (Shape{140, 90}));
  const RawImage overlay = read_image((tmp / "out" / "b.overlay.png").string());
  EXPECT_EQ(overlay.width, 90);
  EXPECT_EQ(overlay.height, 140);
  EXPECT_TRUE(std::filesystem::exists(tmp / "out" / "a.classes.png"));
  for (float v : read_npy((tmp / "out" / "a.anomaly.npy").string()).to_f32_vector()) {
    ASSERT_GE(v, 0.0f);
    ASSERT_LE(v, 1.0f);
  }
}

TEST(DetectCli, ScoringVariantsWithinTolerance) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const std::string img = (tmp / "x.png").string();
  write_rgb(img, 128, 64, 3);
  std::vector<std::vector<float>> maps;
  for (const char* v : {"baseline", "exact", "lut"}) {
    const auto out = tmp / v;
    const auto r = test::run_cli({"detect", "--model", model, "--input", img, "--output", out.string(), "--scoring", v,
                                  "--classes", "all"});
    ASSERT_EQ(r.exit_code, 0) << r.out;
    maps.push_back(read_npy((out / "x.anomaly.npy").string()).to_f32_vector());
  }
  EXPECT_LE(test::compare(maps[1], maps[0]).max_abs, 2e-5);  // exact vs baseline
  EXPECT_LE(test::compare(maps[2], maps[0]).max_abs, 2e-2);  // lut vs baseline (grid interpolation)
}

TEST(DetectCli, BadInput) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const std::string img = (tmp / "x.png").string();
  write_rgb(img, 64, 64, 4);
  expect_error(test::run_cli({"detect", "--model", model, "--input", img, "--classes", "7"}), "out of range 0..2");
  std::filesystem::create_directory(tmp / "empty");
  expect_error(test::run_cli({"detect", "--model", model, "--input", (tmp / "empty").string()}), "holds no");
  expect_error(test::run_cli({"detect", "--model", img, "--input", img}), "not a pixood model");
  // A model whose backbone lives in a file that is gone.
  RandomModelSpec s;
  s.arch = "dinov3_vits16";
  s.depth = 1;
  s.classes = 2;
  s.prototypes_per_class = 2;
  s.np_grid = 100;
  PixoodModel m = make_random_model(s);
  m.backbone.embedded.clear();
  m.backbone.path = "gone.pth";
  // The writer records the backbone's size and digest, so the file exists then and is removed after.
  test::write_file(tmp / "gone.pth", std::vector<unsigned char>{'x'});
  write_model((tmp / "ref.pixood").string(), m);
  std::filesystem::remove(tmp / "gone.pth");
  expect_error(test::run_cli({"detect", "--model", (tmp / "ref.pixood").string(), "--input", img}),
               "backbone file 'gone.pth'");
  const auto help = test::run_cli({"detect", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.out, HasSubstr("--scoring"));
}

}  // namespace
}  // namespace pixood
