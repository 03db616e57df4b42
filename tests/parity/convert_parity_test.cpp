// A converted original PixOOD experiment against the original's own outputs (tests/fixtures/convert: model.pixood
// by scripts/convert_pixood_checkpoint.py from an experiment folder made by scripts/make_original_experiment.py,
// which also saved what the original code computes on fixed inputs under expected/).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "backend/backend.h"
#include "backend/scoring.h"
#include "io/npy.h"
#include "model/pixood_file.h"
#include "pixood/detector.h"
#include "stages/decoder.h"
#include "support/backends.h"
#include "support/test_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;

std::string model_path() { return test::fixture("convert/model.pixood").string(); }

const nlohmann::json& expected() {
  static const nlohmann::json j = [] {
    std::ifstream f(test::fixture("convert/expected/expected.json"));
    return nlohmann::json::parse(f);
  }();
  return j;
}

const PixoodFile& model() {
  static const PixoodFile m = read_model(model_path());
  return m;
}

// An array the generator saved, checked against the dtype and shape expected.json records for it.
Tensor load(const std::string& name, DType dtype) {
  Tensor t = read_npy(test::fixture("convert/expected/" + name).string());
  EXPECT_EQ(t.dtype(), dtype) << name;
  const auto& meta = expected().at("files").at(name);
  EXPECT_EQ(t.shape(), meta.at("shape").get<Shape>()) << name;
  return t;
}

template <class T>
std::vector<T> values(const Tensor& t) {
  const T* p = t.data_as<T>();
  return std::vector<T>(p, p + t.numel());
}

TEST(ConvertParity, StructureMatchesTheExperiment) {
  // Reference: the experiment's configuration as the generator wrote it (expected.json); everything exact.
  const PixoodFile& m = model();
  const auto& ex = expected();
  EXPECT_EQ(m.backbone.taps, ex.at("taps").get<std::vector<int>>());
  EXPECT_EQ(m.label, ex.at("label").get<int>());
  EXPECT_EQ(m.rounding, Rounding::Original);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(m.mean[k], ex.at("mean")[k].get<float>());
    EXPECT_EQ(m.std[k], ex.at("std")[k].get<float>());
  }
  EXPECT_EQ(m.classes, ex.at("classes").get<std::vector<std::string>>());
  EXPECT_EQ(m.eval_classes, ex.at("eval_classes").get<std::vector<int>>());
  const auto& dec = ex.at("decoder");
  ASSERT_EQ(m.decoder.size(), dec.size());
  for (size_t i = 0; i < dec.size(); ++i) {
    EXPECT_EQ(m.decoder[i].weight.shape(), dec[i].at("weight").get<Shape>()) << "layer " << i;
    EXPECT_EQ(m.decoder[i].gelu, dec[i].at("activation") == "gelu") << "layer " << i;
    EXPECT_EQ(m.decoder[i].bias.shape(), Shape{m.decoder[i].weight.dim(0)}) << "layer " << i;
  }
  const int64_t D = ex.at("backbone_sizes").at("D").get<int64_t>();
  const auto counts = ex.at("prototype_counts").get<std::vector<int64_t>>();
  ASSERT_EQ(m.prototypes.size(), counts.size());
  for (size_t c = 0; c < counts.size(); ++c) EXPECT_EQ(m.prototypes[c].shape(), (Shape{counts[c], D})) << "class " << c;
  EXPECT_EQ(m.eval_scale_factor, 1);
  EXPECT_EQ(m.sim_slope, 0.5);
  // The backbone is referenced by a path relative to the model, and it is the fixture backbone.
  EXPECT_TRUE(m.backbone.embedded.empty());
  EXPECT_TRUE(fs::path(m.backbone.path).is_relative()) << m.backbone.path;
  EXPECT_TRUE(fs::equivalent(resolve_backbone_path(model_path(), m),
                             test::fixture("backbones/dinov2/" + ex.at("backbone").get<std::string>())));
  // The LUT covers the original's calibration grid [-M - 5, M + 5] x [0, 1], M the largest training logit.
  const double M = ex.at("max_logit").get<double>();
  EXPECT_EQ(m.np.lut.logit_min, -M - 5);
  EXPECT_EQ(m.np.lut.logit_max, M + 5);
  EXPECT_EQ(m.np.lut.sim_min, 0.0);
  EXPECT_EQ(m.np.lut.sim_max, 1.0);
  EXPECT_EQ(m.np.lut.n_logit, 200);
  EXPECT_EQ(m.np.lut.n_sim, 200);
  EXPECT_EQ(m.provenance.at("max_logit").get<double>(), M);
  // Compact tables: a real reduction of the original's ~grid_n^2 breakpoints, under a stated bound.
  EXPECT_GT(m.table_max_error, 0.0);
  const auto full = ex.at("full_table_points").get<std::vector<int64_t>>();
  for (size_t c = 0; c < m.np.tables.size(); ++c) {
    EXPECT_LT(static_cast<int64_t>(m.np.tables[c].x.size()), full[c]) << "class " << c;
    std::printf("class %zu: %zu of %lld table points kept (table_max_error %g)\n", c, m.np.tables[c].x.size(),
                static_cast<long long>(full[c]), m.table_max_error);
  }
}

