// SMIYC segment metrics: thresholding, 8-connected components, size filters, sIoU / PPV per component, F1 over τ.
#include "eval/segment_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>
#include <unordered_map>

#include "core/check.h"
#include "core/half.h"
#include "eval/pixel_metrics.h"

namespace pixood::eval {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

int32_t find_root(std::vector<int32_t>& parent, int32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];  // path halving
    x = parent[x];
  }
  return x;
}

void unite(std::vector<int32_t>& parent, int32_t a, int32_t b) {
  a = find_root(parent, a);
  b = find_root(parent, b);
  if (a < b) std::swap(a, b);
  parent[a] = b;  // the smaller root survives
}

// Nearest float16 to a double, ties to even (numpy's float64 -> float16 cast).
uint16_t f64_to_f16(double d) {
  if (std::isnan(d)) return 0x7e00;
  if (std::fabs(d) >= 65520.0) return d > 0 ? 0x7c00 : 0xfc00;
  const uint16_t key = f16_order_key(f32_to_f16(static_cast<float>(d)));
  uint16_t best = f16_from_order_key(key);
  double best_dist = std::fabs(f16_to_f32(best) - d);
  for (int delta : {-1, 1}) {
    const uint16_t h = f16_from_order_key(static_cast<uint16_t>(key + delta));
    const double v = f16_to_f32(h);
    if (std::isnan(v)) continue;
    const double dist = std::fabs(v - d);
    if (dist < best_dist || (dist == best_dist && (h & 1u) == 0 && (best & 1u) != 0)) {
      best = h;
      best_dist = dist;
    }
  }
  return best;
}

std::string frame_name(std::string_view frame) { return frame.empty() ? std::string("frame") : std::string(frame); }

}  // namespace

int32_t label_components(std::span<const uint8_t> mask, int64_t height, int64_t width, std::span<int32_t> labels) {
  PIXOOD_CHECK(height >= 0 && width >= 0, "label_components: bad shape [{}, {}]", height, width);
  const size_t n = static_cast<size_t>(height) * static_cast<size_t>(width);
  PIXOOD_CHECK(mask.size() == n && labels.size() == n, "label_components: {} mask and {} label pixels for [{}, {}]",
               mask.size(), labels.size(), height, width);
  std::vector<int32_t> parent = {0};
  // Pass 1: provisional labels from the already visited neighbours W, NW, N, NE.
  for (int64_t y = 0; y < height; ++y) {
    for (int64_t x = 0; x < width; ++x) {
      const size_t i = static_cast<size_t>(y * width + x);
      if (!mask[i]) {
        labels[i] = 0;
        continue;
      }
      const int32_t w = x > 0 ? labels[i - 1] : 0;
      const int32_t nw = y > 0 && x > 0 ? labels[i - width - 1] : 0;
      const int32_t no = y > 0 ? labels[i - width] : 0;
      const int32_t ne = y > 0 && x + 1 < width ? labels[i - width + 1] : 0;
      int32_t l;
      if (no) {  // N touches NW, NE and W, so they are already joined to it
        l = no;
      } else if (w) {
        l = w;
        if (ne) unite(parent, w, ne);
      } else if (nw) {
        l = nw;
        if (ne) unite(parent, nw, ne);
      } else if (ne) {
        l = ne;
      } else {
        PIXOOD_CHECK(parent.size() < static_cast<size_t>(std::numeric_limits<int32_t>::max()),
                     "label_components: too many components");
        l = static_cast<int32_t>(parent.size());
        parent.push_back(l);
      }
      labels[i] = l;
    }
  }
  // Pass 2: roots to 1..count in raster order of first appearance.
  std::vector<int32_t> compact(parent.size(), 0);
  int32_t count = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!labels[i]) continue;
    const int32_t r = find_root(parent, labels[i]);
    if (!compact[r]) compact[r] = ++count;
    labels[i] = compact[r];
  }
  return count;
}

SegmentConfig SegmentConfig::anomaly_track(double threshold) { return {threshold, 500, 100, true}; }
SegmentConfig SegmentConfig::obstacle_track(double threshold) { return {threshold, 50, 10, true}; }
SegmentConfig SegmentConfig::of_track(Track track, double threshold) {
  return track == Track::Anomaly ? anomaly_track(threshold) : obstacle_track(threshold);
}

std::string_view track_name(Track track) { return track == Track::Anomaly ? "anomaly" : "obstacle"; }

