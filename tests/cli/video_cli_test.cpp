// `pixood detect --input VIDEO` end to end: the per-frame files, the overlay video, --every, --live's report,
// a truncated file (exit 1 after the good frames), options of the other kind of input refused. Tiny model and
// videos (64x48, 10 frames) made here.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/npy.h"
#include "pixood/image.h"
#include "support/test_support.h"
#include "support/video_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

size_t count_maps(const fs::path& dir) {
  size_t n = 0;
  for (const auto& e : fs::directory_iterator(dir)) n += e.path().string().ends_with(".anomaly.npy");
  return n;
}

nlohmann::json summary(const fs::path& dir) { return nlohmann::json::parse(std::ifstream(dir / "video.json")); }

TEST(VideoCli, MapsOverlayVideoAndEvery) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  test::write_synthetic_video(tmp / "drive.mp4", {.frames = 10});
  const auto r = test::run_cli({"detect", "--model", model, "--input", (tmp / "drive.mp4").string(), "--output",
                                (tmp / "out").string(), "--video-out", (tmp / "overlay.mp4").string(), "--every",
                                "2", "--save-maps"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("5 frame(s) of"));
  EXPECT_THAT(r.out, HasSubstr("(10 decoded, 5 skipped by --every, 0 dropped to keep up;"));
  EXPECT_THAT(r.out, HasSubstr("frames/s"));
  EXPECT_EQ(count_maps(tmp / "out"), 5u);
  const Tensor map = read_npy((tmp / "out" / "frame_000004_0.400s.anomaly.npy").string());
  EXPECT_EQ(map.shape(), (Shape{48, 64}));
  EXPECT_EQ(test::reference_decode(tmp / "overlay.mp4").size(), 5u);
  const nlohmann::json j = summary(tmp / "out");
  EXPECT_EQ(j["detected"], 5);
  EXPECT_EQ(j["source_frames"], 10);
  EXPECT_TRUE(j["error"].is_null());

  // Without --save-maps: the frame table and the summary only.
  const auto plain = test::run_cli({"detect", "--model", model, "--input", (tmp / "drive.mp4").string(), "--output",
                                    (tmp / "plain").string()});
  ASSERT_EQ(plain.exit_code, 0) << plain.out;
  EXPECT_EQ(count_maps(tmp / "plain"), 0u);
  EXPECT_TRUE(fs::exists(tmp / "plain" / "frames.csv"));
}

// A source far faster than the detector (1000 frames/s): --live drops and says how many.
TEST(VideoCli, LiveReportsDroppedFrames) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  test::write_synthetic_video(tmp / "fast.mkv", {.width = 128, .height = 96, .frames = 40, .fps = 1000});
  const auto r = test::run_cli({"detect", "--model", model, "--input", (tmp / "fast.mkv").string(), "--output",
                                (tmp / "out").string(), "--live", "--threads", "1"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = summary(tmp / "out");
  EXPECT_EQ(j["decoded"], 40);
  EXPECT_EQ(j["detected"].get<int>() + j["dropped"].get<int>(), 40);
  EXPECT_GT(j["dropped"].get<int>(), 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr(fmt::format("{} dropped to keep up", j["dropped"].get<int>())));
}

TEST(VideoCli, TruncatedFileExitsOneAfterTheGoodFrames) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  test::write_synthetic_video(tmp / "full.mp4", {.frames = 10, .faststart = true});
  std::vector<unsigned char> bytes = test::read_file(tmp / "full.mp4");
  bytes.resize(bytes.size() * 9 / 10);
  test::write_file(tmp / "cut.mp4", bytes);
  const auto r = test::run_cli({"detect", "--model", model, "--input", (tmp / "cut.mp4").string(), "--output",
                                (tmp / "out").string(), "--save-maps"});
  test::expect_error(r, "cut.mp4: a corrupt or truncated packet after");
  const size_t good = count_maps(tmp / "out");
  EXPECT_GE(good, 2u);
  EXPECT_LT(good, 10u);
  EXPECT_THAT(r.out, HasSubstr(fmt::format("the {} frame(s) before it were detected and written", good)));
  EXPECT_THAT(summary(tmp / "out")["error"].get<std::string>(), HasSubstr("truncated"));
}

TEST(VideoCli, OptionsOfTheOtherInputKindAreRefused) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  test::write_synthetic_video(tmp / "v.mp4", {.frames = 2});
  std::vector<uint8_t> rgb(64 * 48 * 3, 100);
  write_png_rgb8((tmp / "x.png").string(), 64, 48, rgb);
  test::expect_error(test::run_cli({"detect", "--model", model, "--input", (tmp / "x.png").string(), "--every", "2"}),
                     "--every applies to video and MCAP log inputs only");
  test::expect_error(test::run_cli({"detect", "--model", model, "--input", (tmp / "v.mp4").string(), "--keep-going"}),
                     "--keep-going applies to image, folder and MCAP log inputs only");
  // The image path still works next to the video one.
  const auto ok = test::run_cli({"detect", "--model", model, "--input", (tmp / "x.png").string(), "--output",
                                 (tmp / "o").string()});
  EXPECT_EQ(ok.exit_code, 0) << ok.out;
  EXPECT_TRUE(fs::exists(tmp / "o" / "x.anomaly.npy"));
}

}  // namespace
}  // namespace pixood
