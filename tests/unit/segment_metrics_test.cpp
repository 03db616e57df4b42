// Segment metrics: the 8-connected labeller, hand-built frames with known sIoU / PPV / F1, and SciPy fixtures.
#include "eval/segment_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <random>

#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood::eval {
namespace {

constexpr double kHand = 1e-12;  // hand-derived rationals; allows for summation order

// A frame drawn with rectangles: labels start at 0 and scores at 0.
struct Canvas {
  int64_t h, w;
  std::vector<uint8_t> labels;
  std::vector<float> scores;
  Canvas(int64_t height, int64_t width)
      : h(height), w(width), labels(static_cast<size_t>(height * width), 0), scores(labels.size(), 0.0f) {}
  // Rows [y0, y1), columns [x0, x1).
  void label(int64_t y0, int64_t y1, int64_t x0, int64_t x1, uint8_t v) {
    for (int64_t y = y0; y < y1; ++y)
      for (int64_t x = x0; x < x1; ++x) labels[static_cast<size_t>(y * w + x)] = v;
  }
  void score(int64_t y0, int64_t y1, int64_t x0, int64_t x1, float v) {
    for (int64_t y = y0; y < y1; ++y)
      for (int64_t x = x0; x < x1; ++x) scores[static_cast<size_t>(y * w + x)] = v;
  }
  FrameSegments eval(const SegmentConfig& c) const { return evaluate_segments(scores, labels, h, w, c, "canvas"); }
};

SegmentConfig no_filters() { return {0.5, 0, 0, true}; }

SegmentMetrics metrics_of(const FrameSegments& f) {
  SegmentAccumulator acc(no_filters());
  acc.add(f);
  return acc.metrics();
}

// Reference: a breadth-first flood fill over the 8 neighbours, numbering components in raster order.
std::vector<int32_t> flood_fill(const std::vector<uint8_t>& mask, int64_t h, int64_t w, int32_t& count) {
  std::vector<int32_t> out(mask.size(), 0);
  count = 0;
  std::vector<int64_t> queue;
  for (int64_t start = 0; start < h * w; ++start) {
    if (!mask[start] || out[start]) continue;
    out[start] = ++count;
    queue.assign(1, start);
    for (size_t q = 0; q < queue.size(); ++q) {
      const int64_t y = queue[q] / w, x = queue[q] % w;
      for (int64_t dy = -1; dy <= 1; ++dy)
        for (int64_t dx = -1; dx <= 1; ++dx) {
          const int64_t yy = y + dy, xx = x + dx;
          if (yy < 0 || yy >= h || xx < 0 || xx >= w) continue;
          const int64_t j = yy * w + xx;
          if (mask[j] && !out[j]) out[j] = count, queue.push_back(j);
        }
    }
  }
  return out;
}

TEST(LabelComponents, DiagonalsConnectAndNumbersFollowRasterOrder) {
  // Row-major 4x6:   1 . . . . 1
  //                  . 1 . . 1 .
  //                  . . 1 1 . .      a V joined at the bottom: one component (needs a union in pass 1)
  //                  . . . . . .
  const std::vector<uint8_t> v = {1, 0, 0, 0, 0, 1, 0, 1, 0, 0, 1, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0};
  std::vector<int32_t> l(v.size());
  EXPECT_EQ(label_components(v, 4, 6, l), 1);
  // Two blobs, the second starting first in raster order of its top row.
  const std::vector<uint8_t> two = {0, 0, 1, 0, 1, 0, 0, 1, 0, 0, 0, 0, 1, 1, 0};
  std::vector<int32_t> l2(two.size());
  EXPECT_EQ(label_components(two, 3, 5, l2), 2);
  EXPECT_EQ(l2[2], 1);
  EXPECT_EQ(l2[4], 2);
  EXPECT_EQ(l2[7], 1);
  EXPECT_EQ(l2[13], 1);  // joins (1,2) diagonally
  EXPECT_THROW(label_components(two, 3, 4, l2), Error);
}

TEST(LabelComponents, MatchesFloodFillOnRandomMasks) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 200; ++trial) {
    const int64_t h = 1 + rng() % 40, w = 1 + rng() % 40;
    const double density = (rng() % 100) / 100.0;
    std::vector<uint8_t> m(static_cast<size_t>(h * w));
    for (auto& x : m) x = (rng() % 1000) < density * 1000;
    std::vector<int32_t> got(m.size());
    int32_t want_count = 0;
    const std::vector<int32_t> want = flood_fill(m, h, w, want_count);
    ASSERT_EQ(label_components(m, h, w, got), want_count);
    ASSERT_EQ(got, want) << h << "x" << w;
  }
}

