// Pixel metrics: hand-derived cases, the float16 kernel, and fixtures from scikit-learn / ood_metrics / SMIYC.
#include "eval/pixel_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

#include "core/half.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood::eval {
namespace {

// Rational results below are exact; 1e-12 allows for the order of floating-point sums.
constexpr double kHand = 1e-12;

struct Frame {
  std::vector<float> scores;
  std::vector<uint8_t> labels;
};

PixelAccumulator accumulate(const std::vector<Frame>& frames, bool smiyc = true) {
  PixelAccumulator acc(smiyc);
  for (const Frame& f : frames) acc.add_frame(f.scores, f.labels);
  return acc;
}

float h(float x) { return f16_to_f32(f32_to_f16(x)); }

// 9 pixels, 3 positives (labels as in SMIYC's own test_binary_confusion_matrix). Descending:
// 0.9 P, 0.8 N, 0.7 P, 0.6 P, 0.5 N, ... 0.1 N.  P = 3, N = 6.
// Points (TP, FP): (1,0) (1,1) (2,1) (3,1) (3,2) ... (3,6).
// AP = 1/3·1 + 1/3·2/3 + 1/3·3/4 = 29/36. AUROC = correctly ordered pairs / 18 = (6 + 5 + 5) / 18 = 8/9.
// FPR95: first TPR >= 0.95 is (3,1) at 0.6 -> 1/6. Best F1 = 2·3 / (3 + 1 + 3) = 6/7 at 0.6.
// ood_metrics AP (trapezoid from (0,1)): 1/3·(1+1)/2 + 1/3·(1/2+2/3)/2 + 1/3·(2/3+3/4)/2 = 55/72;
// its FPR95 interpolates between (2/3, 1/6) and (1, 1/6) -> 1/6.
TEST(PixelMetrics, NinePixelFrameByHand) {
  const Frame f{{0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f, 0.7f, 0.8f, 0.9f}, {0, 0, 0, 0, 0, 1, 1, 0, 1}};
  const PixelAccumulator acc = accumulate({f});
  const PixelMetrics m = acc.metrics();
  EXPECT_EQ(m.positives, 3u);
  EXPECT_EQ(m.negatives, 6u);
  EXPECT_EQ(m.curve_points, 9u);
  EXPECT_NEAR(m.ap, 29.0 / 36, kHand);
  EXPECT_NEAR(m.auroc, 8.0 / 9, kHand);
  EXPECT_NEAR(m.fpr95, 1.0 / 6, kHand);
  EXPECT_TRUE(m.tpr95_reached);
  EXPECT_EQ(m.fpr95_threshold, h(0.6f));
  EXPECT_NEAR(m.best_f1, 6.0 / 7, kHand);
  EXPECT_EQ(m.best_f1_threshold, h(0.6f));
  const PixelMetrics o = acc.metrics(Compat::OodMetrics);
  EXPECT_NEAR(o.ap, 55.0 / 72, kHand);
  EXPECT_NEAR(o.auroc, 8.0 / 9, kHand);
  EXPECT_NEAR(o.fpr95, 1.0 / 6, kHand);
}

// Two frames, scores 0/1 only (the input that broke the 2021 SMIYC code).
// A: score 1: 3 P + 1 N, score 0: 1 P + 5 N.  B: score 1: 1 P + 2 N, score 0: 1 P + 2 N.  P = 6, N = 10.
// Exact (pooled): points (4,3) (6,10): AP = 4/6·4/7 + 2/6·6/16 = 85/168; AUROC = 0.3·(2/3)/2 + 0.7·(2/3+1)/2 = 41/60;
// FPR95 only at the accept-all point -> 1, not reached; best F1 = 8/(8+3+2) = 8/13 at 1.
// SMIYC: each frame's lower edges are {1, 0, -0.01}; the six entries (n <= 16: numpy's insertion sort, stable)
// reversed put frame B's top bin first, so its curve is (0,0) (1,2) (4,3) (6,10) (6,10):
// AP = 1/6·1/3 + 3/6·4/7 + 2/6·6/16 = 235/504; AUROC = 0.2·(1/6)/2 + 0.1·(1/6+4/6)/2 + 0.7·(4/6+1)/2 = 77/120.
TEST(PixelMetrics, AllBinaryScoresTwoFrames) {
  Frame a{{1, 1, 1, 1, 0, 0, 0, 0, 0, 0}, {1, 1, 1, 0, 1, 0, 0, 0, 0, 0}};
  Frame b{{1, 1, 1, 0, 0, 0}, {1, 0, 0, 1, 0, 0}};
  const PixelAccumulator acc = accumulate({a, b});
  const PixelMetrics m = acc.metrics();
  EXPECT_EQ(m.curve_points, 2u);
  EXPECT_NEAR(m.ap, 85.0 / 168, kHand);
  EXPECT_NEAR(m.auroc, 41.0 / 60, kHand);
  EXPECT_EQ(m.fpr95, 1.0);
  EXPECT_FALSE(m.tpr95_reached);
  EXPECT_NEAR(m.best_f1, 8.0 / 13, kHand);
  EXPECT_EQ(m.best_f1_threshold, 1.0);
  const PixelMetrics s = acc.metrics(Compat::Smiyc);
  EXPECT_EQ(s.curve_points, 5u);
  EXPECT_NEAR(s.ap, 235.0 / 504, kHand);
  EXPECT_NEAR(s.auroc, 77.0 / 120, kHand);
  EXPECT_EQ(s.fpr95, 1.0);
  EXPECT_FALSE(s.tpr95_reached);
  EXPECT_NEAR(s.best_f1, 8.0 / 13, kHand);  // at (4,3): 8 / (8 + 3 + 2)
  EXPECT_EQ(s.best_f1_threshold, 1.0);
}

// One binary frame alone: SMIYC equals exact (AP 0.75·0.75 + 0.25·0.4 = 0.6625, AUROC 19/24).
TEST(PixelMetrics, AllBinaryScoresOneFrame) {
  const PixelAccumulator acc = accumulate({{{1, 1, 1, 1, 0, 0, 0, 0, 0, 0}, {1, 1, 1, 0, 1, 0, 0, 0, 0, 0}}});
  for (Compat c : {Compat::Exact, Compat::Smiyc}) {
    const PixelMetrics m = acc.metrics(c);
    EXPECT_NEAR(m.ap, 0.6625, kHand) << compat_name(c);
    EXPECT_NEAR(m.auroc, 19.0 / 24, kHand) << compat_name(c);
    EXPECT_EQ(m.fpr95, 1.0) << compat_name(c);
  }
}

// A frame without positives only adds negatives: the pooled result equals that of one concatenated frame.
// Alone, it leaves AP / AUROC / FPR95 / F1 undefined (NaN).
TEST(PixelMetrics, FrameWithoutPositives) {
  const Frame none{{0.2f, 0.9f, 0.4f, 0.4f}, {0, 0, 255, 0}};
  const Frame some{{0.3f, 0.8f, 0.1f, 0.95f, 0.5f}, {1, 0, 0, 1, 0}};
  const PixelMetrics alone = accumulate({none}).metrics();
  EXPECT_EQ(alone.positives, 0u);
  EXPECT_EQ(alone.negatives, 3u);
  EXPECT_TRUE(std::isnan(alone.ap) && std::isnan(alone.auroc) && std::isnan(alone.fpr95) && std::isnan(alone.best_f1));
  EXPECT_TRUE(std::isnan(accumulate({none}).metrics(Compat::Smiyc).ap));

  Frame joined = none;
  joined.scores.insert(joined.scores.end(), some.scores.begin(), some.scores.end());
  joined.labels.insert(joined.labels.end(), some.labels.begin(), some.labels.end());
  const PixelMetrics two = accumulate({none, some}).metrics(), one = accumulate({joined}).metrics();
  EXPECT_EQ(two.positives, 2u);
  EXPECT_EQ(two.negatives, 6u);
  EXPECT_EQ(two.ap, one.ap);
  EXPECT_EQ(two.auroc, one.auroc);
  EXPECT_EQ(two.fpr95, one.fpr95);
  // Descending: .95 P, .9 N, .8 N, .5 N, .4 N, .3 P, .2 N, .1 N: AP = 1/2·1 + 1/2·2/6 = 2/3.
  EXPECT_NEAR(two.ap, 2.0 / 3, kHand);
}

// TPR reaches 0.95 only when every pixel is accepted: 9 of 10 positives at 0.9, one at the minimum 0 with 5 of 10
// negatives (the other 5 at 0.5). Points (9,0) (9,5) (10,10): FPR95 = 1, flagged; AP = 0.9·1 + 0.1·0.5 = 0.95.
// ood_metrics interpolates between (0.9, 0.5) and (1, 1): 0.5 + 5·0.05 = 0.75.
TEST(PixelMetrics, TprNeverReaches95) {
  Frame f;
  for (int i = 0; i < 9; ++i) f.scores.push_back(0.9f), f.labels.push_back(1);
  f.scores.push_back(0.0f), f.labels.push_back(1);
  for (int i = 0; i < 5; ++i) f.scores.push_back(0.5f), f.labels.push_back(0);
  for (int i = 0; i < 5; ++i) f.scores.push_back(0.0f), f.labels.push_back(0);
  const PixelAccumulator acc = accumulate({f});
  const PixelMetrics m = acc.metrics();
  EXPECT_EQ(m.fpr95, 1.0);
  EXPECT_FALSE(m.tpr95_reached);
  EXPECT_EQ(m.fpr95_threshold, 0.0);
  EXPECT_NEAR(m.ap, 0.95, kHand);
  EXPECT_NEAR(acc.metrics(Compat::OodMetrics).fpr95, 0.75, kHand);
  const PixelMetrics s = acc.metrics(Compat::Smiyc);
  EXPECT_EQ(s.fpr95, 1.0);
  EXPECT_FALSE(s.tpr95_reached);
}

// Equal scores in different frames are one curve point. A: .5 P, .5 N, .75 N; B: .5 P, .25 N, .5 N.
// Points (0,1) (2,3) (2,4): AP = 1·2/5 = 0.4; AUROC = 0.5·0.5 + 0.25·1 = 0.5; FPR95 = 3/4 at 0.5.
TEST(PixelMetrics, TiesAcrossFrames) {
  const PixelAccumulator acc = accumulate({{{0.5f, 0.5f, 0.75f}, {1, 0, 0}}, {{0.5f, 0.25f, 0.5f}, {1, 0, 0}}});
  const PixelMetrics m = acc.metrics();
  EXPECT_EQ(m.curve_points, 3u);
  EXPECT_NEAR(m.ap, 0.4, kHand);
  EXPECT_NEAR(m.auroc, 0.5, kHand);
  EXPECT_NEAR(m.fpr95, 0.75, kHand);
  EXPECT_TRUE(m.tpr95_reached);
  EXPECT_EQ(m.fpr95_threshold, 0.5);
}

// Scores are compared after rounding to float16: 0.50001 and 0.50002 both become 0.5 and tie; -0 ties with +0.
TEST(PixelMetrics, Float16RoundingTies) {
  const PixelAccumulator acc = accumulate({{{0.50001f, 0.50002f, -0.0f, 0.0f, 1e-9f}, {1, 0, 1, 0, 0}}});
  EXPECT_EQ(acc.metrics().curve_points, 2u);  // {0.5, 0}
  EXPECT_EQ(acc.count(true, f16_order_key(f32_to_f16(0.5f))), 1u);
  EXPECT_EQ(acc.count(false, f16_order_key(0)), 2u);
}

TEST(PixelMetrics, NanIsAnErrorNamingTheFrameAndChangesNothing) {
  PixelAccumulator acc(true);
  acc.add_frame(std::vector<float>{0.1f, 0.7f}, std::vector<uint8_t>{0, 1}, "first");
  const PixelMetrics before = acc.metrics(Compat::Smiyc);
  for (bool smiyc : {false, true}) {
    PixelAccumulator a(smiyc);
    a.add_frame(std::vector<float>{0.1f, 0.7f}, std::vector<uint8_t>{0, 1});
    try {
      a.add_frame(std::vector<float>{0.3f, NAN, 0.2f}, std::vector<uint8_t>{0, 1, 0}, "lost_and_found/0042");
      FAIL() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("lost_and_found/0042"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("pixel 1"), std::string::npos) << e.what();
    }
    EXPECT_EQ(a.frames(), 1);
    EXPECT_EQ(a.positives(), 1u);
    EXPECT_EQ(a.negatives(), 1u);
    if (smiyc) {
      EXPECT_EQ(a.metrics(Compat::Smiyc).curve_points, before.curve_points);
    }
  }
  // Without a name the error names the frame by its index; a NaN on a void pixel is ignored.
  PixelAccumulator b;
  b.add_frame(std::vector<float>{NAN, 0.5f}, std::vector<uint8_t>{255, 1});
  EXPECT_EQ(b.positives(), 1u);
  try {
    b.add_frame(std::vector<float>{0.5f, -NAN}, std::vector<uint8_t>{0, 0});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame #1"), std::string::npos) << e.what();
  }
}

TEST(PixelMetrics, BadInputIsAnError) {
  PixelAccumulator acc;
  EXPECT_THROW(acc.add_frame(std::vector<float>{0.1f, 0.2f}, std::vector<uint8_t>{0}), Error);
  EXPECT_THROW(acc.metrics(Compat::Smiyc), Error);  // built without SMIYC bins
  PixelAccumulator s(true);
  EXPECT_THROW(acc.merge(s), Error);
  EXPECT_THROW(s.add_frame(std::vector<float>{0.1f, INFINITY}, std::vector<uint8_t>{0, 1}), Error);  // SMIYC: finite
  acc.add_frame(std::vector<float>{0.1f, INFINITY}, std::vector<uint8_t>{0, 1});  // exact: +inf is a score
  EXPECT_EQ(acc.metrics().ap, 1.0);
}

// The pooled counts of one accumulator (as count() reads them) refill another exactly: the Python module's pickling.
TEST(PixelMetrics, AddCountsRefillsExactly) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  PixelAccumulator a;
  for (int f = 0; f < 3; ++f) {
    std::vector<float> scores(1000);
    std::vector<uint8_t> labels(1000);
    for (size_t i = 0; i < scores.size(); ++i) {
      scores[i] = u(rng);
      labels[i] = u(rng) < 0.1f ? 1 : (u(rng) < 0.05f ? 255 : 0);
    }
    a.add_frame(scores, labels);
  }
  std::vector<uint64_t> counts(2 * PixelAccumulator::kBins);
  for (size_t i = 0; i < counts.size(); ++i)
    counts[i] = a.count(i >= PixelAccumulator::kBins, static_cast<uint16_t>(i % PixelAccumulator::kBins));
  PixelAccumulator b;
  b.add_counts(counts, a.frames());
  EXPECT_EQ(b.frames(), 3);
  const PixelMetrics ma = a.metrics(), mb = b.metrics();
  EXPECT_EQ(ma.ap, mb.ap);
  EXPECT_EQ(ma.auroc, mb.auroc);
  EXPECT_EQ(ma.fpr95, mb.fpr95);
  EXPECT_EQ(ma.positives, mb.positives);
  EXPECT_THROW(b.add_counts(std::vector<uint64_t>(5), 1), Error);
  counts[0x0001] = 1;  // a NaN key (below -inf's)
  EXPECT_THROW(b.add_counts(counts, 1), Error);
  PixelAccumulator s(true);
  EXPECT_THROW(s.add_counts(std::vector<uint64_t>(2 * PixelAccumulator::kBins), 1), Error);
}

