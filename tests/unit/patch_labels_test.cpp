// Patch labels: PyTorch nearest resize indices and the majority vote (ties, the 0.9 threshold exactly, ignore as its
// own value, the floor rule's dropped remainder), on hand-computed maps.
#include "data/patch_labels.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "pixood/error.h"

namespace pixood {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::vector<uint8_t> iota_map(int n) {
  std::vector<uint8_t> v(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) v[static_cast<size_t>(i)] = static_cast<uint8_t>(i);
  return v;
}

TEST(ResizeLabelsNearest, MatchesTorchIndices) {
  // torch.nn.functional.interpolate(arange(5)[None, None, None].float(), size=(1, 3), mode="nearest") → 0, 1, 3.
  EXPECT_THAT(resize_labels_nearest(iota_map(5), 1, 5, 1, 3), ElementsAre(0, 1, 3));
  // 3 → 5: scale 0.6 → floor(0, 0.6, 1.2, 1.8, 2.4) = 0, 0, 1, 1, 2.
  EXPECT_THAT(resize_labels_nearest(iota_map(3), 1, 3, 1, 5), ElementsAre(0, 0, 1, 1, 2));
  // 4 → 8 (exact doubling) and 8 → 3 (scale 2.6667: floor(0, 2.67, 5.33) = 0, 2, 5).
  EXPECT_THAT(resize_labels_nearest(iota_map(4), 1, 4, 1, 8), ElementsAre(0, 0, 1, 1, 2, 2, 3, 3));
  EXPECT_THAT(resize_labels_nearest(iota_map(8), 1, 8, 1, 3), ElementsAre(0, 2, 5));
  // Rows and columns independently: a 2×3 map to 3×2.
  const std::vector<uint8_t> m = {1, 2, 3, 4, 5, 6};
  // rows 2 → 3: 0, 0, 1; columns 3 → 2: scale 1.5 → 0, 1.
  EXPECT_THAT(resize_labels_nearest(m, 2, 3, 3, 2), ElementsAre(1, 2, 1, 2, 4, 5));
  EXPECT_EQ(resize_labels_nearest(m, 2, 3, 2, 3), m);
}

TEST(PatchLabels, UniformPatchesAndRemainderDropped) {
  // 5×7 map with p = 2 → a 2×3 grid; row 4 and column 6 are the remainder (floor rule) and must not count.
  std::vector<uint8_t> m(35, 9);
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 6; ++x) m[static_cast<size_t>(y * 7 + x)] = static_cast<uint8_t>((y / 2) * 3 + x / 2);
  }
  EXPECT_THAT(patch_labels(m, 5, 7, 2), ElementsAre(0, 1, 2, 3, 4, 5));
}

TEST(PatchLabels, ThresholdExactlyPointNine) {
  // p = 10: 90 of 100 pixels → fraction 0.9 (float 0.9 == 0.9f) is kept; 89 → ignored.
  std::vector<uint8_t> m(100, 3);
  for (int i = 0; i < 10; ++i) m[static_cast<size_t>(i)] = 5;
  EXPECT_THAT(patch_labels(m, 10, 10, 10), ElementsAre(3));
  m[10] = 5;
  EXPECT_THAT(patch_labels(m, 10, 10, 10), ElementsAre(255));
  // DINOv2's p = 14: 177/196 = 0.903 kept, 176/196 = 0.898 ignored.
  std::vector<uint8_t> p14(196, 7);
  for (int i = 0; i < 19; ++i) p14[static_cast<size_t>(i)] = 1;
  EXPECT_THAT(patch_labels(p14, 14, 14, 14), ElementsAre(7));
  p14[19] = 1;
  EXPECT_THAT(patch_labels(p14, 14, 14, 14), ElementsAre(255));
}

TEST(PatchLabels, TiesGoToTheLowestValue) {
  // 2×2 patches, threshold 0.5 so that a 50/50 patch passes: the lower value wins (torch.max's first index).
  const std::vector<uint8_t> m = {4, 1, 6, 6,
                                  1, 4, 2, 2};
  EXPECT_THAT(patch_labels(m, 2, 4, 2, 0.5f), ElementsAre(1, 2));
  EXPECT_THAT(patch_labels(m, 2, 4, 2), ElementsAre(255, 255));
}

TEST(PatchLabels, IgnoreIsAValueOfItsOwn) {
  // Mostly ignore stays ignore even at a low threshold; 2 ignore + 2 class: the class wins the tie (255 is last).
  const std::vector<uint8_t> m = {255, 255, 255, 3,
                                  255, 0,   3,   255};
  EXPECT_THAT(patch_labels(m, 2, 4, 2, 0.5f), ElementsAre(255, 3));
  // 15 of 16 pixels one class, one ignore pixel: 0.9375 ≥ 0.9 → the class (p = 4).
  std::vector<uint8_t> p4(16, 2);
  p4[5] = 255;
  EXPECT_THAT(patch_labels(p4, 4, 4, 4), ElementsAre(2));
  p4[6] = 255;  // 14/16 = 0.875
  EXPECT_THAT(patch_labels(p4, 4, 4, 4), ElementsAre(255));
}

TEST(PatchLabels, DinoV3PatchAtInputSize) {
  // A 20×18 label map brought to a 40×36 input (nearest doubling), then p = 16 → a 2×2 grid (floor(36/16) = 2).
  std::vector<uint8_t> m(20 * 18, 0);
  for (int y = 0; y < 20; ++y) {
    for (int x = 0; x < 18; ++x) m[static_cast<size_t>(y * 18 + x)] = static_cast<uint8_t>(x < 8 ? 1 : 2);
  }
  // Input column x comes from x / 2: columns 0..15 are class 1 → patch column 0 is pure 1; columns 16..31 → 8..15
  // are class 2 → pure 2.
  EXPECT_THAT(patch_labels_at_input(m, 20, 18, 40, 36, 16), ElementsAre(1, 2, 1, 2));
}

TEST(PatchLabels, Errors) {
  const std::vector<uint8_t> m(12, 0);
  const auto message = [](auto f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_THAT(message([&] { patch_labels(m, 3, 4, 0); }), HasSubstr("bad patch size 0"));
  EXPECT_THAT(message([&] { patch_labels(m, 3, 4, 4); }), HasSubstr("holds no 4x4 patch"));
  EXPECT_THAT(message([&] { patch_labels(m, 4, 4, 2); }), HasSubstr("12 labels for a 4x4 map"));
  EXPECT_THAT(message([&] { resize_labels_nearest(m, 3, 4, 0, 2); }), HasSubstr("bad output size"));
}

}  // namespace
}  // namespace pixood
