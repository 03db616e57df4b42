// Issue 24 (part B), end to end through the CLI: no hang on odd files, resume keyed to what was done, evaluation
// ranking kept, undefined metrics refused, late failures early and clear, one option vocabulary. Each test ran
// against the CLI before these fixes (PIXOOD_TEST_CLI) and failed there.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "core/tensor.h"
#include "io/npy.h"
#include "pixood/image.h"
#include "support/test_support.h"
#include "support/video_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

test::CliResult run_bounded(const std::vector<std::string>& args, const std::vector<std::string>& env = {},
                            int seconds = 120, bool stderr_only = false) {
  return test::run_cli_bounded(args, env, seconds, stderr_only);
}

void image(const fs::path& path, int w, int h, int seed) {
  fs::create_directories(path.parent_path());
  std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 31 + static_cast<size_t>(seed) * 17) % 253);
  write_png_rgb8(path.string(), w, h, rgb);
}

// A later write with another modification time than the file's (the kernel clock ticks coarsely).
void replace_later(const fs::path& from, const fs::path& to) {
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  fs::copy_file(from, to, fs::copy_options::overwrite_existing);
}

std::string text_of(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

std::vector<std::string> detect(const std::string& model, const fs::path& in, const fs::path& out) {
  return {"detect", "--model", model, "--input", in.string(), "--output", out.string(), "--threads", "1"};
}

// A FIFO given as the input, or lying in an input folder, never blocks: refused by name (--keep-going skips it).
TEST(RobustnessCli, FifoInputsAreRefusedNotWaitedFor) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  ASSERT_EQ(::mkfifo((tmp / "pipe.png").c_str(), 0600), 0);
  auto r = run_bounded(detect(model, tmp / "pipe.png", tmp / "o"), {}, 30);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("pipe.png' is a FIFO (named pipe), not a regular file"));
  const std::string backbone = (tmp / "b.safetensors").string();
  ASSERT_EQ(run_bounded({"random-backbone", "--arch", "dinov2_vits14", "--embed-dim", "32", "--depth", "1", "--heads",
                         "2", "--mlp", "64", "--out", backbone}).exit_code, 0);
  r = run_bounded({"features", "--backbone", backbone, "--image", (tmp / "pipe.png").string(), "--size", "28",
                   "--out", (tmp / "f.npy").string()}, {}, 30);
  EXPECT_EQ(r.exit_code, 1) << "blocked on the FIFO? " << r.out;
  EXPECT_THAT(r.out, HasSubstr("pipe.png' is a FIFO"));
  image(tmp / "in" / "a.png", 40, 30, 1);
  ASSERT_EQ(::mkfifo((tmp / "in" / "b.png").c_str(), 0600), 0);
  r = run_bounded(detect(model, tmp / "in", tmp / "o2"), {}, 30);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("b.png: is a FIFO (named pipe)"));
  auto args = detect(model, tmp / "in", tmp / "o3");
  args.push_back("--keep-going");
  r = run_bounded(args, {}, 30);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("1 image(s) -> "));
  EXPECT_TRUE(fs::exists(tmp / "o3" / "a.anomaly.npy"));
}