// A prediction equal to the instance: sIoU = PPV = 1, TP at every τ, F1 = 1.
TEST(SegmentMetrics, PerfectPrediction) {
  Canvas c(20, 20);
  c.label(5, 10, 5, 12, 1);
  c.score(5, 10, 5, 12, 0.9f);
  const FrameSegments f = c.eval(no_filters());
  ASSERT_EQ(f.siou_gt.size(), 1u);
  EXPECT_EQ(f.siou_gt[0], 1.0);
  EXPECT_EQ(f.precision_pred, std::vector<double>{1.0});
  EXPECT_EQ(f.size_gt, std::vector<int64_t>{35});
  const SegmentMetrics m = metrics_of(f);
  EXPECT_EQ(m.mean_f1, 1.0);
  for (int t = 0; t < kSiouThresholds; ++t) {
    EXPECT_EQ(m.tp[t], 1);
    EXPECT_EQ(m.fn[t], 0);
    EXPECT_EQ(m.fp[t], 0);
  }
}

// Two GT squares touching at a corner are one 8-connected instance (32 px); predicting one square: sIoU = 16/32.
TEST(SegmentMetrics, TouchingInstancesAreOne) {
  Canvas c(20, 20);
  c.label(2, 6, 2, 6, 1);
  c.label(6, 10, 6, 10, 1);
  c.score(2, 6, 2, 6, 0.9f);
  const FrameSegments f = c.eval(no_filters());
  ASSERT_EQ(f.siou_gt.size(), 1u);
  EXPECT_NEAR(f.siou_gt[0], 0.5, kHand);
  EXPECT_EQ(f.size_gt[0], 32);
  EXPECT_EQ(f.precision_pred, std::vector<double>{1.0});
}

// A 4x10 instance predicted as two 4x4 segments with a 2-column gap: K̂ = both, sIoU = 32/40 = 0.8; each PPV = 1.
TEST(SegmentMetrics, InstanceSplitIntoTwoPredictions) {
  Canvas c(12, 14);
  c.label(4, 8, 2, 12, 1);
  c.score(4, 8, 2, 6, 0.9f);
  c.score(4, 8, 8, 12, 0.9f);
  const FrameSegments f = c.eval(no_filters());
  ASSERT_EQ(f.siou_gt.size(), 1u);
  EXPECT_NEAR(f.siou_gt[0], 0.8, kHand);
  EXPECT_EQ(f.precision_pred, (std::vector<double>{1.0, 1.0}));
  // Each segment: G = the instance (40), minus the other segment's 16 px on it: 16 / (40 + 16 - 16 - 16) = 2/3.
  EXPECT_NEAR(f.siou_pred[0], 2.0 / 3, kHand);
  const SegmentMetrics m = metrics_of(f);
  EXPECT_EQ(m.mean_f1, 1.0);
  EXPECT_NEAR(m.siou_pred, 2.0 / 3, kHand);
}

// One 4x10 prediction over two 4x4 instances 2 columns apart. For each instance A(k) = the other instance:
// sIoU = 16 / (40 - 16) = 2/3. PPV = 32/40 = 0.8; the segment's sIoU = 32/40. TP = 2 for τ <= 0.65 (9 values),
// FN = 2 at 0.70 and 0.75; FP = 0: mean F1 = 9/11.
TEST(SegmentMetrics, PredictionOverTwoInstances) {
  Canvas c(12, 14);
  c.label(4, 8, 2, 6, 1);
  c.label(4, 8, 8, 12, 1);
  c.score(4, 8, 2, 12, 0.9f);
  const FrameSegments f = c.eval(no_filters());
  ASSERT_EQ(f.siou_gt.size(), 2u);
  EXPECT_NEAR(f.siou_gt[0], 2.0 / 3, kHand);
  EXPECT_NEAR(f.siou_gt[1], 2.0 / 3, kHand);
  ASSERT_EQ(f.precision_pred.size(), 1u);
  EXPECT_NEAR(f.precision_pred[0], 0.8, kHand);
  EXPECT_NEAR(f.siou_pred[0], 0.8, kHand);
  const SegmentMetrics m = metrics_of(f);
  for (int t = 0; t < kSiouThresholds; ++t) {
    EXPECT_EQ(m.tp[t], t < 9 ? 2 : 0) << t;
    EXPECT_EQ(m.fn[t], t < 9 ? 0 : 2) << t;
    EXPECT_EQ(m.fp[t], 0) << t;
  }
  EXPECT_NEAR(m.mean_f1, 9.0 / 11, kHand);
  EXPECT_NEAR(m.ppv, 0.8, kHand);
}

