// The kernels around the GEMMs — patch embedding and token assembly, the eval-scale resampling, similarities, N–P
// scores, the upsample and the class map, preprocessing — of every registered backend against the ref backend.
// Tolerances: fp32 arithmetic in both (float sums vs double): 1e-5 × max |ref| unless stated.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "backend/backend.h"
#include "backend/resample.h"
#include "backend/upsample_tables.h"
#include "model/np_params.h"
#include "model/np_synthetic.h"
#include "model/random_weights.h"
#include "support/backends.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using test::BackendCase;
using test::DeviceArray;

class HeadKernels : public test::OnBackend<BackendCase> {
 protected:
  void SetUp() override {
    OnBackend::SetUp();
    if (IsSkipped()) return;
    be = get_backend(GetParam().kind);
    ctx = be->create_context();
  }
  std::shared_ptr<Backend> ref = get_backend(BackendKind::Ref);
  std::shared_ptr<Backend> be;
  std::unique_ptr<ExecContext> rctx = ref->create_context();
  std::unique_ptr<ExecContext> ctx;
};

void expect_close(const std::vector<float>& actual, const std::vector<float>& ref, double rel, const char* what) {
  const test::Diff d = test::compare(actual, ref);
  EXPECT_LE(d.max_abs, rel * d.ref_max_abs) << what << ": max abs err " << d.max_abs << " vs ref max " << d.ref_max_abs;
}

TEST_P(HeadKernels, PatchEmbedAndTokens) {
  // A 3×(2·7)×(3·7) input, patch 7: P = 6 patches of 147 values, D = 16, one cls and two registers.
  const int p = 7, H = 14, W = 21, D = 16;
  const PatchGrid g{2, 3};
  const int64_t P = g.patches(), prefix = 3;
  const auto input = normal_floats(3 * H * W, 1);
  const Tensor w = Tensor::from_f32({D, 3 * p * p}, normal_floats(static_cast<size_t>(D * 3 * p * p), 2, 0.1));
  const Tensor b = Tensor::from_f32({D}, normal_floats(D, 3));
  const auto cls = normal_floats(D, 4), pos_cls = normal_floats(D, 5), regs = normal_floats(2 * D, 6);
  const auto pos = normal_floats(static_cast<size_t>(P * D), 7);
  auto lr = ref->prepare_linear(w, b, Precision::FP32);
  auto lc = be->prepare_linear(w, b, Precision::FP32);
  std::vector<float> patches_r(static_cast<size_t>(P * 3 * p * p)), xr(static_cast<size_t>((prefix + P) * D));
  ref->patch_embed(*rctx, *lr, {.input = input.data(), .height = H, .width = W, .patch = p, .grid = g,
                                .patches = patches_r.data(), .tokens = xr.data() + prefix * D});
  ref->embed_tokens(*rctx, {.x = xr.data(), .dim = D, .cls = cls.data(), .pos_cls = pos_cls.data(),
                            .registers = regs.data(), .num_registers = 2, .pos_patch = pos.data(), .patches = P});
  DeviceArray di(*be, input), dp(*be, patches_r.size()), dx(*be, xr.size()), dcls(*be, cls), dpc(*be, pos_cls),
      dr(*be, regs), dpos(*be, pos);
  be->patch_embed(*ctx, *lc, {.input = di.get(), .height = H, .width = W, .patch = p, .grid = g, .patches = dp.get(),
                              .tokens = dx.get() + prefix * D});
  be->embed_tokens(*ctx, {.x = dx.get(), .dim = D, .cls = dcls.get(), .pos_cls = dpc.get(), .registers = dr.get(),
                          .num_registers = 2, .pos_patch = dpos.get(), .patches = P});
  EXPECT_EQ(dp.host(), patches_r);  // im2col is a copy
  expect_close(dx.host(), xr, 1e-5, "tokens");
  // Row 0 = cls + pos_cls; rows 1, 2 = the registers as given.
  for (int i = 0; i < D; ++i) {
    EXPECT_FLOAT_EQ(xr[static_cast<size_t>(i)], cls[static_cast<size_t>(i)] + pos_cls[static_cast<size_t>(i)]);
    EXPECT_EQ(xr[static_cast<size_t>(D + i)], regs[static_cast<size_t>(i)]);
  }
}