TEST(PixelMetrics, CompatNames) {
  for (Compat c : {Compat::Exact, Compat::OodMetrics, Compat::Smiyc}) EXPECT_EQ(compat_from_name(compat_name(c)), c);
  EXPECT_FALSE(compat_from_name("sklearn").has_value());
}

// Reference: numeric order of every non-NaN float16 value.
TEST(PixelMetrics, OrderKeyIsMonotone) {
  double prev = -INFINITY;
  int seen = 0;
  for (uint32_t key = f16_order_key(0xfc00); key <= f16_order_key(0x7c00); ++key) {
    const uint16_t bits = f16_from_order_key(static_cast<uint16_t>(key));
    const double v = f16_to_f32(bits);
    if (key == 0x7fff) continue;  // -0's slot: -0 shares +0's key
    ASSERT_FALSE(std::isnan(v)) << key;
    if (seen++) {
      ASSERT_GT(v, prev) << key;
    }
    ASSERT_EQ(f16_order_key(bits), key);
    prev = v;
  }
  EXPECT_EQ(seen, 63489);  // 2 * 31 * 1024 + 2 infinities - 1 (±0 merged)
  EXPECT_EQ(f16_order_key(0x8000), f16_order_key(0x0000));
}

// The vectorised kernel against the scalar one on float16 boundaries, specials and random floats.
TEST(PixelMetrics, SimdKernelMatchesScalar) {
  if (!detail::simd_available()) GTEST_SKIP() << "no AVX2 + F16C on this CPU";
  std::vector<float> s;
  for (uint32_t b = 0; b < 0x10000; ++b) {
    const float v = f16_to_f32(static_cast<uint16_t>(b));
    if (std::isnan(v)) continue;
    s.push_back(v);
    s.push_back(std::nextafter(v, INFINITY));
    s.push_back(std::nextafter(v, -INFINITY));
  }
  std::mt19937 rng(7);
  std::uniform_int_distribution<uint32_t> bits;
  for (int i = 0; i < 200000; ++i) {
    float v;
    const uint32_t u = bits(rng);
    std::memcpy(&v, &u, 4);
    if (!std::isnan(v)) s.push_back(v);
  }
  for (float v : {65519.0f, 65520.0f, 1e30f, -1e30f, 1e-30f, -1e-30f, 2.98e-8f, -2.98e-8f}) s.push_back(v);
  std::vector<uint8_t> l(s.size());
  for (size_t i = 0; i < l.size(); ++i) l[i] = static_cast<uint8_t>(i % 3 == 2 ? 255 : i % 2);
  for (size_t offset : {size_t{0}, size_t{3}}) {  // an unaligned start and a ragged tail
    std::vector<uint32_t> a(2 * PixelAccumulator::kBins + 1), b(a.size());
    detail::count_pixels(s.data() + offset, l.data() + offset, s.size() - offset, a.data(), false);
    detail::count_pixels(s.data() + offset, l.data() + offset, s.size() - offset, b.data(), true);
    ASSERT_EQ(a, b);
  }
}