// detect's resume: a replaced input or an emptied map is recomputed, never "already done"; `DIR/` is `DIR`; a new
// --threshold redraws the pictures and leaves the maps as they are. The run's record holds real times.
TEST(RobustnessCli, DetectResumeIsKeyedToInputsAndOutputs) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  image(tmp / "in" / "a.png", 40, 30, 1);
  image(tmp / "in" / "sub" / "b.png", 40, 30, 2);
  image(tmp / "other.png", 40, 30, 3);
  const fs::path out = tmp / "out";
  ASSERT_EQ(run_bounded(detect(model, tmp / "in", out)).exit_code, 0);
  const std::string map_a = text_of(out / "a.anomaly.npy"), map_b = text_of(out / "sub" / "b.anomaly.npy");

  auto r = run_bounded(detect(model, fs::path((tmp / "in").string() + "/"), out));
  EXPECT_THAT(r.out, HasSubstr("(0 computed, 2 already done")) << "DIR/ is the same input as DIR";

  replace_later(tmp / "other.png", tmp / "in" / "a.png");
  r = run_bounded(detect(model, tmp / "in", out));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("(1 computed, 1 already done"));
  EXPECT_NE(text_of(out / "a.anomaly.npy"), map_a) << "the map of the replaced image is the old one";

  fs::resize_file(out / "sub" / "b.anomaly.npy", 0);
  r = run_bounded(detect(model, tmp / "in", out));
  EXPECT_THAT(r.out, HasSubstr("(1 computed, 1 already done"));
  EXPECT_EQ(text_of(out / "sub" / "b.anomaly.npy"), map_b);

  const std::string overlay = text_of(out / "a.overlay.png"), map_now = text_of(out / "a.anomaly.npy");
  auto args = detect(model, tmp / "in", out);
  args.insert(args.end(), {"--threshold", "0.05"});
  r = run_bounded(args);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("(0 computed, 0 already done, 2 redrawn for the threshold"));
  EXPECT_NE(text_of(out / "a.overlay.png"), overlay);
  EXPECT_EQ(text_of(out / "a.anomaly.npy"), map_now);

  const nlohmann::json settings = nlohmann::json::parse(text_of(out / ".pixood-run.json"));
  const auto mtime = settings["model"]["mtime_ns"].get<int64_t>();
  const auto now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                       std::chrono::system_clock::now().time_since_epoch()).count();
  EXPECT_GT(mtime, now - int64_t{3600} * 1000000000) << settings.dump();
  EXPECT_LE(mtime, now);
}

// A symlink loop in the input folder: a clear error naming it; with --keep-going the other frames run.
TEST(RobustnessCli, SymlinkLoopIsListedNotFatal) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  image(tmp / "in" / "a.png", 40, 30, 1);
  fs::create_directories(tmp / "in" / "d");
  fs::create_directory_symlink(tmp / "in", tmp / "in" / "d" / "loop");
  auto r = run_bounded(detect(model, tmp / "in", tmp / "o"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("a symlink loop"));
  EXPECT_THAT(r.out, Not(HasSubstr("filesystem error")));
  auto args = detect(model, tmp / "in", tmp / "o");
  args.push_back("--keep-going");
  r = run_bounded(args);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("1 image(s) -> "));
  EXPECT_TRUE(fs::exists(tmp / "o" / "a.anomaly.npy"));
}

// An image whose overlay (the image plus its footer) is larger than the input pixel limit: the overlay is
// written, not refused after the work.
TEST(RobustnessCli, OverlayOverThePixelLimitIsWritten) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  image(tmp / "big.png", 480, 200, 1);  // 96 000 pixels, under the limit below; the overlay is taller
  const auto r = run_bounded(detect(model, tmp / "big.png", tmp / "o"), {"PIXOOD_MAX_IMAGE_PIXELS=100000"});
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(fs::exists(tmp / "o" / "big.anomaly.npy"));
  EXPECT_TRUE(fs::exists(tmp / "o" / "big.overlay.png"));
}

// Video: an output that is the input (another name, same file) is refused; FFmpeg's own lines do not come first.
TEST(RobustnessCli, VideoOutputThatIsTheInputAndFfmpegLines) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  test::write_synthetic_video(tmp / "a.mp4", {.frames = 3});
  fs::create_symlink(tmp / "a.mp4", tmp / "same.mp4");
  const std::string before = text_of(tmp / "a.mp4");
  auto r = run_bounded({"detect", "--model", model, "--input", (tmp / "a.mp4").string(), "--output",
                        (tmp / "v").string(), "--video-out", (tmp / "same.mp4").string()});
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("is the input"));
  EXPECT_EQ(text_of(tmp / "a.mp4"), before);
  // The index (moov) at the end, the file cut in half: FFmpeg complains "moov atom not found".
  std::string half = before.substr(0, before.size() / 2);
  std::ofstream(tmp / "cut.mp4", std::ios::binary) << half;
  r = run_bounded({"detect", "--model", model, "--input", (tmp / "cut.mp4").string(), "--output",
                   (tmp / "v2").string()}, {}, 60, true);
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, StartsWith("error: ")) << "FFmpeg's own log came first";
  EXPECT_THAT(r.out, HasSubstr("moov atom not found"));
}

