// `pixood bench --soak` and `--sessions` end to end on tiny random models (issue 14's soak, issue 9's shared weights).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;
using nlohmann::json;

json read_json(const std::filesystem::path& p) {
  std::ifstream f(p);
  return json::parse(f);
}

std::string small_frame(const test::TempDir& tmp) {
  std::vector<uint8_t> rgb(96 * 64 * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 7 % 251);
  const std::string img = (tmp / "frame.png").string();
  write_png_rgb8(img, 96, 64, rgb);
  return img;
}

std::string random_model(const test::TempDir& tmp, const std::string& name, const std::vector<std::string>& extra) {
  const std::string path = (tmp / name).string();
  std::vector<std::string> args = {"random-model", "--arch", "dinov2_vits14", "--depth", "2", "--embed-dim", "32",
                                   "--heads", "2", "--mlp", "64", "--size", "64", "--out", path};
  args.insert(args.end(), extra.begin(), extra.end());
  const test::CliResult r = test::run_cli(args);
  EXPECT_EQ(r.exit_code, 0) << r.out;
  return path;
}

// 1000 frames over three sizes through one Session: the resident memory after the warm-up does not grow by 1 MB
// (every plan is kept, nothing else accumulates). A leak of one small buffer per frame would exceed it.
TEST(SoakCli, ThousandFramesKeepMemoryFlat) {
  test::TempDir tmp;
  const std::string model = random_model(tmp, "tiny.pixood", {"--classes", "3", "--prototypes", "4"});
  const auto out = tmp / "soak.json";
  std::vector<std::string> env;
#if defined(__SANITIZE_ADDRESS__)
  // ASan's quarantines (up to 256 MB global, 1 MB per thread) keep freed blocks resident: without them the RSS
  // shows what pixood holds (measured: 1.47 MB growth with only the global one off, 0.19 MB with both).
  env.push_back("ASAN_OPTIONS=detect_leaks=1:quarantine_size_mb=0:thread_local_quarantine_size_kb=0");
#endif
  const auto r = test::run_cli({"bench", "--model", model, "--image", small_frame(tmp), "--soak", "1000",
                                "--soak-window", "250", "--warmup", "2", "--threads", "1", "--energy", "none",
                                "--json", out.string()},
                               env);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("soak: 1000 frames through one Session"));
  const json j = read_json(out)["soak"];
  EXPECT_EQ(j["frames"], 1000);
  EXPECT_EQ(j["warmup_frames"], 6);
  ASSERT_EQ(j["sizes"].size(), 3u);
  EXPECT_NE(j["sizes"][0], j["sizes"][1]);
  EXPECT_NE(j["sizes"][1], j["sizes"][2]);
  ASSERT_EQ(j["windows"].size(), 4u);
  for (const json& w : j["windows"]) {
    EXPECT_EQ(w["frames"], 250);
    EXPECT_LE(w["p50_ms"].get<double>(), w["p99_ms"].get<double>());
    // Process CPU time: positive (the frame did work). It is not compared with the wall time: the process has more
    // than one thread (OpenMP's pool spin-waits between frames on an idle machine), so its CPU time per frame can
    // exceed the frame's wall time; the timings themselves belong to docs/BENCHMARKS.md's soak, not to a test.
    EXPECT_GT(w["cpu_p50_ms"].get<double>(), 0.0);
    EXPECT_LE(w["cpu_p50_ms"].get<double>(), w["cpu_p99_ms"].get<double>());
  }
  EXPECT_GT(j["rss_after_warmup_mb"].get<double>(), 0.0);
  EXPECT_LT(j["rss_growth_mb"].get<double>(), 1.0) << r.out;
}

// N Sessions on one Model share its weights: an extra Session costs far less memory than the weights.
TEST(SoakCli, SessionsShareTheWeights) {
  test::TempDir tmp;
  // 19 classes × 2000 prototypes × D 32: about 5 MB of prototypes, much more than a Session's working memory.
  const std::string model = random_model(tmp, "wide.pixood", {"--classes", "19", "--prototypes", "2000"});
  const auto out = tmp / "sessions.json";
  const auto r = test::run_cli({"bench", "--model", model, "--image", small_frame(tmp), "--sessions", "2", "--iters",
                                "4", "--warmup", "1", "--threads", "1", "--energy", "none", "--json", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("2 Sessions on one Model"));
  const json s = read_json(out)["sessions"];
  EXPECT_EQ(s["sessions"], 2);
  EXPECT_EQ(s["threads_per_session"], 1);
  EXPECT_EQ(s["one_session_threads"], 2);
  EXPECT_EQ(s["one_session"]["count"], 4);
  EXPECT_EQ(s["per_frame"]["count"], 8);
  EXPECT_GT(s["all_sessions_fps"].get<double>(), 0.0);
  const double weights = s["weights_mb"], one = s["rss_mb"]["one_session"], two = s["rss_mb"]["all_sessions"];
  EXPECT_GT(weights, 4.0);
  EXPECT_LT(two - one, 0.5 * weights) << r.out;
}

TEST(SoakCli, BadOptions) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  test::expect_error(test::run_cli({"bench", "--model", model, "--soak", "10", "--baseline"}),
                     "--soak runs alone: leave out --baseline, --accuracy and --sessions");
  const auto r = test::run_cli({"bench", "--model", model, "--sessions", "0"});
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("--sessions"));
}

}  // namespace
}  // namespace pixood