// Counts are 64-bit: 2^33 pixels by merging copies.
TEST(PixelMetrics, CountsBeyond32Bits) {
  PixelAccumulator acc;
  std::vector<float> s(1 << 20);
  std::vector<uint8_t> l(1 << 20);
  for (size_t i = 0; i < s.size(); ++i) s[i] = static_cast<float>(i % 1000) / 1000, l[i] = i % 10 == 0;
  acc.add_frame(s, l);
  const PixelMetrics small = acc.metrics();
  for (int i = 0; i < 13; ++i) {
    const PixelAccumulator copy = acc;
    acc.merge(copy);
  }
  const PixelMetrics big = acc.metrics();
  EXPECT_EQ(big.positives + big.negatives, uint64_t{1} << 33);
  EXPECT_EQ(big.positives, small.positives << 13);
  EXPECT_NEAR(big.ap, small.ap, 1e-12);
  EXPECT_NEAR(big.auroc, small.auroc, 1e-12);
  EXPECT_EQ(big.fpr95, small.fpr95);
}

// ---------------------------------------------------------------- fixtures (scripts/make_metrics_fixtures.py)
nlohmann::json expected() {
  const std::vector<unsigned char> text = test::read_file(test::fixture("metrics/expected.json"));
  return nlohmann::json::parse(text.begin(), text.end());
}