TEST_P(HeadKernels, ResampleRowsAndSimilarity) {
  const int gh = 3, gw = 4, C = 5, stride = 7;  // rows of 7 values, the first 5 used
  Resampler rr(ResampleMode::Bilinear, {C, gh, gw}, 2 * gh, 2 * gw, {2.0, 2.0});
  Resampler rc(ResampleMode::Bilinear, {C, gh, gw}, 2 * gh, 2 * gw, {2.0, 2.0});
  const auto in = normal_floats(static_cast<size_t>(gh * gw * stride), 9);
  const size_t Po = static_cast<size_t>(4 * gh * gw);
  std::vector<float> out_r(Po * C), planes(static_cast<size_t>(C) * (gh * gw + Po));
  ref->resample_rows(*rctx, rr, {.in = in.data(), .in_stride = stride, .channels = C, .out = out_r.data(),
                                 .planes = planes.data()});
  DeviceArray din(*be, in), dout(*be, out_r.size()), dplanes(*be, planes.size());
  be->resample_rows(*ctx, rc, {.in = din.get(), .in_stride = stride, .channels = C, .out = dout.get(),
                               .planes = dplanes.get()});
  expect_close(dout.host(), out_r, 1e-6, "resample_rows");

  std::vector<float> d2 = normal_floats(1000, 10, 30.0);
  for (float& v : d2) v = std::abs(v);
  std::vector<float> sr(d2.size());
  ref->similarity(*rctx, d2.data(), static_cast<int64_t>(d2.size()), 0.5f, sr.data());
  DeviceArray dd(*be, d2), ds(*be, d2.size());
  be->similarity(*ctx, dd.get(), static_cast<int64_t>(d2.size()), 0.5f, ds.get());
  expect_close(ds.host(), sr, 1e-6, "similarity");
}

TEST_P(HeadKernels, NpScoresInEveryVariant) {
  // A fitted synthetic N–P model; inputs across and beyond the calibration range. Tolerances (the fast variants'
  // own tests, tests/unit/scoring_test.cpp): baseline 1e-7 (float64 → float32), exact 1e-6, lut 1e-6 absolute.
  const NpTrainingData d = make_synthetic_np_training(3, 2000, 5);
  const NpParams m = fit_np_model(d.logits.data(), d.sims.data(), d.labels.data(), d.n, 3, 9, 300);
  auto sr_prep = ref->prepare_scorer(m);
  auto sc_prep = be->prepare_scorer(m);
  EXPECT_TRUE(sc_prep->has_lut);
  EXPECT_EQ(sc_prep->classes, 3);
  const int64_t P = 500;
  std::vector<float> l = normal_floats(static_cast<size_t>(P * 3), 11, 8.0), s = normal_floats(l.size(), 12, 0.4);
  for (float& v : s) v = 0.5f + v;
  for (Scoring v : all_scorings()) {
    std::vector<float> want(l.size());
    ref->np_score(*rctx, *sr_prep, {.variant = v, .logits = l.data(), .sims = s.data(), .patches = P,
                                    .scores = want.data()});
    DeviceArray dl(*be, l), dsim(*be, s), dout(*be, l.size());
    be->np_score(*ctx, *sc_prep, {.variant = v, .logits = dl.get(), .sims = dsim.get(), .patches = P,
                                  .scores = dout.get()});
    const test::Diff diff = test::compare(dout.host(), want);
    EXPECT_LE(diff.max_abs, v == Scoring::Baseline ? 1e-7 : 1e-6) << name(v);
  }
}