// ObstacleTrack sizes (segments >= 50, instances >= 10), 40x40:
//  I1 10x10 predicted exactly (TP, sIoU 1); I2 3x3 = 9 px -> void, under a 6x10 prediction P2 (kept: 60 >= 50;
//  ROI area 51, no GT -> PPV 0, FP); P3 7x7 = 49 px -> deleted; P4 5x10 = 50 px kept, PPV 0 (FP); I3 2x5 = 10 px
//  kept, not predicted (sIoU 0, FN). TP 1, FN 1, FP 2 at every τ: F1 = 2/5; mean sIoU 1/2, mean PPV 1/3.
TEST(SegmentMetrics, SizeFiltersOnBothSides) {
  Canvas c(40, 40);
  c.label(5, 15, 5, 15, 1);
  c.score(5, 15, 5, 15, 0.9f);
  c.label(30, 33, 30, 33, 1);
  c.score(28, 34, 28, 38, 0.9f);
  c.score(20, 27, 0, 7, 0.9f);
  c.score(0, 5, 20, 30, 0.9f);
  c.label(36, 38, 0, 5, 1);
  const FrameSegments f = c.eval(SegmentConfig::obstacle_track(0.5));
  EXPECT_EQ(f.siou_gt, (std::vector<double>{1.0, 0.0}));
  EXPECT_EQ(f.size_gt, (std::vector<int64_t>{100, 10}));
  EXPECT_EQ(f.precision_pred, (std::vector<double>{0.0, 1.0, 0.0}));  // raster order: P4, P1, P2
  EXPECT_EQ(f.size_pred, (std::vector<int64_t>{50, 100, 51}));
  SegmentAccumulator acc(SegmentConfig::obstacle_track(0.5));
  acc.add(f);
  const SegmentMetrics m = acc.metrics();
  for (int t = 0; t < kSiouThresholds; ++t) {
    EXPECT_EQ(m.tp[t], 1);
    EXPECT_EQ(m.fn[t], 1);
    EXPECT_EQ(m.fp[t], 2);
    EXPECT_NEAR(m.f1[t], 0.4, kHand);
  }
  EXPECT_NEAR(m.mean_f1, 0.4, kHand);
  EXPECT_NEAR(m.siou_gt, 0.5, kHand);
  EXPECT_NEAR(m.ppv, 1.0 / 3, kHand);
  EXPECT_EQ(m.gt_instances, 2);
  EXPECT_EQ(m.pred_segments, 3);
  // AnomalyTrack sizes delete every prediction here (< 500) and void every instance (< 100) but I1 (100).
  const FrameSegments a = c.eval(SegmentConfig::anomaly_track(0.5));
  EXPECT_EQ(a.siou_gt, std::vector<double>{0.0});
  EXPECT_TRUE(a.precision_pred.empty());
}

// A void band (rows 8-9) cuts a GT object and its prediction in two: predictions are zeroed on void, so two
// instances (4x6 each) and two segments, each exact. Void labels other than 255 are void too.
TEST(SegmentMetrics, VoidPixels) {
  Canvas c(20, 20);
  c.label(4, 14, 4, 10, 1);
  c.label(8, 10, 0, 20, 255);
  c.label(9, 10, 0, 20, 7);
  c.score(4, 14, 4, 10, 0.9f);
  c.score(0, 2, 0, 20, NAN);  // NaN on void is not looked at...
  c.label(0, 2, 0, 20, 255);
  const FrameSegments f = c.eval(no_filters());
  EXPECT_EQ(f.siou_gt, (std::vector<double>{1.0, 1.0}));
  EXPECT_EQ(f.size_gt, (std::vector<int64_t>{24, 24}));
  EXPECT_EQ(f.precision_pred, (std::vector<double>{1.0, 1.0}));
  c.label(0, 1, 0, 1, 0);  // ...but on a valid pixel it is an error naming the frame
  try {
    c.eval(no_filters());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("canvas"), std::string::npos) << e.what();
  }
}

