// io/visualize: class colours by name with a legend, overlays with the threshold, scoring region and colour
// bar, heatmaps in a colour map.
#include "io/visualize.h"

#include <gtest/gtest.h>

#include "support/test_support.h"

namespace pixood {
namespace {

Rgb pixel(const RawImage& img, int x, int y) {
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(img.width) + static_cast<size_t>(x)) * 3;
  return {static_cast<uint8_t>(img.samples[i]), static_cast<uint8_t>(img.samples[i + 1]),
          static_cast<uint8_t>(img.samples[i + 2])};
}

size_t count_color(const RawImage& img, const Rgb& c, int y0 = 0) {
  size_t n = 0;
  for (int y = y0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += pixel(img, x, y) == c;
  return n;
}

Image flat_image(int w, int h, float v) {
  Image img;
  img.width = w;
  img.height = h;
  img.planes.assign(static_cast<size_t>(3 * w * h), v);
  return img;
}

TEST(Visualize, ClassColoursFollowTheNamesNotTheIds) {
  // A model fitted with --drop-empty-classes: ids renumbered, so id 1 is "sky", not Cityscapes' sidewalk.
  const std::vector<std::string> names = {"road", "sky", "vegetation", "my own class"};
  const std::vector<uint8_t> map = {0, 1, 2, 3, 1, 1};
  const RawImage img = class_colors(3, 2, map, names);
  EXPECT_EQ(pixel(img, 0, 0), (Rgb{128, 64, 128}));  // road
  EXPECT_EQ(pixel(img, 1, 0), (Rgb{70, 130, 180}));  // sky (by id it would be sidewalk's pink)
  EXPECT_EQ(pixel(img, 2, 0), (Rgb{107, 142, 35}));  // vegetation
  EXPECT_EQ(pixel(img, 0, 1), class_color("my own class", 3));
  // RailSem19 names, both spellings of the shared classes.
  EXPECT_EQ(class_color("rail-track", 0), (Rgb{230, 150, 140}));
  EXPECT_EQ(class_color("traffic-light", 0), class_color("traffic light", 5));
  // The legend below the map: a swatch of every class present.
  EXPECT_GT(img.height, 2);
  EXPECT_GE(img.width, 480);
  for (const Rgb& c : {Rgb{128, 64, 128}, Rgb{70, 130, 180}, Rgb{107, 142, 35}}) EXPECT_GT(count_color(img, c, 2), 20u);
}

TEST(Visualize, ScoringRegionHoldsTheRoadAndWhatItEncloses) {
  // 7x5: a road (0) block with an object (5) inside it, sky (3) elsewhere; scoring classes {0, 1}.
  const std::vector<uint8_t> m = {3, 3, 3, 3, 3, 3, 3,  //
                                  3, 0, 0, 0, 0, 0, 3,  //
                                  3, 0, 5, 5, 0, 0, 3,  //
                                  3, 0, 0, 0, 0, 0, 3,  //
                                  0, 0, 0, 0, 0, 0, 0};
  const std::vector<int> road = {0, 1};
  const std::vector<uint8_t> r = scoring_region(7, 5, m, road, 19);
  EXPECT_EQ(r[2 * 7 + 2], 1);  // the enclosed object
  EXPECT_EQ(r[1 * 7 + 1], 1);  // road
  EXPECT_EQ(r[0], 0);          // sky
  EXPECT_EQ(r[3 * 7 + 0], 0);  // sky at the left border
  const std::vector<int> all = {0, 1, 2, 3, 4, 5};
  EXPECT_EQ(scoring_region(7, 5, m, all, 6), std::vector<uint8_t>(35, 1));
}

TEST(Visualize, OverlayShowsThresholdRegionAndColourBar) {
  const int w = 40, h = 20;
  const Image img = flat_image(w, h, 0.8f);
  std::vector<float> score(static_cast<size_t>(w * h), 0.1f);
  std::vector<uint8_t> region(static_cast<size_t>(w * h), 0);
  for (int y = 5; y < 15; ++y)
    for (int x = 5; x < 25; ++x) region[static_cast<size_t>(y * w + x)] = 1;
  score[static_cast<size_t>(10 * w + 10)] = 0.99f;  // inside the region
  score[static_cast<size_t>(2 * w + 35)] = 0.99f;   // outside
  OverlayCaption cap;
  cap.threshold = 0.6f;
  cap.scoring_classes = {"road", "sidewalk"};
  const RawImage o = anomaly_overlay(img, score, region, cap);
  EXPECT_GE(o.width, 480);
  EXPECT_GT(o.height, h + 20);  // the footer
  const Rgb in = pixel(o, 10, 10), out = pixel(o, 35, 2), plain = pixel(o, 12, 12);
  EXPECT_GT(in[0], 200);                          // painted
  EXPECT_GT(in[0] - in[2], out[0] - out[2] + 40);  // outside the region only faintly
  EXPECT_EQ(plain[0], plain[2]);                   // below the threshold: the image, unpainted
  EXPECT_EQ(pixel(o, 5, 10), (Rgb{0, 230, 255}));  // the region's border
  // The colour bar: gray below the threshold, red to yellow above it.
  EXPECT_GT(count_color(o, {90, 90, 90}, h), 100u);
  EXPECT_GT(count_color(o, hot_color(1.0f, 0.6f), h), 5u);
}

TEST(Visualize, HeatmapUsesAColourMapWithABar) {
  const std::vector<float> v = {0.0f, 0.5f, 1.0f, 0.25f};
  const RawImage img = anomaly_heatmap(2, 2, v, 0.7f);
  EXPECT_EQ(img.channels, 3);
  EXPECT_EQ(pixel(img, 0, 0), score_color(0.0f));
  const Rgb mid = pixel(img, 1, 0);
  EXPECT_FALSE(mid[0] == mid[1] && mid[1] == mid[2]) << "gray, not a colour map";
  EXPECT_EQ(pixel(img, 0, 1), score_color(1.0f));
  EXPECT_GT(img.height, 2);
  EXPECT_GE(count_color(img, score_color(1.0f), 2), 10u);  // the colour bar's top end
  EXPECT_GE(count_color(img, score_color(0.0f), 2), 10u);
  // The colour map rises in brightness (inferno-like).
  auto luma = [](const Rgb& c) { return 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]; };
  for (float x = 0.05f; x <= 1.0f; x += 0.05f) EXPECT_GT(luma(score_color(x)), luma(score_color(x - 0.05f)));
}

}  // namespace
}  // namespace pixood
