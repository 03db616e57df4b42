// `pixood bench --accuracy --dataset`: the per-precision fidelity table on a fitted small model over a synthetic
// LaF-layout anomaly split (reference: the same model in fp32 on the same backend). Bound (docs/int8.md): int8 and
// bf16 AP within 0.5 points of fp32 and mean |Δ anomaly| ≤ 0.01 on the road protocol.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

// A small world and a model fitted on it, made once for the suite (the fit is the slow part).
struct FittedWorld {
  test::TempDir tmp;
  std::string world, model;
  FittedWorld() {
    world = (tmp / "world").string();
    const std::string bb = (tmp / "bb.safetensors").string();
    model = (tmp / "m.pixood").string();
    auto ok = [](const test::CliResult& r) { ASSERT_EQ(r.exit_code, 0) << r.out; };
    ok(test::run_cli({"synth", "--out", world, "--kind", "city", "--frames", "10", "--val-frames", "0", "--anomalies",
                      "--anomaly-frames", "4", "--width", "256", "--height", "128", "--seed", "7"}));
    ok(test::run_cli({"random-backbone", "--arch", "dinov2_vits14", "--embed-dim", "96", "--heads", "2", "--depth",
                      "2", "--mlp", "384", "--layer-scale", "0.1", "--pos-scale", "0.1", "--seed", "1", "--out", bb}));
    ok(test::run_cli({"fit", "--backbone", bb, "--dataset", "cityscapes", "--root", world, "--size", "224",
                      "--epochs", "6", "--lr", "1e-3", "--prototypes", "20", "--knn-epochs", "5",
                      "--drop-empty-classes", "--seed", "42", "--threads", "2", "--out", model}));
  }
};

const FittedWorld& fitted() {
  static const FittedWorld w;
  return w;
}

TEST(FidelityCli, Int8AndBf16WithinBoundOfFp32) {
  const FittedWorld& w = fitted();
  const auto json_path = w.tmp / "fidelity.json";
  const auto r = test::run_cli({"bench", "--model", w.model, "--iters", "1", "--warmup", "0", "--energy", "none",
                                "--threads", "2", "--accuracy", "--dataset", "laf", "--root", w.world + "/anomalies",
                                "--protocol", "road", "--json", json_path.string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("fidelity vs fp32: laf (test), protocol road, 4 frame(s)"));
  std::ifstream f(json_path);
  const nlohmann::json j = nlohmann::json::parse(f)["fidelity"];
  ASSERT_EQ(j["precisions"].size(), 3u) << j.dump(1);  // fp32, bf16, int8 (the cpu backend's precisions)
  const auto& fp32 = j["precisions"][0];
  EXPECT_EQ(fp32["precision"], "fp32");
  EXPECT_GT(fp32["ap"].get<double>(), 0.0);
  for (size_t i = 1; i < 3; ++i) {
    const auto& p = j["precisions"][i];
    SCOPED_TRACE(p.dump());
    EXPECT_LE(std::abs(p["ap_delta_points"].get<double>()), 0.5);
    EXPECT_LE(p["mean_abs_anomaly"].get<double>(), 0.01);
    EXPECT_GT(p["max_abs_anomaly"].get<double>(), 0.0);  // a reduced precision does move the maps
    EXPECT_TRUE(p["within_bound"].get<bool>());
  }
  EXPECT_EQ(j["precisions"][2]["precision"], "int8");
}

TEST(FidelityCli, DatasetOptionsNeedAccuracyAndRoot) {
  const FittedWorld& w = fitted();
  test::expect_error(test::run_cli({"bench", "--model", w.model, "--iters", "1", "--dataset", "laf", "--root",
                                    w.world + "/anomalies", "--energy", "none"}),
                     "--dataset and --root are the labelled split of --accuracy: add --accuracy");
  test::expect_error(test::run_cli({"bench", "--model", w.model, "--iters", "1", "--accuracy", "--dataset", "laf",
                                    "--energy", "none"}),
                     "--dataset and --root go together");
}

}  // namespace
}  // namespace pixood