std::vector<Frame> load_frames(const nlohmann::json& ds) {
  const std::string name = ds["name"];
  const std::vector<unsigned char> sb = test::read_file(test::fixture("metrics/" + name + ".f32"));
  const std::vector<unsigned char> lb = test::read_file(test::fixture("metrics/" + name + ".u8"));
  std::vector<Frame> frames;
  size_t at = 0;
  for (const auto& f : ds["frames"]) {
    const size_t n = f["height"].get<size_t>() * f["width"].get<size_t>();
    Frame fr;
    fr.scores.resize(n);
    EXPECT_LE((at + n) * 4, sb.size());
    std::memcpy(fr.scores.data(), sb.data() + at * 4, n * 4);  // little-endian float32, as the host
    fr.labels.assign(lb.begin() + static_cast<ptrdiff_t>(at), lb.begin() + static_cast<ptrdiff_t>(at + n));
    at += n;
    frames.push_back(std::move(fr));
  }
  EXPECT_EQ(at * 4, sb.size());
  EXPECT_EQ(at, lb.size());
  return frames;
}

// Exact vs scikit-learn average_precision_score / roc_auc_score to 1e-9; FPR95, F1 and thresholds vs the script's
// NumPy curve (same rationals, 1e-12). ood_metrics vs the package to 1e-9. SMIYC vs the script's NumPy re-run of
// PixBinaryClass (checked bit-exact against the SMIYC code under numpy 1.23.3): values 1e-12, thresholds exact.
TEST(PixelMetricsFixtures, MatchReferences) {
  const nlohmann::json doc = expected();
  ASSERT_GE(doc["pixel"].size(), 8u);
  for (const auto& ds : doc["pixel"]) {
    const std::string name = ds["name"];
    SCOPED_TRACE(name);
    const std::vector<Frame> frames = load_frames(ds);
    const PixelAccumulator acc = accumulate(frames);
    // Split across two accumulators and merged: identical (frame order kept).
    PixelAccumulator first(true), second(true);
    for (size_t i = 0; i < frames.size(); ++i)
      (i < frames.size() / 2 ? first : second).add_frame(frames[i].scores, frames[i].labels);
    first.merge(second);

    const auto& ex = ds["exact"];
    for (const PixelAccumulator* a : {&acc, static_cast<const PixelAccumulator*>(&first)}) {
      const PixelMetrics m = a->metrics();
      EXPECT_EQ(m.positives, ex["positives"].get<uint64_t>());
      EXPECT_EQ(m.negatives, ex["negatives"].get<uint64_t>());
      EXPECT_EQ(m.curve_points, ex["curve_points"].get<size_t>());
      EXPECT_NEAR(m.ap, ex["ap"].get<double>(), 1e-9);
      EXPECT_NEAR(m.auroc, ex["auroc"].get<double>(), 1e-9);
      EXPECT_NEAR(m.fpr95, ex["fpr95"].get<double>(), 1e-12);
      EXPECT_EQ(m.fpr95_threshold, ex["fpr95_threshold"].get<double>());
      EXPECT_EQ(m.tpr95_reached, ex["tpr95_reached"].get<bool>());
      EXPECT_NEAR(m.best_f1, ex["best_f1"].get<double>(), 1e-12);
      EXPECT_EQ(m.best_f1_threshold, ex["best_f1_threshold"].get<double>());

      const auto& oo = ds["ood_metrics"];
      const PixelMetrics o = a->metrics(Compat::OodMetrics);
      EXPECT_NEAR(o.ap, oo["ap"].get<double>(), 1e-9);
      EXPECT_NEAR(o.auroc, oo["auroc"].get<double>(), 1e-9);
      EXPECT_NEAR(o.fpr95, oo["fpr95"].get<double>(), 1e-9);

      const auto& sm = ds["smiyc"];
      const PixelMetrics s = a->metrics(Compat::Smiyc);
      EXPECT_EQ(s.curve_points, sm["curve_points"].get<size_t>());
      EXPECT_NEAR(s.ap, sm["ap"].get<double>(), 1e-12);
      EXPECT_NEAR(s.auroc, sm["auroc"].get<double>(), 1e-12);
      EXPECT_NEAR(s.fpr95, sm["fpr95"].get<double>(), 1e-12);
      EXPECT_EQ(s.fpr95_threshold, sm["fpr95_threshold"].get<double>());
      EXPECT_EQ(s.tpr95_reached, sm["tpr95_reached"].get<bool>());
      EXPECT_NEAR(s.best_f1, sm["best_f1"].get<double>(), 1e-12);
      EXPECT_EQ(s.best_f1_threshold, sm["best_f1_threshold"].get<double>());
    }
  }
}

// numpy 1.23's argsort order, ties included (the script's port, checked against numpy 1.23.3 itself).
TEST(PixelMetricsFixtures, NumpyArgsortOrder) {
  const nlohmann::json doc = expected();
  ASSERT_FALSE(doc["argsort"].empty());
  for (const auto& a : doc["argsort"]) {
    const std::vector<double> v = a["values"];
    EXPECT_EQ(detail::numpy_argsort(v), a["quicksort"].get<std::vector<uint32_t>>()) << v.size();
    EXPECT_EQ(detail::numpy_heapsort(v), a["heapsort"].get<std::vector<uint32_t>>()) << v.size();
  }
}

}  // namespace
}  // namespace pixood::eval