// The video's progress bar: its last line once (stderr is not a terminal here: one line per report).
TEST(RobustnessCli, VideoProgressEndsOnce) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  test::write_synthetic_video(tmp / "a.mp4", {.frames = 4});
  const auto r = run_bounded({"detect", "--model", model, "--input", (tmp / "a.mp4").string(), "--output",
                              (tmp / "v").string(), "--threads", "1"}, {}, 120, true);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  size_t finals = 0;
  for (size_t at = 0; (at = r.out.find("4/4 100%", at)) != std::string::npos; ++at) ++finals;
  EXPECT_EQ(finals, 1u) << r.out;
}

void gray_png(const fs::path& path, int w, int h, const std::vector<uint16_t>& v) {
  fs::create_directories(path.parent_path());
  RawImage raw;
  raw.width = w, raw.height = h, raw.channels = 1, raw.samples = v;
  write_png(path.string(), raw);
}

void save_map(const fs::path& path, int w, int h, const std::vector<float>& v) {
  fs::create_directories(path.parent_path());
  write_npy(path.string(), Tensor::from_f32({h, w}, v));
}

double ap_of(const fs::path& report) { return nlohmann::json::parse(text_of(report))["runs"][0]["ap"].get<double>(); }

std::vector<std::string> eval_scores(const fs::path& root, const fs::path& scores, const fs::path& out) {
  return {"eval", "--dataset", "folder", "--root", root.string(), "--scores", scores.string(), "--out", out.string(),
          "--worst", "0"};
}

// A folder dataset of 4 frames, masks in {0, 1} (or {0, 255}), and maps of 64 levels k/64 whose order-preserving
// rescalings must rank the same: x 1e5 (beyond float16's range), + 1000 (0.5 apart in float16), x 1e-9 (below
// its smallest step).
struct Folder {
  fs::path root, raw, x1e5, p1000, xsmall;
};
Folder make_folder(const test::TempDir& tmp, uint16_t positive) {
  Folder f{tmp / "ds", tmp / "raw", tmp / "x1e5", tmp / "p1000", tmp / "xsmall"};
  const int w = 32, h = 24;
  uint32_t state = 7;
  auto next = [&] { return (state = state * 1664525u + 1013904223u) >> 8; };
  for (int i = 0; i < 4; ++i) {
    const std::string name = "f" + std::to_string(i);
    std::vector<uint16_t> mask(static_cast<size_t>(w * h));
    std::vector<float> raw(mask.size()), a(mask.size()), b(mask.size()), c(mask.size());
    for (size_t p = 0; p < mask.size(); ++p) {
      const bool pos = next() % 5 == 0;
      mask[p] = pos ? positive : 0;
      const int k = std::min<int>(63, static_cast<int>(next() % 48) + (pos ? 15 : 0));
      raw[p] = static_cast<float>(k) / 64.0f;
      a[p] = raw[p] * 1e5f;
      b[p] = raw[p] + 1000.0f;
      c[p] = raw[p] * 1e-9f;
    }
    image(f.root / "images" / (name + ".png"), w, h, i);
    gray_png(f.root / "masks" / (name + ".png"), w, h, mask);
    save_map(f.raw / (name + ".anomaly.npy"), w, h, raw);
    save_map(f.x1e5 / (name + ".anomaly.npy"), w, h, a);
    save_map(f.p1000 / (name + ".anomaly.npy"), w, h, b);
    save_map(f.xsmall / (name + ".anomaly.npy"), w, h, c);
  }
  return f;
}

// Order-preserving rescalings of the same maps give the same AP (they used to give other numbers, silently).
TEST(RobustnessCli, EvalRankingSurvivesRescaledMaps) {
  test::TempDir tmp;
  const Folder f = make_folder(tmp, 1);
  ASSERT_EQ(run_bounded(eval_scores(f.root, f.raw, tmp / "r0")).exit_code, 0);
  const double ap = ap_of(tmp / "r0" / "report.json");
  int k = 1;
  for (const fs::path& maps : {f.x1e5, f.p1000, f.xsmall}) {
    const fs::path out = tmp / ("r" + std::to_string(k++));
    const auto r = run_bounded(eval_scores(f.root, maps, out));
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_EQ(ap_of(out / "report.json"), ap) << maps.filename() << ": " << r.out;
  }
}