Track parse_track(std::string_view name) {
  if (name == "anomaly") return Track::Anomaly;
  if (name == "obstacle") return Track::Obstacle;
  fail("'{}' is not anomaly or obstacle", name);
}

std::array<double, kSiouThresholds> siou_thresholds() {
  std::array<double, kSiouThresholds> t{};
  const double step = (0.75 - 0.25) / (kSiouThresholds - 1);
  for (int k = 0; k < kSiouThresholds; ++k) t[k] = k * step + 0.25;
  t[kSiouThresholds - 1] = 0.75;
  return t;
}

// SMIYC `default_instancer` + `segment_metrics`. Its size loops also visit label 0: a frame with fewer than
// min_instance_size non-anomaly pixels therefore has all of them voided, which is reproduced here.
FrameSegments evaluate_segments(std::span<const float> scores, std::span<const uint8_t> labels, int64_t height,
                                int64_t width, const SegmentConfig& config, std::string_view frame) {
  PIXOOD_CHECK(height >= 0 && width >= 0, "{}: bad shape [{}, {}]", frame_name(frame), height, width);
  const size_t n = static_cast<size_t>(height) * static_cast<size_t>(width);
  PIXOOD_CHECK(scores.size() == n && labels.size() == n, "{}: {} scores and {} labels for a [{}, {}] frame",
               frame_name(frame), scores.size(), labels.size(), height, width);

  std::vector<uint8_t> gt(n), pred(n);
  const float thr16 = f16_to_f32(f64_to_f16(config.threshold));
  for (size_t i = 0; i < n; ++i) {
    const bool void_px = labels[i] > 1;
    PIXOOD_CHECK(void_px || !std::isnan(scores[i]), "{}: score of pixel {} is NaN", frame_name(frame), i);
    const bool above = config.quantize_f16 ? f16_to_f32(f32_to_f16(scores[i])) > thr16
                                           : static_cast<double>(scores[i]) > config.threshold;
    gt[i] = labels[i] == 1;
    pred[i] = above && !void_px;
  }
  std::vector<int32_t> inst(n), seg(n);
  const int32_t n_inst = label_components(gt, height, width, inst);
  const int32_t n_seg = label_components(pred, height, width, seg);
  gt = {};
  pred = {};

  std::vector<int64_t> inst_size(n_inst + 1, 0), seg_size(n_seg + 1, 0);
  for (size_t i = 0; i < n; ++i) {
    ++inst_size[inst[i]];
    ++seg_size[seg[i]];
  }
  std::vector<uint8_t> seg_kept(n_seg + 1), inst_void(n_inst + 1);
  for (int32_t j = 1; j <= n_seg; ++j) seg_kept[j] = seg_size[j] >= config.min_segment_size;
  for (int32_t k = 0; k <= n_inst; ++k) inst_void[k] = inst_size[k] < config.min_instance_size;

  // ROI areas and instance × segment overlaps.
  std::vector<int64_t> inst_area(n_inst + 1, 0), seg_area(n_seg + 1, 0);
  std::unordered_map<uint64_t, int64_t> overlap;
  uint64_t run_key = 0;
  int64_t run = 0;
  for (size_t i = 0; i < n; ++i) {
    if (labels[i] > 1 || inst_void[inst[i]]) continue;
    const int32_t k = inst[i], j = seg_kept[seg[i]] ? seg[i] : 0;
    ++inst_area[k];
    ++seg_area[j];
    if (k == 0 || j == 0) continue;
    const uint64_t key = (static_cast<uint64_t>(k) << 32) | static_cast<uint32_t>(j);
    if (key != run_key && run > 0) {
      overlap[run_key] += run;
      run = 0;
    }
    run_key = key;
    ++run;
  }
  if (run > 0) overlap[run_key] += run;

  std::vector<std::tuple<int32_t, int32_t, int64_t>> pairs;  // (instance, segment, pixels)
  pairs.reserve(overlap.size());
  for (const auto& [key, count] : overlap)
    pairs.emplace_back(static_cast<int32_t>(key >> 32), static_cast<int32_t>(key & 0xffffffffu), count);
  std::sort(pairs.begin(), pairs.end());
  std::vector<int64_t> inst_covered(n_inst + 1, 0), seg_on_inst(n_seg + 1, 0);
  for (const auto& [k, j, c] : pairs) {
    inst_covered[k] += c;
    seg_on_inst[j] += c;
  }
  // Per instance: |K̂(k)| and |A(k)|; per segment: |G(k̂)| and the pixels of G on other segments.
  std::vector<int64_t> khat_area(n_inst + 1, 0), adjust_gt(n_inst + 1, 0);
  std::vector<int64_t> g_area(n_seg + 1, 0), adjust_pred(n_seg + 1, 0);
  for (const auto& [k, j, c] : pairs) {
    khat_area[k] += seg_area[j];
    adjust_gt[k] += seg_on_inst[j] - c;
    g_area[j] += inst_area[k];
    adjust_pred[j] += inst_covered[k] - c;
  }

  FrameSegments out;
  for (int32_t k = 1; k <= n_inst; ++k) {
    if (inst_area[k] == 0) continue;
    const int64_t inter = inst_covered[k];
    const int64_t uni = khat_area[k] + inst_area[k] - inter - adjust_gt[k];
    out.siou_gt.push_back(static_cast<double>(inter) / static_cast<double>(uni));
    out.size_gt.push_back(inst_area[k]);
  }
  for (int32_t j = 1; j <= n_seg; ++j) {
    if (seg_area[j] == 0) continue;
    const int64_t inter = seg_on_inst[j];
    const int64_t uni = g_area[j] + seg_area[j] - inter - adjust_pred[j];
    out.siou_pred.push_back(static_cast<double>(inter) / static_cast<double>(uni));
    out.precision_pred.push_back(static_cast<double>(inter) / static_cast<double>(seg_area[j]));
    out.size_pred.push_back(seg_area[j]);
  }
  return out;
}

