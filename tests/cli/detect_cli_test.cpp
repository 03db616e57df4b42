// `pixood detect` and `pixood random-model` end to end: outputs per image, scoring variants within tolerance, and
// bad input as clear errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>

#include "io/npy.h"
#include "model/random_model.h"
#include "model/random_weights.h"
#include "pixood/detector.h"
#include "pixood/image.h"
#include "support/test_support.h"
#include "support/varied.h"

namespace pixood {
namespace {

using test::expect_error;

using ::testing::HasSubstr;

// Uniform noise: on the test model (support/varied.h) every such frame has its own, varied map.
void write_rgb(const std::string& path, int w, int h, int seed) {
  std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
  Rng rng(static_cast<uint64_t>(seed) + 100);
  for (uint8_t& v : rgb) v = static_cast<uint8_t>(rng.uniform() * 256);
  write_png_rgb8(path, w, h, rgb);
}

std::vector<float> read_map(const std::filesystem::path& p) { return read_npy(p.string()).to_f32_vector(); }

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
  EXPECT_EQ(overlay.width, 480);   // the image, widened for the footer
  EXPECT_GT(overlay.height, 140);  // the image and the footer (colour bar, threshold, scoring region)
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
  EXPECT_TRUE(test::close_and_varied(maps[1], maps[0], 2e-5));  // exact vs baseline
  // lut vs baseline: the bilinear interpolation of the 200×200 grid (cells of 0.3 in logit and 0.005 in sim on
  // this model) reaches 0.05 where F_c is steep; on average it is about 1.4e-3.
  EXPECT_TRUE(test::close_and_varied(maps[2], maps[0], 0.1));
  EXPECT_LE(test::compare(maps[2], maps[0]).mean_abs, 5e-3);
  // Each option runs its own variant: lut's interpolation error shows (an option silently running another variant
  // would pass the bounds above).
  EXPECT_GT(test::compare(maps[2], maps[1]).max_abs, 1e-4);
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
  PixoodFile m = make_random_model(s);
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

TEST(DetectCli, NestedFoldersMirrorTheInputTree) {
  namespace fs = std::filesystem;
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  for (const char* scene : {"01_synth_track", "02_synth_track"}) {
    fs::create_directories(tmp / "in" / scene);
    write_rgb((tmp / "in" / scene / "000000.png").string(), scene[1] == '1' ? 64 : 48, 48, scene[1]);
  }
  const auto r = test::run_cli({"detect", "--model", model, "--input", (tmp / "in").string(), "--output",
                                (tmp / "out").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  for (const char* scene : {"01_synth_track", "02_synth_track"})
    for (const char* f : {"000000.anomaly.npy", "000000.overlay.png"})
      EXPECT_TRUE(fs::is_regular_file(tmp / "out" / scene / f)) << scene << "/" << f;
  // Each output is its own input's: the two frames differ in size.
  EXPECT_EQ(read_npy((tmp / "out" / "01_synth_track" / "000000.anomaly.npy").string()).shape(), (Shape{48, 64}));
  EXPECT_EQ(read_npy((tmp / "out" / "02_synth_track" / "000000.anomaly.npy").string()).shape(), (Shape{48, 48}));
}

TEST(DetectCli, OutputInsideInputIsNeverReadBack) {
  namespace fs = std::filesystem;
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  fs::create_directories(tmp / "in");
  write_rgb((tmp / "in" / "frame.png").string(), 64, 48, 1);
  const std::vector<std::string> args = {"detect", "--model", model, "--input", (tmp / "in").string(), "--output",
                                         (tmp / "in" / "out").string()};
  ASSERT_EQ(test::run_cli(args).exit_code, 0);
  const auto second = test::run_cli(args);
  ASSERT_EQ(second.exit_code, 0) << second.out;
  EXPECT_THAT(second.out, HasSubstr("1 image(s)"));
  EXPECT_THAT(second.out, HasSubstr("0 computed, 1 already done"));
  EXPECT_FALSE(fs::exists(tmp / "in" / "out" / "out"));
  EXPECT_FALSE(fs::exists(tmp / "in" / "out" / "frame.overlay.overlay.png"));
}

TEST(DetectCli, UnsupportedAndCorruptFilesWithKeepGoing) {
  namespace fs = std::filesystem;
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  fs::create_directories(tmp / "in");
  write_rgb((tmp / "in" / "a.png").string(), 64, 48, 1);
  write_rgb((tmp / "in" / "c.png").string(), 64, 48, 2);
  const std::string junk = "not an image";
  test::write_file(tmp / "in" / "b.png", {reinterpret_cast<const unsigned char*>(junk.data()), junk.size()});
  test::write_file(tmp / "in" / "d.webp", {reinterpret_cast<const unsigned char*>(junk.data()), junk.size()});
  const std::vector<std::string> base = {"detect", "--model", model, "--input", (tmp / "in").string(), "--output",
                                         (tmp / "out").string()};
  // A folder holding a WebP: a clear refusal naming it, before any work.
  expect_error(test::run_cli(base), "d.webp");
  EXPECT_FALSE(fs::exists(tmp / "out" / "a.anomaly.npy"));
  std::vector<std::string> keep = base;
  keep.push_back("--keep-going");
  const auto r = test::run_cli(keep);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("b.png"));
  EXPECT_THAT(r.out, HasSubstr("d.webp"));
  EXPECT_THAT(r.out, HasSubstr("2 of 4 file(s) failed"));
  EXPECT_TRUE(fs::is_regular_file(tmp / "out" / "a.anomaly.npy"));
  EXPECT_TRUE(fs::is_regular_file(tmp / "out" / "c.anomaly.npy"));
  EXPECT_FALSE(fs::exists(tmp / "out" / "b.anomaly.npy"));
  for (const auto& e : fs::directory_iterator(tmp / "out"))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << "a temporary file left: " << e.path();
  // Rerun: the finished frames are skipped; another threshold redoes every frame.
  const auto again = test::run_cli(keep);
  EXPECT_THAT(again.out, HasSubstr("0 computed, 2 already done"));
  // Another threshold redraws the overlays from the saved maps; it detects nothing again.
  keep.insert(keep.end(), {"--threshold", "0.3"});
  const auto other = test::run_cli(keep);
  EXPECT_THAT(other.out, HasSubstr("0 computed, 0 already done, 2 redrawn for the threshold"));
}

TEST(DetectCli, KilledRunsResumeToTheSameOutputs) {
  namespace fs = std::filesystem;
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  for (int i = 0; i < 4; ++i) {
    fs::create_directories(tmp / "in" / std::to_string(i % 2));
    write_rgb((tmp / "in" / std::to_string(i % 2) / ("f" + std::to_string(i) + ".png")).string(), 64, 48, i);
  }
  auto args = [&](const fs::path& out) {
    return std::vector<std::string>{"detect", "--model", model, "--input", (tmp / "in").string(), "--output",
                                    out.string(), "--save-classes", "--threads", "1"};
  };
  ASSERT_EQ(test::run_cli(args(tmp / "ref")).exit_code, 0);
  auto files = [](const fs::path& dir) {
    std::map<std::string, std::vector<unsigned char>> m;
    for (const auto& e : fs::recursive_directory_iterator(dir))
      if (e.is_regular_file() && e.path().filename().string()[0] != '.')
        m[e.path().lexically_relative(dir).string()] = test::read_file(e.path());
    return m;
  };
  const auto ref = files(tmp / "ref");
  ASSERT_EQ(ref.size(), 12u);
  // The four maps vary, differ from one another and are each their own input's (the library's map of that PNG),
  // so an output written under another frame's name shows.
  std::vector<std::vector<float>> maps;
  DetectorOptions one_thread;
  one_thread.threads = 1;
  Detector det = Detector::open(model, one_thread);
  for (int i = 0; i < 4; ++i) {
    const fs::path frame = fs::path(std::to_string(i % 2)) / ("f" + std::to_string(i));
    maps.push_back(read_map(tmp / "ref" / (frame.string() + ".anomaly.npy")));
    ASSERT_TRUE(test::varied(maps.back())) << frame;
    EXPECT_EQ(maps.back(), det.detect(load_rgb((tmp / "in" / (frame.string() + ".png")).string())).anomaly) << frame;
    for (int j = 0; j < i; ++j) ASSERT_GT(test::compare(maps[static_cast<size_t>(i)], maps[static_cast<size_t>(j)]).max_abs, 1e-3);
  }
  int k = 0;
  for (const char* delay : {"0.1", "0.5"}) {  // during the model load, during the frames
    const fs::path out = tmp / ("killed" + std::to_string(k++));
    std::string cmd = "timeout -s KILL " + std::string(delay) + " '" + std::string(PIXOOD_CLI_PATH) + "'";
    for (const std::string& a : args(out)) cmd += " '" + a + "'";
    cmd += " >/dev/null 2>&1";
    (void)std::system(cmd.c_str());  // SIGKILL somewhere in the run (or after it)
    if (fs::exists(out))
      for (const auto& e : fs::recursive_directory_iterator(out)) {
        if (!e.is_regular_file() || e.path().string().find(".tmp.") != std::string::npos) continue;
        const auto rel = e.path().lexically_relative(out).string();
        if (e.path().filename().string()[0] != '.') {
          EXPECT_EQ(test::read_file(e.path()), ref.at(rel)) << "half-written under its name: " << rel;
        }
      }
    const auto r = test::run_cli(args(out));
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_EQ(files(out), ref) << "after a kill at " << delay << " s";
  }
}

TEST(DetectCli, PicturesExplainThemselves) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const std::string img = (tmp / "x.png").string();
  write_rgb(img, 64, 48, 3);
  const auto r = test::run_cli({"detect", "--model", model, "--input", img, "--output", (tmp / "o").string(),
                                "--save-classes", "--save-heatmap"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  for (const char* f : {"x.overlay.png", "x.heatmap.png", "x.classes.png"}) {
    const RawImage p = read_image((tmp / "o" / f).string());
    EXPECT_EQ(p.channels, 3) << f;
    EXPECT_GT(p.height, 48) << f << ": no footer (legend / colour bar)";
  }
}

}  // namespace
}  // namespace pixood
