// The whole backbone forward on every registered backend and precision against the ref backend, for every
// architecture variant (reference: ref backend in fp32; tolerance 1e-4 × max |ref| in fp32, as the golden tests;
// 2e-2 × max |ref| in bf16/fp16, the CUDA issue's feature bound; int8: its kernel tolerance, 4e-2, measured 2.4–2.9 %
// through these random two-block models).
#include <gtest/gtest.h>

#include <vector>

#include "model/random_weights.h"
#include "pixood/error.h"
#include "stages/backbone.h"
#include "support/backends.h"
#include "support/test_support.h"

namespace pixood {
namespace {

ArchConfig small_arch(const std::string& name, int dim, int heads, int depth, FfnKind ffn) {
  ArchConfig a = find_arch(name);
  a.name = name + "_test";
  a.embed_dim = dim;
  a.heads = heads;
  a.depth = depth;
  a.ffn = ffn;
  a.ffn_hidden = ffn == FfnKind::Mlp ? 4 * dim : 3 * dim;
  a.pos_grid = 4;
  if (a.family == Family::DINOv3) a.rope_periods = default_rope_periods(a.rope_base, a.head_dim());
  return a;
}

std::vector<float> random_input(int h, int w, uint64_t seed) {
  return normal_floats(static_cast<size_t>(3 * h * w), seed);
}

class BackboneOnBackend : public test::OnBackend<test::BackendCase> {};

void run_both(const ArchConfig& arch, int height, int width, const std::vector<int>& taps) {
  const test::BackendCase bc = BackboneOnBackend::GetParam();
  const TensorMap ckpt = make_random_checkpoint(arch, CheckpointLayout::Original, 7);
  const BackboneWeights w = map_weights(ckpt, arch, CheckpointLayout::Original, "random");
  BackboneStage sr(w, get_backend(BackendKind::Ref), Precision::FP32), sc(w, get_backend(bc.kind), bc.precision);
  const PatchGrid g = sr.grid_for(height, width);
  const auto x = random_input(height, width, 3);
  const size_t n = taps.size() * static_cast<size_t>(g.patches() * arch.embed_dim);
  std::vector<float> fr(n), fc(n);
  sr.forward(x.data(), height, width, taps, fr.data());
  sc.forward(x.data(), height, width, taps, fc.data());
  const test::Diff d = test::compare(fc, fr);
  const double tol = bc.precision == Precision::FP32   ? 1e-4
                     : bc.precision == Precision::INT8 ? test::kernel_tolerance(bc.precision)
                                                       : 2e-2;
  EXPECT_LE(d.max_abs, tol * d.ref_max_abs)
      << arch.name << " " << width << "x" << height;
  EXPECT_GT(d.ref_max_abs, 0.1);
  // A second frame of the same size reuses every buffer and gives the same features.
  std::vector<float> fc2(n);
  sc.forward(x.data(), height, width, taps, fc2.data());
  EXPECT_EQ(fc, fc2);
}

TEST_P(BackboneOnBackend, Dinov2SquareGridMatchesRef) {
  run_both(small_arch("dinov2_vits14", 64, 2, 2, FfnKind::Mlp), 56, 56, {0, 1});
}

TEST_P(BackboneOnBackend, Dinov2RegistersSwigluMatchesRef) {
  run_both(small_arch("dinov2_vitg14_reg", 64, 1, 2, FfnKind::SwiGLU), 56, 56, {1});
}

TEST_P(BackboneOnBackend, Dinov3MatchesRefOnNonSquareInput) {
  run_both(small_arch("dinov3_vits16", 128, 2, 2, FfnKind::Mlp), 80, 112, {1, 0});
  // Sides that are not multiples of 16: the remainder is floored away.
  run_both(small_arch("dinov3_vits16", 128, 2, 1, FfnKind::Mlp), 70, 100, {0});
}

TEST_P(BackboneOnBackend, Dinov3SwigluMatchesRef) {
  run_both(small_arch("dinov3_vits16plus", 128, 2, 2, FfnKind::SwiGLU), 64, 48, {0, 1});
}

INSTANTIATE_TEST_SUITE_P(Backends, BackboneOnBackend, ::testing::ValuesIn(test::backend_params(false)),
                         test::backend_param_name);

TEST(BackboneStage, RejectsBadInputs) {
  const ArchConfig arch = small_arch("dinov2_vits14", 64, 2, 2, FfnKind::Mlp);
  const BackboneWeights w =
      map_weights(make_random_checkpoint(arch, CheckpointLayout::Original, 1), arch, CheckpointLayout::Original, "r");
  BackboneStage s(w, get_backend(BackendKind::Cpu), Precision::FP32);
  EXPECT_THROW(s.grid_for(13, 56), Error);  // smaller than a patch
  EXPECT_THROW(s.grid_for(57, 56), Error);  // not a multiple of 14
  std::vector<float> x(3 * 56 * 56), out(64 * 16);
  const std::vector<int> bad_tap = {2};
  EXPECT_THROW(s.forward(x.data(), 56, 56, bad_tap, out.data()), Error);
}

}  // namespace
}  // namespace pixood

namespace pixood {
namespace {

TEST(BackboneStage, InterleavedLayoutIsTheChannelConcatenation) {
  ArchConfig a = find_arch("dinov3_vits16");
  a.embed_dim = 64;
  a.heads = 1;
  a.depth = 3;
  a.ffn_hidden = 128;
  const BackboneWeights w =
      map_weights(make_random_checkpoint(a, CheckpointLayout::Original, 2), a, CheckpointLayout::Original, "r");
  BackboneStage s(w, get_backend(BackendKind::Cpu), Precision::FP32);
  std::vector<float> x(3 * 48 * 64, 0.3f);
  const std::vector<int> taps = {2, 0};
  const int64_t P = 12, D = 64, L = 2;
  std::vector<float> stacked(static_cast<size_t>(L * P * D)), inter(stacked.size());
  s.forward(x.data(), 48, 64, taps, stacked.data(), TapLayout::Stacked);
  s.forward(x.data(), 48, 64, taps, inter.data(), TapLayout::Interleaved);
  for (int64_t l = 0; l < L; ++l)
    for (int64_t p = 0; p < P; ++p)
      for (int64_t d = 0; d < D; ++d) ASSERT_EQ(inter[static_cast<size_t>((p * L + l) * D + d)], stacked[static_cast<size_t>((l * P + p) * D + d)]);
}

}  // namespace
}  // namespace pixood