void SegmentAccumulator::add_frame(std::span<const float> scores, std::span<const uint8_t> labels, int64_t height,
                                   int64_t width, std::string_view frame) {
  const std::string name = frame.empty() ? fmt::format("frame #{}", frames_) : std::string(frame);
  add(evaluate_segments(scores, labels, height, width, config_, name));
}

void SegmentAccumulator::add(const FrameSegments& f) {
  const auto taus = siou_thresholds();
  for (int t = 0; t < kSiouThresholds; ++t) {
    for (double s : f.siou_gt) (s >= taus[t] ? tp_ : fn_)[t] += 1;
    for (double p : f.precision_pred) fp_[t] += p < taus[t];
  }
  for (double s : f.siou_gt) siou_gt_sum_ += s;
  for (double s : f.siou_pred) siou_pred_sum_ += s;
  for (double p : f.precision_pred) ppv_sum_ += p;
  gt_count_ += static_cast<int64_t>(f.siou_gt.size());
  pred_count_ += static_cast<int64_t>(f.precision_pred.size());
  ++frames_;
}

void SegmentAccumulator::merge(const SegmentAccumulator& o) {
  for (int t = 0; t < kSiouThresholds; ++t) {
    tp_[t] += o.tp_[t];
    fn_[t] += o.fn_[t];
    fp_[t] += o.fp_[t];
  }
  siou_gt_sum_ += o.siou_gt_sum_;
  siou_pred_sum_ += o.siou_pred_sum_;
  ppv_sum_ += o.ppv_sum_;
  gt_count_ += o.gt_count_;
  pred_count_ += o.pred_count_;
  frames_ += o.frames_;
}

SegmentMetrics SegmentAccumulator::metrics() const {
  SegmentMetrics m;
  m.tp = tp_;
  m.fn = fn_;
  m.fp = fp_;
  m.gt_instances = gt_count_;
  m.pred_segments = pred_count_;
  m.frames = frames_;
  for (int t = 0; t < kSiouThresholds; ++t) {
    const int64_t den = 2 * tp_[t] + fn_[t] + fp_[t];
    m.f1[t] = den > 0 ? 2.0 * static_cast<double>(tp_[t]) / static_cast<double>(den) : kNaN;
    m.mean_f1 += m.f1[t];
    m.mean_tp += static_cast<double>(tp_[t]);
    m.mean_fn += static_cast<double>(fn_[t]);
    m.mean_fp += static_cast<double>(fp_[t]);
  }
  m.mean_f1 /= kSiouThresholds;
  m.mean_tp /= kSiouThresholds;
  m.mean_fn /= kSiouThresholds;
  m.mean_fp /= kSiouThresholds;
  m.siou_gt = gt_count_ > 0 ? siou_gt_sum_ / static_cast<double>(gt_count_) : kNaN;
  m.siou_pred = pred_count_ > 0 ? siou_pred_sum_ / static_cast<double>(pred_count_) : kNaN;
  m.ppv = pred_count_ > 0 ? ppv_sum_ / static_cast<double>(pred_count_) : kNaN;
  return m;
}

}  // namespace pixood::eval