struct ScoreSet {
  std::vector<float> logits, sims, orig32;
  std::vector<double> orig;
  int64_t rows = 0;
};

ScoreSet score_set(const std::string& tag) {
  ScoreSet s;
  s.logits = values<float>(load("np_" + tag + "_logits.npy", DType::F32));
  s.sims = values<float>(load("np_" + tag + "_sims.npy", DType::F32));
  s.orig = values<double>(load("np_" + tag + "_scores.npy", DType::F64));
  s.orig32 = values<float>(load("np_" + tag + "_scores_f32.npy", DType::F32));
  s.rows = static_cast<int64_t>(s.orig.size()) / static_cast<int64_t>(model().classes.size());
  return s;
}

TEST(ConvertParity, BaselineScoresMatchOriginal) {
  // Reference: the original's eval_neyman_pearson_task (SciPy densities, interp1d on the full table) in float64.
  // Tolerance: the model's table_max_error (the compaction bound) + 1e-9; against its float32 output another 6e-8
  // (float32 rounding of a value <= 1).
  const PixoodFile& m = model();
  const NpScorer scorer(m.np);
  for (const char* tag : {"clouds", "wide"}) {
    const ScoreSet s = score_set(tag);
    std::vector<double> fast(s.orig.size()), ref(s.orig.size());
    scorer.score_baseline(s.logits.data(), s.sims.data(), s.rows, fast.data());
    score_baseline_reference(m.np, s.logits.data(), s.sims.data(), s.rows, ref.data());
    double worst = 0, worst_ref = 0, worst32 = 0;
    int64_t inner = 0;
    for (size_t i = 0; i < s.orig.size(); ++i) {
      worst = std::max(worst, std::abs(fast[i] - s.orig[i]));
      worst_ref = std::max(worst_ref, std::abs(ref[i] - s.orig[i]));
      worst32 = std::max(worst32, std::abs(fast[i] - static_cast<double>(s.orig32[i])));
      inner += s.orig[i] > 0.01 && s.orig[i] < 0.99;
    }
    std::printf("[%s] baseline: max |pixood - original| %.3e (fast), %.3e (reference), %.3e vs its float32 output; "
                "%lld of %zu scores inside (0.01, 0.99)\n",
                tag, worst, worst_ref, worst32, static_cast<long long>(inner), s.orig.size());
    EXPECT_LE(worst, m.table_max_error + 1e-9) << tag;
    EXPECT_LE(worst_ref, m.table_max_error + 1e-9) << tag;
    EXPECT_LE(worst32, m.table_max_error + 1e-9 + 6e-8) << tag;
    // The points exercise the tables, not only their saturated ends.
    EXPECT_GE(inner * 10, static_cast<int64_t>(s.orig.size())) << tag;
  }
}

TEST(ConvertParity, ExactScoresMatchOriginal) {
  // Reference: the original's float64 scores. Tolerance: table_max_error + 1e-9 + 1e-5 (float32 log-space
  // densities and interpolation of the exact variant).
  const PixoodFile& m = model();
  const NpScorer scorer(m.np);
  for (const char* tag : {"clouds", "wide"}) {
    const ScoreSet s = score_set(tag);
    std::vector<float> got(s.orig.size());
    scorer.score(Scoring::Exact, s.logits.data(), s.sims.data(), s.rows, got.data());
    double worst = 0;
    for (size_t i = 0; i < s.orig.size(); ++i) worst = std::max(worst, std::abs(got[i] - s.orig[i]));
    std::printf("[%s] exact: max |pixood - original| %.3e\n", tag, worst);
    EXPECT_LE(worst, m.table_max_error + 1e-9 + 1e-5) << tag;
  }
}