// score > δ is strict, and with quantize_f16 both sides are float16: 0.50001 rounds to 0.5 = δ -> not predicted.
TEST(SegmentMetrics, StrictThresholdOnFloat16) {
  Canvas c(6, 6);
  c.label(1, 3, 1, 3, 1);
  c.score(1, 3, 1, 3, 0.5f);
  EXPECT_TRUE(c.eval(no_filters()).precision_pred.empty());
  c.score(1, 3, 1, 3, 0.50001f);
  EXPECT_TRUE(c.eval(no_filters()).precision_pred.empty());
  EXPECT_EQ(c.eval({0.5, 0, 0, false}).precision_pred.size(), 1u);  // without rounding 0.50001 > 0.5
  c.score(1, 3, 1, 3, 0.5005f);
  EXPECT_EQ(c.eval(no_filters()).precision_pred.size(), 1u);
}

// SMIYC's size loop also visits label 0: with fewer non-anomaly pixels than min_instance_size they all become void
// (13 anomaly pixels, 3 background pixels predicted). With instsize 10 the prediction leaves the ROI (no FP);
// with instsize 3 it stays (PPV 0).
TEST(SegmentMetrics, FewBackgroundPixelsBecomeVoidAsInSmiyc) {
  Canvas c(4, 4);
  c.label(0, 4, 0, 4, 1);
  c.label(3, 4, 0, 3, 0);
  c.score(3, 4, 0, 3, 0.9f);
  const FrameSegments voided = c.eval({0.5, 0, 10, true});
  EXPECT_EQ(voided.siou_gt, std::vector<double>{0.0});
  EXPECT_TRUE(voided.precision_pred.empty());
  const FrameSegments kept = c.eval({0.5, 0, 3, true});
  EXPECT_EQ(kept.precision_pred, std::vector<double>{0.0});
}

TEST(SegmentMetrics, AccumulatorAndMerge) {
  Canvas a(12, 14), b(20, 20);
  a.label(4, 8, 2, 6, 1);
  a.label(4, 8, 8, 12, 1);
  a.score(4, 8, 2, 12, 0.9f);
  b.label(5, 10, 5, 12, 1);
  b.score(5, 10, 5, 12, 0.9f);
  b.score(15, 18, 15, 18, 0.9f);
  SegmentAccumulator all(no_filters()), x(no_filters()), y(no_filters());
  all.add_frame(a.scores, a.labels, a.h, a.w);
  all.add_frame(b.scores, b.labels, b.h, b.w);
  x.add_frame(a.scores, a.labels, a.h, a.w);
  y.add_frame(b.scores, b.labels, b.h, b.w);
  x.merge(y);
  const SegmentMetrics m = all.metrics(), n = x.metrics();
  EXPECT_EQ(m.tp, n.tp);
  EXPECT_EQ(m.fp, n.fp);
  EXPECT_EQ(m.mean_f1, n.mean_f1);
  EXPECT_EQ(m.frames, 2);
  // 3 instances (2/3, 2/3, 1), 3 segments (PPV 0.8, 1, 0): sIoU mean 7/9, PPV mean 0.6.
  EXPECT_NEAR(m.siou_gt, 7.0 / 9, kHand);
  EXPECT_NEAR(m.ppv, 0.6, kHand);
  EXPECT_EQ(m.fp[0], 1);
  EXPECT_THROW(all.add_frame(a.scores, a.labels, a.h + 1, a.w), Error);
  EXPECT_TRUE(std::isnan(SegmentAccumulator(no_filters()).metrics().mean_f1));
}