// eval's resume: every mask replaced → the new AP, not "resuming after 4 of 4 frames" with the old one.
TEST(RobustnessCli, EvalRerunAfterTheMasksChangedIsRecomputed) {
  test::TempDir tmp;
  const Folder f = make_folder(tmp, 1);
  ASSERT_EQ(run_bounded(eval_scores(f.root, f.raw, tmp / "r")).exit_code, 0);
  const double before = ap_of(tmp / "r" / "report.json");
  for (int i = 0; i < 4; ++i) {  // every mask replaced by the next frame's
    const fs::path m = f.root / "masks" / ("f" + std::to_string(i) + ".png");
    fs::copy_file(m, tmp / ("m" + std::to_string(i) + ".png"));
  }
  for (int i = 0; i < 4; ++i)
    replace_later(tmp / ("m" + std::to_string((i + 1) % 4) + ".png"), f.root / "masks" / ("f" + std::to_string(i) + ".png"));
  const auto r = run_bounded(eval_scores(f.root, f.raw, tmp / "r"));
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, Not(HasSubstr("resuming after 4 of 4")));
  EXPECT_NE(ap_of(tmp / "r" / "report.json"), before);
  // The same maps, evaluated from scratch elsewhere: the same number.
  ASSERT_EQ(run_bounded(eval_scores(f.root, f.raw, tmp / "fresh")).exit_code, 0);
  EXPECT_EQ(ap_of(tmp / "r" / "report.json"), ap_of(tmp / "fresh" / "report.json"));
}

// 0 / 255 masks with the folder dataset's default map: no positive pixel, an error that names the mask map that
// fits; with it, the AP of the 0 / 1 masks.
TEST(RobustnessCli, EvalWithoutPositivesSaysSoAndSuggestsTheMaskMap) {
  test::TempDir tmp;
  const Folder f = make_folder(tmp, 255);
  auto r = run_bounded(eval_scores(f.root, f.raw, tmp / "r"));
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("no positive (anomaly) pixel"));
  EXPECT_THAT(r.out, HasSubstr("--mask-map 0:0,255:1"));
  auto args = eval_scores(f.root, f.raw, tmp / "r");
  args.insert(args.end(), {"--mask-map", "0:0,255:1"});
  r = run_bounded(args);
  EXPECT_EQ(r.exit_code, 0) << r.out;
  test::TempDir t01;
  const Folder g = make_folder(t01, 1);
  ASSERT_EQ(run_bounded(eval_scores(g.root, g.raw, t01 / "r")).exit_code, 0);
  EXPECT_EQ(ap_of(tmp / "r" / "report.json"), ap_of(t01 / "r" / "report.json"));
}

// One vocabulary: -m / -i / -o and --out on detect (--output still works), labels/ or masks/ for both folder
// datasets, a close match suggested for a typo.
TEST(RobustnessCli, OneOptionVocabularyWithSuggestions) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  image(tmp / "x.png", 40, 30, 1);
  auto r = run_bounded({"detect", "-m", model, "-i", (tmp / "x.png").string(), "-o", (tmp / "a").string()});
  EXPECT_EQ(r.exit_code, 0) << r.out;
  r = run_bounded({"detect", "--model", model, "--input", (tmp / "x.png").string(), "--out", (tmp / "b").string()});
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_TRUE(fs::exists(tmp / "b" / "x.anomaly.npy"));
  r = run_bounded({"detect", "--model", model, "--input", (tmp / "x.png").string(), "--outptu", "c"});
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("unknown option '--outptu'; did you mean '--out"));
  r = run_bounded({"verify", "-m", model});
  EXPECT_EQ(r.exit_code, 0) << r.out;
  // eval's folder dataset with labels/ (fit's name) instead of masks/.
  const Folder f = make_folder(tmp, 1);
  fs::rename(f.root / "masks", f.root / "labels");
  r = run_bounded(eval_scores(f.root, f.raw, tmp / "e"));
  EXPECT_EQ(r.exit_code, 0) << r.out;
}

}  // namespace
}  // namespace pixood
