// `pixood bench` end to end on a tiny random model: the JSON keys and their order relations, the baseline and
// its Table 3 layout, a given image, energy from a stand-in tegrastats, --help and bad options.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "bench/flops.h"
#include "model/arch.h"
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

const char* const kStages[] = {"decode", "preprocess", "backbone", "decoder", "prototypes", "scoring", "upsample"};
const char* const kKeys[] = {"mean_ms", "p50_ms", "p90_ms", "p99_ms", "max_ms", "fps"};

void expect_stats(const json& s, const std::string& what, int count) {
  SCOPED_TRACE(what);
  for (const char* k : kKeys) ASSERT_TRUE(s.contains(k)) << k;
  EXPECT_EQ(s["count"].get<int>(), count);
  const double mn = s["min_ms"], p50 = s["p50_ms"], p90 = s["p90_ms"], p99 = s["p99_ms"], mx = s["max_ms"], mean = s["mean_ms"];
  EXPECT_GE(mn, 0.0);
  EXPECT_LE(mn, p50);
  EXPECT_LE(p50, p90);
  EXPECT_LE(p90, p99);
  EXPECT_LE(p99, mx);
  EXPECT_GE(mean, mn);
  EXPECT_LE(mean, mx);
  if (mean > 0) {
    EXPECT_NEAR(s["fps"].get<double>(), 1000.0 / mean, 1e-9 * s["fps"].get<double>());
  }
}

TEST(BenchCli, JsonKeysAndOrderedPercentiles) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const auto out = tmp / "bench.json";
  const auto r = test::run_cli({"bench", "--model", model, "--iters", "5", "--warmup", "1", "--energy", "none", "--json",
                                out.string(), "--threads", "2"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("end to end"));
  EXPECT_THAT(r.out, HasSubstr("whole frame"));
  EXPECT_THAT(r.out, HasSubstr("energy: not available (energy measurement switched off (--energy none))"));
  const json j = read_json(out);
  for (const char* s : kStages) {
    ASSERT_TRUE(j["stages"].contains(s)) << s;
    expect_stats(j["stages"][s], s, 5);
  }
  expect_stats(j["end_to_end"], "end_to_end", 5);
  expect_stats(j["end_to_end_whole_frame"], "end_to_end_whole_frame", 5);
  // The paper's figure excludes decode and preprocess, so the whole frame takes longer.
  EXPECT_GT(j["end_to_end_whole_frame"]["mean_ms"].get<double>(), j["end_to_end"]["mean_ms"].get<double>());
  double stages = 0;
  for (const char* s : {"backbone", "decoder", "prototypes", "scoring", "upsample"}) stages += j["stages"][s]["mean_ms"].get<double>();
  EXPECT_NEAR(j["end_to_end"]["mean_ms"].get<double>(), stages, 0.02 * stages + 0.05);

  EXPECT_FALSE(j["machine"]["cpu_model"].get<std::string>().empty());
  EXPECT_GE(j["machine"]["physical_cores"].get<int>(), 1);
  EXPECT_TRUE(j["machine"]["isa"].is_array());
  const json& st = j["settings"];
  EXPECT_EQ(st["iters"], 5);
  EXPECT_EQ(st["warmup"], 1);
  EXPECT_EQ(st["threads"], 2);
  EXPECT_EQ(st["precision"], "fp32");
  EXPECT_EQ(st["scoring"], "lut");
  EXPECT_EQ(st["image_width"], 2048);  // the generated frame
  EXPECT_EQ(st["image_height"], 1024);
  EXPECT_EQ(st["input_width"], 128);   // label 128, DINOv3 patch 16: 128×64
  EXPECT_EQ(st["input_height"], 64);
  EXPECT_EQ(st["label"], 128);
  EXPECT_EQ(j["energy"]["available"], false);
  EXPECT_THAT(j["energy"]["reason"].get<std::string>(), HasSubstr("--energy none"));
  EXPECT_FALSE(j.contains("baseline"));

  ArchConfig a = find_arch("dinov3_vits16");
  a.depth = 2;
  EXPECT_NEAR(j["flops"]["backbone_gflop"].get<double>(), bench::backbone_flops(a, 4, 8) * 1e-9, 1e-12);
  EXPECT_NEAR(j["stages"]["backbone"]["gflop"].get<double>(), j["flops"]["backbone_gflop"].get<double>(), 1e-12);
  EXPECT_NEAR(j["flops"]["prototypes_gflop"].get<double>(), 2.0 * 32 * 24 * 384 * 1e-9, 1e-12);
  EXPECT_FALSE(j["stages"]["scoring"].contains("gflop"));
  EXPECT_GT(j["memory"]["peak_rss_mb"].get<double>(), 10.0);
}

