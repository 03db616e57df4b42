// stages/preprocess: input sizing (docs/algorithm.md#input) and resize + normalisation against torch.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "backend/resample.h"
#include "pixood/error.h"
#include "stages/preprocess.h"
#include "support/npy_lite.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;
using ::testing::ThrowsMessage;

// Expected values: p * floor((short / (long / S)) / p) evaluated by Python 3 (float64), long side S (Original) or
// p * floor(S / p) (Paper).
TEST(TargetSize, MatchesThePythonFormula) {
  EXPECT_EQ(target_size(1024, 2048, 640, 14, Rounding::Paper), (InputSize{308, 630}));
  EXPECT_EQ(target_size(2048, 1024, 640, 14, Rounding::Paper), (InputSize{630, 308}));
  EXPECT_EQ(target_size(1024, 2048, 644, 14, Rounding::Original), (InputSize{322, 644}));
  EXPECT_EQ(target_size(1080, 1920, 896, 14, Rounding::Original), (InputSize{504, 896}));
  EXPECT_EQ(target_size(1080, 1920, 896, 14, Rounding::Paper), (InputSize{504, 896}));
  EXPECT_EQ(target_size(500, 500, 448, 14, Rounding::Original), (InputSize{448, 448}));
  EXPECT_EQ(target_size(500, 500, 640, 14, Rounding::Paper), (InputSize{630, 630}));
  EXPECT_EQ(target_size(1200, 1920, 1792, 14, Rounding::Original), (InputSize{1120, 1792}));
  EXPECT_EQ(target_size(1200, 1920, 1792, 16, Rounding::Original), (InputSize{1120, 1792}));
  EXPECT_EQ(target_size(720, 1280, 518, 14, Rounding::Original), (InputSize{280, 518}));
  EXPECT_EQ(target_size(1023, 2047, 640, 14, Rounding::Paper), (InputSize{308, 630}));
}

// 324 / (576 / 448) is 252 exactly but 251.99999999999997 in float64, so Python (and this) rounds down to 238.
TEST(TargetSize, UsesFloat64LikePython) {
  EXPECT_EQ(target_size(324, 576, 448, 14, Rounding::Original), (InputSize{238, 448}));
}

TEST(TargetSize, BadArgumentsAreClearErrors) {
  EXPECT_THAT([] { target_size(1024, 2048, 640, 14, Rounding::Original); },
              ThrowsMessage<Error>(HasSubstr("640 is not a multiple of the patch size 14")));
  EXPECT_THAT([] { target_size(10, 1000, 640, 14, Rounding::Paper); },
              ThrowsMessage<Error>(HasSubstr("a 1000x10 (width x height) image at resolution label 640 would be resized to 630x0")));
  EXPECT_THAT([] { target_size(100, 100, 10, 14, Rounding::Paper); },
              ThrowsMessage<Error>(HasSubstr("smaller than one 14-pixel patch")));
  EXPECT_THAT([] { target_size(100, 100, 0, 14, Rounding::Paper); }, ThrowsMessage<Error>(HasSubstr("label")));
  EXPECT_THAT([] { target_size(100, 100, 448, 0, Rounding::Paper); }, ThrowsMessage<Error>(HasSubstr("patch")));
  EXPECT_THAT([] { target_size(0, 100, 448, 14, Rounding::Paper); }, ThrowsMessage<Error>(HasSubstr("0x100")));
}

Image image_from_npy(const test::NpyArray& a) {
  Image img;
  img.height = static_cast<int>(a.shape.at(1));
  img.width = static_cast<int>(a.shape.at(2));
  img.planes = a.f32();
  return img;
}