TEST(ConvertParity, LutNodesMatchOriginal) {
  // Reference: the original's score (SciPy densities, interp1d on the full table, float64) at sampled nodes of the
  // 200 x 200 grid, computed by the generator on its own grid. Tolerance: float32 rounding (half an ulp).
  const PixoodFile& m = model();
  const auto nodes = values<uint16_t>(load("lut_nodes.npy", DType::U16));
  const auto want = values<double>(load("lut_values.npy", DType::F64));
  const LutGrid& g = m.np.lut;
  ASSERT_EQ(nodes.size(), 3 * want.size());
  int64_t exact = 0, inner = 0;
  double worst = 0;
  for (size_t k = 0; k < want.size(); ++k) {
    const size_t c = nodes[3 * k], i = nodes[3 * k + 1], j = nodes[3 * k + 2];
    ASSERT_LT(c, m.classes.size());
    const float got = g.values[(c * g.n_sim + i) * g.n_logit + j];
    const float w = static_cast<float>(want[k]);
    const double half_ulp = 0.5 * (std::nextafter(std::abs(w), 2.0f) - std::abs(w));
    worst = std::max(worst, std::abs(got - want[k]));
    exact += got == w;
    inner += want[k] > 0.01 && want[k] < 0.99;
    EXPECT_LE(std::abs(got - want[k]), half_ulp + 1e-12) << "class " << c << " node (" << i << ", " << j << ")";
  }
  std::printf("LUT: %zu nodes, %lld bit-equal to float32(original), max |diff| %.3e; %lld inside (0.01, 0.99)\n",
              want.size(), static_cast<long long>(exact), worst, static_cast<long long>(inner));
  EXPECT_GE(inner * 20, static_cast<int64_t>(want.size()));
}

TEST(ConvertParity, LutAgreesWithTheCompactTables) {
  // Reference: pixood's build_lut on the model's own (compact) tables and LUT range. Tolerance: table_max_error
  // (the stored LUT was built from the full tables) + 6e-8 (float32 rounding).
  const PixoodFile& m = model();
  const LutGrid rebuilt = build_lut(m.np, m.np.lut.logit_min, m.np.lut.logit_max, m.np.lut.n_logit);
  ASSERT_EQ(rebuilt.values.size(), m.np.lut.values.size());
  double worst = 0;
  for (size_t k = 0; k < rebuilt.values.size(); ++k)
    worst = std::max(worst, static_cast<double>(std::abs(rebuilt.values[k] - m.np.lut.values[k])));
  std::printf("LUT from the compact tables vs stored: max |diff| %.3e\n", worst);
  EXPECT_LE(worst, m.table_max_error + 6e-8);
}

TEST(ConvertParity, PrototypeDistancesMatchOriginal) {
  // Reference: the original's knn_dist_min (torch.cdist in float32) and the same distances in float64.
  // Tolerance: 1e-4 relative, through every registered backend's fp32 min_sq_distance.
  const PixoodFile& m = model();
  const Tensor feats = load("proto_features.npy", DType::F32);
  const auto want = values<float>(load("proto_dists.npy", DType::F32));
  const auto want64 = values<double>(load("proto_dists_f64.npy", DType::F64));
  const int64_t N = feats.dim(0), D = feats.dim(1), C = static_cast<int64_t>(m.classes.size());
  for (const test::BackendCase& bc : test::backend_cases(true, true)) {
    const std::string name = test::backend_case_name(bc);
    auto be = get_backend(bc.kind);
    auto ctx = be->create_context();
    auto prepared = be->prepare_prototypes(m.prototypes, Precision::FP32);
    test::DeviceArray df(*be, values<float>(feats)), dsq(*be, static_cast<size_t>(N * C));
    be->min_sq_distance(*ctx, *prepared, {.e = df.get(), .rows = N, .e_stride = D, .out = dsq.get()});
    const std::vector<float> sq = dsq.host();
    double worst = 0, worst64 = 0;
    for (size_t i = 0; i < sq.size(); ++i) {
      const double d = std::sqrt(static_cast<double>(sq[i]));
      worst = std::max(worst, std::abs(d - want[i]) / want[i]);
      worst64 = std::max(worst64, std::abs(d - want64[i]) / want64[i]);
    }
    std::printf("[%s] prototype distances: max rel. error %.3e vs the original (float32), %.3e vs float64\n",
                name.c_str(), worst, worst64);
    EXPECT_LE(worst, 1e-4) << name;
    EXPECT_LE(worst64, 1e-4) << name;
  }
}

TEST(ConvertParity, DecoderMatchesOriginal) {
  // Reference: the original's decoder (Conv2d 1x1, GELU, Conv2d 1x1, torch float32) on fixed tap features.
  // Tolerance: max abs error <= 1e-5 x the reference's max |logit| (float32 accumulation over L*D = 128 inputs).
  const PixoodFile& m = model();
  const Tensor feats = load("decoder_features.npy", DType::F32);
  const auto want = values<float>(load("decoder_logits.npy", DType::F32));
  for (const test::BackendCase& bc : test::backend_cases(true, true)) {
    const std::string name = test::backend_case_name(bc);
    auto be = get_backend(bc.kind);
    auto ctx = be->create_context();
    const PreparedDecoder dm = prepare_decoder(*be, m.decoder, feats.dim(1), Precision::FP32);
    DecoderPlan plan = plan_decoder(*be, dm, feats.dim(0));
    test::DeviceArray df(*be, values<float>(feats)), dout(*be, want.size());
    decoder_forward(*be, *ctx, dm, plan, df.get(), dout.get());
    const std::vector<float> got = dout.host();
    const test::Diff d = test::compare(got, want);
    std::printf("[%s] decoder: max |pixood - original| %.3e (max |logit| %.3f)\n", name.c_str(), d.max_abs,
                d.ref_max_abs);
    EXPECT_LE(d.max_abs, 1e-5 * d.ref_max_abs) << name;
  }
}