TEST(BenchCli, BaselineInTheSameRunWithTable3Layout) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const auto out = tmp / "bench.json";
  const auto r = test::run_cli({"bench", "--model", model, "--iters", "3", "--warmup", "0", "--baseline",
                                "--baseline-iters", "2", "--energy", "none", "--json", out.string(), "--classes", "all"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("Table 3 layout"));
  EXPECT_THAT(r.out, HasSubstr("| Baseline ms / FPS | pixood ms / FPS | Baseline J | pixood J |"));
  EXPECT_THAT(r.out, HasSubstr("| n/a | n/a |"));
  EXPECT_THAT(r.out, HasSubstr("speed-up:"));
  const json j = read_json(out);
  ASSERT_TRUE(j.contains("baseline"));
  for (const char* s : kStages) expect_stats(j["baseline"]["stages"][s], std::string("baseline ") + s, 2);
  expect_stats(j["baseline"]["end_to_end"], "baseline end_to_end", 2);
  expect_stats(j["baseline"]["end_to_end_whole_frame"], "baseline whole", 2);
  EXPECT_NEAR(j["speedup"]["end_to_end"].get<double>(),
              j["baseline"]["end_to_end"]["mean_ms"].get<double>() / j["end_to_end"]["mean_ms"].get<double>(), 1e-9);
  EXPECT_NEAR(j["speedup"]["end_to_end_p50"].get<double>(),
              j["baseline"]["end_to_end"]["p50_ms"].get<double>() / j["end_to_end"]["p50_ms"].get<double>(), 1e-9);
  EXPECT_EQ(j["settings"]["classes"], json::array({0, 1, 2}));
  EXPECT_EQ(j["settings"]["baseline_iters"], 2);
}

TEST(BenchCli, GivenImageAndBf16) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  std::vector<uint8_t> rgb(200 * 100 * 3);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 7 % 251);
  const std::string img = (tmp / "frame.png").string();
  write_png_rgb8(img, 200, 100, rgb);
  const auto out = tmp / "bench.json";
  const auto r = test::run_cli({"bench", "--model", model, "--image", img, "--iters", "2", "--warmup", "0",
                                "--precision", "bf16", "--scoring", "exact", "--size", "96", "--energy", "none",
                                "--json", out.string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const json j = read_json(out);
  EXPECT_EQ(j["settings"]["image_width"], 200);
  EXPECT_EQ(j["settings"]["image_height"], 100);
  EXPECT_EQ(j["settings"]["input_width"], 96);
  EXPECT_EQ(j["settings"]["input_height"], 48);
  EXPECT_EQ(j["settings"]["precision"], "bf16");
  EXPECT_EQ(j["settings"]["scoring"], "exact");
  EXPECT_THAT(j["settings"]["image"].get<std::string>(), HasSubstr("frame.png"));
}

// --accuracy: bf16 deviates from fp32 at the backbone, and fp32 against itself deviates nowhere (same backend,
// deterministic kernels), so the comparison is real in both directions.
TEST(BenchCli, AccuracyAgainstFp32) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const char* stages[] = {"features", "logits", "sims", "scores", "anomaly"};
  for (const std::string precision : {"bf16", "fp32"}) {
    SCOPED_TRACE(precision);
    const auto out = tmp / ("acc_" + precision + ".json");
    const auto r = test::run_cli({"bench", "--model", model, "--iters", "1", "--warmup", "0", "--precision", precision,
                                  "--size", "96", "--energy", "none", "--accuracy", "--json", out.string()});
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_THAT(r.out, HasSubstr("accuracy: " + precision + " vs fp32"));
    const json a = read_json(out)["accuracy_vs_fp32"];
    for (const char* s : stages) {
      ASSERT_TRUE(a.contains(s)) << s;
      EXPECT_GT(a[s]["max_ref"].get<double>(), 0.0) << s;
      EXPECT_GE(a[s]["max_abs"].get<double>(), a[s]["mean_abs"].get<double>()) << s;
    }
    const double agree = a["logits"]["argmax_agreement"].get<double>();
    EXPECT_GE(agree, 0.0);
    EXPECT_LE(agree, 1.0);
    if (precision == "fp32") {
      for (const char* s : stages) EXPECT_EQ(a[s]["max_abs"].get<double>(), 0.0) << s;
      EXPECT_EQ(agree, 1.0);
    } else {
      // bf16 keeps 8 mantissa bits: every stage moves (the test model's maps vary, so the move reaches the scores
      // and the anomaly map), but by far less than its scale.
      for (const char* s : stages) {
        EXPECT_GT(a[s]["max_abs"].get<double>(), 0.0) << s;
        EXPECT_LT(a[s]["mean_abs"].get<double>(), 0.1 * a[s]["max_ref"].get<double>()) << s;
      }
    }
  }
}