TEST_P(HeadKernels, UpsampleAndClassMap) {
  // The fused upsample (float, separable) vs the reference (double taps); scores in [0, 1]: 1e-6 absolute.
  const int gh = 5, gw = 11, C = 4, H = 77, W = 160;
  Rng rng(3);
  std::vector<float> scores(static_cast<size_t>(gh * gw * C));
  for (float& v : scores) v = static_cast<float>(rng.uniform());
  const std::vector<int> chosen = {3, 1};
  const UpsampleTables t = make_upsample_tables(gh, gw, H, W);
  const size_t pixels = static_cast<size_t>(H * W);
  std::vector<float> ar(pixels), pr(2 * pixels);
  ref->upsample_anomaly(*rctx, t, {.scores = scores.data(), .num_classes = C, .classes = chosen, .anomaly = ar.data(),
                                   .per_class = pr.data()});
  DeviceArray ds(*be, scores), da(*be, pixels), dp(*be, 2 * pixels), dh(*be, 2 * static_cast<size_t>(gh * W));
  be->upsample_anomaly(*ctx, t, {.scores = ds.get(), .num_classes = C, .classes = chosen, .anomaly = da.get(),
                                 .per_class = dp.get(), .scratch = dh.get()});
  const test::Diff a = test::compare(da.host(), ar), p = test::compare(dp.host(), pr);
  EXPECT_LE(a.max_abs, 1e-6);
  EXPECT_LE(p.max_abs, 1e-6);
  // Without the per-class planes the map is the same.
  DeviceArray da2(*be, pixels);
  be->upsample_anomaly(*ctx, t, {.scores = ds.get(), .num_classes = C, .classes = chosen, .anomaly = da2.get(),
                                 .scratch = dh.get()});
  EXPECT_EQ(da2.host(), da.host());

  std::vector<uint8_t> mr(pixels), mc(pixels);
  ref->class_map(*rctx, t, {.logits = scores.data(), .num_classes = C, .out = mr.data()});
  Buffer out = be->allocate(pixels), scratch = be->allocate(static_cast<size_t>(gh * gw));
  be->class_map(*ctx, t, {.logits = ds.get(), .num_classes = C, .out = out.as<uint8_t>(),
                          .scratch = scratch.as<uint8_t>()});
  be->download(mc.data(), out, 0, pixels);
  EXPECT_EQ(mc, mr);
}

TEST_P(HeadKernels, PreprocessRgb8AndPlanar) {
  const int H = 37, W = 53;
  std::vector<uint8_t> rgb(static_cast<size_t>(H * (3 * W + 5)));  // rows padded by 5 bytes
  Rng rng(4);
  for (uint8_t& v : rgb) v = static_cast<uint8_t>(rng.uniform() * 256);
  const ImageView view = ImageView::rgb8(rgb.data(), W, H, 3 * W + 5);
  const Normalization norm{{0.485f, 0.456f, 0.406f}, {0.229f, 0.224f, 0.225f}};
  Resampler r1(ResampleMode::BilinearAA, {3, H, W}, 28, 42), r2(ResampleMode::BilinearAA, {3, H, W}, 28, 42);
  std::vector<float> staging(static_cast<size_t>(3 * H * W)), want(3 * 28 * 42);
  ref->preprocess(*rctx, {.image = view, .resize = &r1, .norm = norm, .staging = staging.data(), .out = want.data()});
  DeviceArray dstage(*be, staging.size()), dout(*be, want.size());
  be->preprocess(*ctx, {.image = view, .resize = &r2, .norm = norm, .staging = dstage.get(), .out = dout.get()});
  expect_close(dout.host(), want, 1e-6, "preprocess rgb8");
  // The staging planes are the bytes, channel by channel, over 255 (computed here from the bytes, not by the
  // shared host code both backends use).
  std::vector<float> direct(staging.size());
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        direct[static_cast<size_t>((c * H + y) * W + x)] =
            static_cast<float>(rgb[static_cast<size_t>(y * (3 * W + 5) + 3 * x + c)]) / 255.0f;
  EXPECT_EQ(staging, direct);
  // Those planes as a float image give the same input (the division by 255 is the same).
  const ImageView planar = ImageView::planar(direct.data(), W, H);
  DeviceArray dout2(*be, want.size());
  Resampler r3(ResampleMode::BilinearAA, {3, H, W}, 28, 42);
  be->preprocess(*ctx, {.image = planar, .resize = &r3, .norm = norm, .out = dout2.get()});
  EXPECT_EQ(dout2.host(), dout.host());
  // Without a resize, the output is (byte / 255 − mean) / std in each channel.
  DeviceArray dout3(*be, staging.size()), dstage3(*be, staging.size());
  be->preprocess(*ctx, {.image = view, .norm = norm, .staging = dstage3.get(), .out = dout3.get()});
  std::vector<float> normalised(staging.size());
  for (size_t i = 0; i < normalised.size(); ++i) {
    const size_t c = i / static_cast<size_t>(H * W);
    normalised[i] = (direct[i] - norm.mean[c]) / norm.std[c];
  }
  expect_close(dout3.host(), normalised, 1e-6, "preprocess rgb8 without resize");
}

INSTANTIATE_TEST_SUITE_P(Backends, HeadKernels, ::testing::ValuesIn(test::backend_params(false, true)),
                         test::backend_param_name);

}  // namespace
}  // namespace pixood