Image e2e_image(size_t k) {
  const auto& c = expected().at("e2e")[k];
  const auto px = values<uint8_t>(load(fmt::format("e2e_{}_image.npy", k), DType::U8));
  Image img;
  img.width = c.at("width");
  img.height = c.at("height");
  img.planes.resize(px.size());
  for (size_t i = 0; i < px.size(); ++i) img.planes[i] = static_cast<float>(px[i]) / 255.0f;  // ToTensor
  return img;
}

// Max |anomaly - the original's| of one scoring variant over the e2e images; checks sizes, grids, contrast.
double e2e_error(const std::string& model_file, const std::string& scoring, const std::string& what) {
  DetectorOptions opt;
  opt.scoring = parse_scoring(scoring);
  Detector det = Detector::open(model_file, opt);
  EXPECT_EQ(det.session().label(), model().label);
  EXPECT_EQ(det.info().taps, model().backbone.taps);
  EXPECT_EQ(det.classes(), model().eval_classes);
  double worst = 0;
  const auto& cases = expected().at("e2e");
  for (size_t k = 0; k < cases.size(); ++k) {
    const Image img = e2e_image(k);
    const auto want = values<float>(load(fmt::format("e2e_{}_anomaly.npy", k), DType::F32));
    const Detection d = det.detect(img);
    EXPECT_EQ(d.width, img.width);
    EXPECT_EQ(d.height, img.height);
    EXPECT_EQ(d.grid_h, cases[k].at("grid")[0].get<int>());
    EXPECT_EQ(d.grid_w, cases[k].at("grid")[1].get<int>());
    if (d.anomaly.size() != want.size()) {
      ADD_FAILURE() << what << " image " << k << ": " << d.anomaly.size() << " values, expected " << want.size();
      continue;
    }
    const test::Diff diff = test::compare(d.anomaly, want);
    const auto [lo, hi] = std::minmax_element(want.begin(), want.end());
    std::printf("[%s, %s] image %zu (%dx%d): max |anomaly - original| %.3e (original's range [%.3f, %.3f])\n",
                what.c_str(), scoring.c_str(), k, img.width, img.height, diff.max_abs, *lo, *hi);
    EXPECT_GT(*hi - *lo, 0.05f) << "image " << k << ": the reference anomaly map should not be flat";
    worst = std::max(worst, diff.max_abs);
  }
  return worst;
}

TEST(ConvertParity, DetectorMatchesOriginalEndToEnd) {
  // Reference: the original's PixOOD.evaluate (test transform, torch-hub DINOv2 taps, decoder, prototypes, N-P
  // scores, bilinear upsampling, 1 - max over eval_labels [0, 1]) on two images whose longest side gives the
  // model's label, so both sides resize alike (80x120 is resized to 70x112, 112x84 is not). Tolerance, baseline
  // scoring: table_max_error + 1e-4 (float32 backbone / decoder / distance differences move the (logit, sim)
  // points; the measured total stays within the table bound); lut: 5e-3 (bilinear interpolation between the
  // 200 x 200 nodes; measured 1.3e-3).
  const double tol = model().table_max_error + 1e-4;
  EXPECT_LE(e2e_error(model_path(), "baseline", "torch-hub layout"), tol);
  EXPECT_LE(e2e_error(model_path(), "exact", "torch-hub layout"), tol + 1e-5);
  EXPECT_LE(e2e_error(model_path(), "lut", "torch-hub layout"), 5e-3);
}

TEST(ConvertParity, HuggingFaceCheckpointGivesTheOriginalsMaps) {
  // The converted model names the position-embedding resampling of the torch-hub code the original ran
  // (scale_offset), so the same weights in the Hugging Face layout (whose own reference resamples by size) give
  // the original's maps too. Reference and tolerance as DetectorMatchesOriginalEndToEnd (baseline).
  EXPECT_EQ(model().backbone.pos_interp, "scale_offset");
  test::TempDir tmp;
  PixoodFile m = model();
  m.backbone.path = fs::absolute(test::fixture("backbones/dinov2/model.safetensors")).string();
  const std::string path = (tmp / "hf.pixood").string();
  write_model(path, m);
  EXPECT_LE(e2e_error(path, "baseline", "huggingface layout"), model().table_max_error + 1e-4);
}

}  // namespace
}  // namespace pixood
