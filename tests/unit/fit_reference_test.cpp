// The fit's objectives against PyTorch autograd (tests/fixtures/fit/reference.json): the prototype objectives as
// the original writes them, and the decoder loss through F.interpolate and nn.CrossEntropyLoss(ignore_index=255).
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "fit/decoder_fit.h"
#include "fit/prototype_fit.h"
#include "support/test_support.h"

namespace pixood {
namespace {

nlohmann::json reference() {
  std::ifstream f(test::fixture("fit/reference.json"));
  return nlohmann::json::parse(f);
}

std::vector<double> vec(const nlohmann::json& j) { return j.get<std::vector<double>>(); }

void expect_close(const std::vector<double>& a, const std::vector<double>& b, double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], tol * std::max(1.0, std::abs(b[i]))) << "entry " << i;
}

TEST(FitReference, PrototypeObjectivesMatchTorch) {
  const nlohmann::json ref = reference();
  for (const auto& c : ref["cluster"]) {
    const KnnType type = parse_knn_type(c["type"].get<std::string>());
    const int64_t n = c["n"], dim = c["dim"], K = c["k"];
    const std::vector<double> x = vec(c["x"]), mu = vec(c["mu"]), theta = vec(c["theta"]);
    std::vector<uint8_t> valid;
    for (int v : c["valid"]) valid.push_back(static_cast<uint8_t>(v));
    std::vector<double> gmu(mu.size(), 0.0), gth(theta.size(), 0.0);
    const double loss = cluster_class_loss<double>(type, x.data(), n, dim, mu.data(), theta.data(), valid.data(), K,
                                                   c["temperature"].get<double>(), gmu.data(), gth.data(), nullptr);
    EXPECT_NEAR(loss, c["loss"].get<double>(), 1e-10 * std::max(1.0, std::abs(loss))) << c["type"];
    expect_close(gmu, vec(c["grad_mu"]), 1e-9);
    expect_close(gth, vec(c["grad_theta"]), 1e-9);
  }
}

TEST(FitReference, DecoderLossMatchesTorch) {
  const nlohmann::json d = reference()["decoder"];
  const int64_t in = d["in"], hidden = d["hidden"], C = d["classes"];
  Mlp<double> net({{in, hidden, true}, {hidden, C, false}});
  net.weight = {vec(d["w1"]), vec(d["w2"])};
  net.bias = {vec(d["b1"]), vec(d["b2"])};
  std::vector<std::vector<double>> feats;
  std::vector<std::vector<uint8_t>> labels;
  for (const auto& f : d["frames"]) {
    feats.push_back(vec(f["features"]));
    labels.push_back(f["labels"].get<std::vector<uint8_t>>());
  }
  std::vector<SegFrame<double>> frames;
  for (size_t i = 0; i < feats.size(); ++i) {
    const auto& f = d["frames"][i];
    frames.push_back({feats[i].data(), f["grid"][0], f["grid"][1], labels[i].data(), f["size"][0], f["size"][1]});
  }
  MlpWorkspace<double> ws;
  const CrossEntropySum s = mlp_batch_loss<double>(net, frames, ws, true);
  // The interpolation weights are float32 (as PyTorch computes them for float32 tensors; its float64 path uses
  // float64 weights): ~1e-8 apart.
  EXPECT_NEAR(s.loss, d["loss"].get<double>(), 1e-7);
  expect_close(ws.grad_w[0], vec(d["grad_w1"]), 1e-7);
  expect_close(ws.grad_b[0], vec(d["grad_b1"]), 1e-7);
  expect_close(ws.grad_w[1], vec(d["grad_w2"]), 1e-7);
  expect_close(ws.grad_b[1], vec(d["grad_b2"]), 1e-7);
}

}  // namespace
}  // namespace pixood
