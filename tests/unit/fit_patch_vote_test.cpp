// Nearest label resizing against torch's interpolate(mode="nearest") and the per-patch majority vote.
#include <gtest/gtest.h>

#include <numeric>

#include "fit/patch_vote.h"

namespace pixood {
namespace {

TEST(PatchVote, NearestResizeMatchesTorch) {
  // torch.nn.functional.interpolate(torch.arange(n)[None, None], size=m, mode="nearest")
  std::vector<uint8_t> five(5), two(2), ninety_six(96);
  std::iota(five.begin(), five.end(), uint8_t{0});
  std::iota(two.begin(), two.end(), uint8_t{0});
  std::iota(ninety_six.begin(), ninety_six.end(), uint8_t{0});
  EXPECT_EQ(resize_labels_nearest(five.data(), 1, 5, 1, 3), (std::vector<uint8_t>{0, 1, 3}));
  EXPECT_EQ(resize_labels_nearest(two.data(), 1, 2, 1, 5), (std::vector<uint8_t>{0, 0, 0, 1, 1}));
  const std::vector<uint8_t> r = resize_labels_nearest(ninety_six.data(), 1, 96, 1, 84);
  EXPECT_EQ(std::vector<uint8_t>(r.begin(), r.begin() + 16),
            (std::vector<uint8_t>{0, 1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 16, 17}));
  // Rows resize like columns.
  const std::vector<uint8_t> col = resize_labels_nearest(five.data(), 5, 1, 3, 1);
  EXPECT_EQ(col, (std::vector<uint8_t>{0, 1, 3}));
}

TEST(PatchVote, MajorityAtNinetyPercent) {
  // Two 10x10 patches side by side: the left has 90 pixels of class 3 (kept), the right 89 of class 1 (ignored).
  std::vector<uint8_t> m(10 * 20, 0);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) m[static_cast<size_t>(y * 20 + x)] = y * 10 + x < 90 ? 3 : 7;
  for (int y = 0; y < 10; ++y)
    for (int x = 10; x < 20; ++x) m[static_cast<size_t>(y * 20 + x)] = y * 10 + (x - 10) < 89 ? 1 : 2;
  EXPECT_EQ(patch_majority_labels(m.data(), 10, 20, 10), (std::vector<uint8_t>{3, 255}));
  // 255 takes part in the vote: a mostly-ignored patch stays ignored, a fully-ignored one too.
  std::fill(m.begin(), m.end(), 255);
  m[0] = 4;
  EXPECT_EQ(patch_majority_labels(m.data(), 10, 20, 10), (std::vector<uint8_t>{255, 255}));
  // A lower threshold keeps the 89 % patch; remainders beyond whole patches are dropped.
  std::vector<uint8_t> n(11 * 21, 5);
  EXPECT_EQ(patch_majority_labels(n.data(), 11, 21, 10, 0.5), (std::vector<uint8_t>{5, 5}));
}

}  // namespace
}  // namespace pixood