// A stand-in tegrastats on PATH (the CLI spawns `tegrastats --interval 100`): lines every 20 ms.
TEST(BenchCli, EnergyFromTegrastats) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  std::filesystem::create_directory(tmp / "bin");
  {
    std::ofstream f(tmp / "bin" / "tegrastats");
    f << "#!/bin/sh\n[ \"$1\" = --interval ] || exit 3\nwhile true; do\n"
      << "echo 'RAM 6117/30593MB VDD_GPU_SOC 32000mW/31000mW VDD_CPU_CV 3000mW/3000mW VIN_SYS_5V0 6000mW/6000mW'\n"
      << "sleep 0.02\ndone\n";
  }
  std::filesystem::permissions(tmp / "bin" / "tegrastats", std::filesystem::perms::owner_all);
  const char* old = std::getenv("PATH");
  const std::string saved = old ? old : "";
  setenv("PATH", ((tmp / "bin").string() + ":" + saved).c_str(), 1);
  const auto out = tmp / "bench.json";
  const auto r = test::run_cli({"bench", "--model", model, "--iters", "8", "--warmup", "0", "--energy", "tegrastats",
                                "--json", out.string()});
  setenv("PATH", saved.c_str(), 1);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("tegrastats VDD_GPU_SOC rail"));
  const json j = read_json(out);
  const json& e = j["energy"];
  ASSERT_EQ(e["available"], true) << e.dump();
  EXPECT_EQ(e["sensor"], "tegrastats");
  EXPECT_NEAR(e["mean_power_w"].get<double>(), 32.0, 1e-9);
  EXPECT_NEAR(e["total_mean_power_w"].get<double>(), 41.0, 1e-9);
  // The paper's energy per frame: mean power × per-frame (inference) time.
  EXPECT_NEAR(e["j_per_frame"].get<double>(), 32.0 * j["end_to_end"]["mean_ms"].get<double>() * 1e-3, 1e-9);
  EXPECT_NEAR(e["j_per_frame_whole_frame"].get<double>(),
              32.0 * j["end_to_end_whole_frame"]["mean_ms"].get<double>() * 1e-3, 1e-9);
  EXPECT_GE(e["samples"].get<int>(), 1);
}

TEST(BenchCli, Help) {
  const auto r = test::run_cli({"bench", "--help"});
  EXPECT_EQ(r.exit_code, 0) << r.out;
  for (const char* opt : {"--model", "--size", "--iters", "--warmup", "--precision", "--scoring", "--classes", "--threads",
                          "--image", "--json", "--baseline", "--tegrastats-log", "--energy"})
    EXPECT_THAT(r.out, HasSubstr(opt));
}

TEST(BenchCli, BadOptions) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  auto expect_error = [](const test::CliResult& r, const std::string& needle) {
    EXPECT_NE(r.exit_code, 0) << r.out;
    EXPECT_THAT(r.out, HasSubstr(needle));
  };
  expect_error(test::run_cli({"bench", "--model", model, "--iters", "0"}), "--iters: 0 is below 1");
  expect_error(test::run_cli({"bench", "--model", model, "--iters", "2", "--warmup", "-1"}), "--warmup: -1 is below 0");
  // Counts beyond the library's bounds (the CLI parses the number, the library bounds it; exit 1).
  expect_error(test::run_cli({"bench", "--model", model, "--iters", "10000000"}), "--iters: 10000000 is outside 1..1000000");
  expect_error(test::run_cli({"bench", "--model", model, "--sessions", "100000"}), "--sessions: 100000 is outside 1..64");
  expect_error(test::run_cli({"bench", "--model", model, "--image", (tmp / "missing.png").string()}),
               "--image '" + (tmp / "missing.png").string() + "' does not exist");
  expect_error(test::run_cli({"bench", "--model", (tmp / "none.pixood").string()}), "does not exist");
  {
    std::ofstream f(tmp / "bad.pixood");
    f << "not a model";
  }
  expect_error(test::run_cli({"bench", "--model", (tmp / "bad.pixood").string(), "--iters", "1"}), "bad.pixood");
  {
    std::ofstream f(tmp / "bad.png");
    f << "not an image";
  }
  expect_error(test::run_cli({"bench", "--model", model, "--image", (tmp / "bad.png").string(), "--iters", "1"}), "bad.png");
  expect_error(test::run_cli({"bench", "--model", model, "--energy", "joules"}), "--energy");
  expect_error(test::run_cli({"bench", "--model", model, "--tegrastats-log", (tmp / "t.log").string()}),
               "--tegrastats-log");
  expect_error(test::run_cli({"bench", "--model", model, "--classes", "9", "--iters", "1"}), "out of range");
  const auto r = test::run_cli({"bench", "--model", model, "--iters", "0"});
  EXPECT_EQ(r.exit_code, 2);  // a usage error: the option's parse refuses it
}

}  // namespace
}  // namespace pixood