TEST(SegmentMetrics, Presets) {
  const SegmentConfig a = SegmentConfig::anomaly_track(0.25), o = SegmentConfig::obstacle_track(0.75);
  EXPECT_EQ(a.min_segment_size, 500);
  EXPECT_EQ(a.min_instance_size, 100);
  EXPECT_EQ(o.min_segment_size, 50);
  EXPECT_EQ(o.min_instance_size, 10);
  EXPECT_EQ(a.threshold, 0.25);
}

// ---------------------------------------------------------------- fixtures (scripts/make_metrics_fixtures.py)
// Reference: the script's NumPy/SciPy (ndimage.label, 3x3 structure) formulation of docs/ground-truth.md, also
// checked against SMIYC's instance_segmentation.py. Counts exact, means 1e-12 (summation order), τ exact.
TEST(SegmentMetricsFixtures, MatchReference) {
  const std::vector<unsigned char> text = test::read_file(test::fixture("metrics/expected.json"));
  const nlohmann::json doc = nlohmann::json::parse(text.begin(), text.end());
  const auto taus = siou_thresholds();
  for (int t = 0; t < kSiouThresholds; ++t) EXPECT_EQ(taus[t], doc["siou_thresholds"][t].get<double>());
  ASSERT_EQ(doc["segments"].size(), 3u);
  for (const auto& ds : doc["segments"]) {
    const std::string name = ds["name"];
    SCOPED_TRACE(name);
    const auto& cfg = ds["config"];
    const SegmentConfig config{cfg["threshold"].get<double>(), cfg["segsize"].get<int64_t>(),
                               cfg["instsize"].get<int64_t>(), true};
    const std::vector<unsigned char> sb = test::read_file(test::fixture("metrics/" + name + ".f32"));
    const std::vector<unsigned char> lb = test::read_file(test::fixture("metrics/" + name + ".u8"));
    SegmentAccumulator acc(config);
    size_t at = 0;
    bool first = true;
    for (const auto& f : ds["frames"]) {
      const int64_t h = f["height"], w = f["width"];
      const size_t n = static_cast<size_t>(h * w);
      ASSERT_LE((at + n) * 4, sb.size());
      std::vector<float> scores(n);
      std::memcpy(scores.data(), sb.data() + at * 4, n * 4);
      const std::vector<uint8_t> labels(lb.begin() + static_cast<ptrdiff_t>(at),
                                        lb.begin() + static_cast<ptrdiff_t>(at + n));
      at += n;
      const FrameSegments fs = evaluate_segments(scores, labels, h, w, config);
      if (first) {  // per-component values of the first frame, in label order
        const std::vector<double> siou = ds["expected"]["siou_gt_values"], ppv = ds["expected"]["ppv_values"];
        ASSERT_EQ(fs.siou_gt.size(), siou.size());
        ASSERT_EQ(fs.precision_pred.size(), ppv.size());
        for (size_t i = 0; i < siou.size(); ++i) EXPECT_NEAR(fs.siou_gt[i], siou[i], 1e-15) << i;
        for (size_t i = 0; i < ppv.size(); ++i) EXPECT_NEAR(fs.precision_pred[i], ppv[i], 1e-15) << i;
        first = false;
      }
      acc.add(fs);
    }
    const auto& e = ds["expected"];
    const SegmentMetrics m = acc.metrics();
    EXPECT_EQ(std::vector<int64_t>(m.tp.begin(), m.tp.end()), e["tp"].get<std::vector<int64_t>>());
    EXPECT_EQ(std::vector<int64_t>(m.fn.begin(), m.fn.end()), e["fn"].get<std::vector<int64_t>>());
    EXPECT_EQ(std::vector<int64_t>(m.fp.begin(), m.fp.end()), e["fp"].get<std::vector<int64_t>>());
    EXPECT_NEAR(m.mean_f1, e["mean_f1"].get<double>(), 1e-12);
    EXPECT_NEAR(m.siou_gt, e["siou_gt"].get<double>(), 1e-12);
    EXPECT_NEAR(m.siou_pred, e["siou_pred"].get<double>(), 1e-12);
    EXPECT_NEAR(m.ppv, e["ppv"].get<double>(), 1e-12);
    EXPECT_EQ(m.gt_instances, e["gt_instances"].get<int64_t>());
    EXPECT_EQ(m.pred_segments, e["pred_segments"].get<int64_t>());
  }
}

}  // namespace
}  // namespace pixood::eval