// Reference: torch interpolate(bilinear, antialias=True) then (x − mean) / std in float32, as torchvision's
// Resize + Normalize. Tolerance: 1e-5 × max|ref|.
TEST(Preprocess, MatchesTorchResizeAndNormalize) {
  const Image img = image_from_npy(test::read_npy(test::fixture("resample/img_small.npy")));
  const test::NpyArray ref = test::read_npy(test::fixture("resample/preprocess_img_small_28x42.npy"));
  const Tensor x = preprocess(img, {28, 42});
  ASSERT_EQ(x.shape(), (Shape{3, 28, 42}));
  const test::Diff d = test::compare(x.to_f32_vector(), ref.f32());
  EXPECT_LE(d.max_abs, 1e-5 * d.ref_max_abs);
  std::printf("[preprocess vs torch] max abs err %.3g (max|ref| %.3g)\n", d.max_abs, d.ref_max_abs);
}

// Same size: torch's antialiased interpolate is a copy (fixture aa_same), so only the normalisation remains.
TEST(Preprocess, SameSizeOnlyNormalises) {
  Image img;
  img.width = 4;
  img.height = 2;
  for (int i = 0; i < 24; ++i) img.planes.push_back(static_cast<float>(i) / 23.0f);
  const Tensor x = preprocess(img, {2, 4}, {0.5f, 0.25f, 0.0f}, {2.0f, 0.5f, 1.0f});
  const std::vector<float> v = x.to_f32_vector();
  for (int i = 0; i < 24; ++i) {
    const int c = i / 8;
    const float m = c == 0 ? 0.5f : c == 1 ? 0.25f : 0.0f, s = c == 0 ? 2.0f : c == 1 ? 0.5f : 1.0f;
    EXPECT_EQ(v[static_cast<size_t>(i)], (img.planes[static_cast<size_t>(i)] - m) / s);
  }
}

TEST(Preprocess, DefaultsAreImagenet) {
  Image img;
  img.width = 1;
  img.height = 1;
  img.planes = {0.485f, 0.456f, 0.406f};
  const std::vector<float> v = preprocess(img, {1, 1}).to_f32_vector();
  EXPECT_EQ(v, (std::vector<float>{0.0f, 0.0f, 0.0f}));
  img.planes = {0.485f + 0.229f, 0.456f + 0.224f, 0.406f + 0.225f};
  for (float y : preprocess(img, {1, 1}).to_f32_vector()) EXPECT_NEAR(y, 1.0f, 1e-6);
}

TEST(Preprocess, RejectsMalformedImages) {
  Image img;
  img.width = 3;
  img.height = 3;
  img.planes.assign(10, 0.0f);
  EXPECT_THAT([&] { preprocess(img, {2, 2}); }, ThrowsMessage<Error>(HasSubstr("expected 3 planes")));
  img.planes.assign(27, 0.0f);
  EXPECT_THAT([&] { preprocess(img, {0, 2}); }, ThrowsMessage<Error>(HasSubstr("target size 0x2")));
}

// network_input is target_size then preprocess with the ImageNet statistics (what `features` and
// Backbone::features feed the backbone); exact equality, the same arithmetic.
TEST(NetworkInput, IsTargetSizeThenPreprocess) {
  Image img;
  img.width = 40;
  img.height = 20;
  for (int i = 0; i < 3 * 40 * 20; ++i) img.planes.push_back(static_cast<float>(i % 97) / 96.0f);
  const NetworkInput in = network_input(img, 28, 14, Rounding::Paper);
  EXPECT_EQ(in.size, (InputSize{14, 28}));
  EXPECT_EQ(in.tensor.shape(), (std::vector<int64_t>{3, 14, 28}));
  EXPECT_EQ(in.tensor.to_f32_vector(), preprocess(img, {14, 28}).to_f32_vector());
  EXPECT_THAT([&] { network_input(img, 0, 14, Rounding::Paper); }, ThrowsMessage<Error>(HasSubstr("label")));
  EXPECT_THAT([&] { parse_rounding("nearest"); }, ThrowsMessage<Error>(HasSubstr("nearest")));
}

}  // namespace
}  // namespace pixood
