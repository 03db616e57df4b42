// SMIYC segment metrics (sIoU, PPV, F1 over 11 sIoU thresholds), an 8-connected labeller (docs/ground-truth.md).
#pragma once
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace pixood::eval {

// Labels 8-connected components of the non-zero pixels of a row-major [height, width] mask (two-pass union-find).
// Writes 1..count in order of each component's first pixel in raster order (0 = background) and returns count.
int32_t label_components(std::span<const uint8_t> mask, int64_t height, int64_t width, std::span<int32_t> labels);

// SMIYC's segment size filters: SegEval-AnomalyTrack and SegEval-ObstacleTrack.
enum class Track : uint8_t { Anomaly, Obstacle };
std::string_view track_name(Track track);  // "anomaly", "obstacle"
Track parse_track(std::string_view name);  // an Error "'x' is not anomaly or obstacle" otherwise

struct SegmentConfig {
  // A pixel is predicted anomalous when score > threshold (strict). With quantize_f16 (SMIYC: stored float16
  // predictions compared as numpy 1.23 does) both the score and the threshold are rounded to float16 first.
  double threshold = 0.5;
  int64_t min_segment_size = 0;   // predicted components with fewer pixels are deleted (SMIYC thresh_segsize)
  int64_t min_instance_size = 0;  // GT components with fewer pixels become void (SMIYC thresh_instsize)
  bool quantize_f16 = true;

  static SegmentConfig anomaly_track(double threshold);   // SegEval-AnomalyTrack: 500, 100
  static SegmentConfig obstacle_track(double threshold);  // SegEval-ObstacleTrack: 50, 10
  static SegmentConfig of_track(Track track, double threshold);
};

inline constexpr int kSiouThresholds = 11;
// τ = 0.25, 0.30, ..., 0.75, as numpy.linspace(0.25, 0.75, 11) computes them.
std::array<double, kSiouThresholds> siou_thresholds();

// One frame's components after the size filters, restricted to the ROI; areas are ROI pixel counts.
struct FrameSegments {
  std::vector<double> siou_gt;         // per GT instance k: |k ∩ K̂(k)| / |(k ∪ K̂(k)) \ A(k)|
  std::vector<int64_t> size_gt;        // per GT instance: its area
  std::vector<double> siou_pred;       // per predicted segment, the same with the roles swapped
  std::vector<double> precision_pred;  // per predicted segment k̂: PPV = |k̂ ∩ G(k̂)| / |k̂|
  std::vector<int64_t> size_pred;      // per predicted segment: its area
};

// Labels: 0 = in-distribution, 1 = anomaly, anything else = void. A NaN score outside the void is an Error naming
// the frame. Memory: about 12 bytes per pixel while the frame is evaluated.
FrameSegments evaluate_segments(std::span<const float> scores, std::span<const uint8_t> labels, int64_t height,
                                int64_t width, const SegmentConfig& config, std::string_view frame = {});

// Dataset-level values: counts summed over frames, means weighted by component (not by frame). NaN where a
// denominator is 0 (no GT instance, no predicted segment, or neither at a threshold).
struct SegmentMetrics {
  std::array<int64_t, kSiouThresholds> tp{}, fn{}, fp{};  // GT instances with sIoU >= τ / < τ; segments with PPV < τ
  std::array<double, kSiouThresholds> f1{};               // 2TP / (2TP + FN + FP)
  double mean_f1 = 0;                                     // mean of the 11 F1 values
  double mean_tp = 0, mean_fn = 0, mean_fp = 0;           // counts averaged over the 11 thresholds
  double siou_gt = 0;    // mean sIoU over every GT instance of the dataset ("sIoU gt")
  double siou_pred = 0;  // mean sIoU over every predicted segment
  double ppv = 0;        // mean PPV over every predicted segment ("PPV", prec_pred)
  int64_t gt_instances = 0;
  int64_t pred_segments = 0;
  int64_t frames = 0;
};

// Sums per-frame results; O(1) memory. Not thread-safe: one per thread, then merge.
class SegmentAccumulator {
 public:
  explicit SegmentAccumulator(SegmentConfig config) : config_(config) {}
  const SegmentConfig& config() const { return config_; }

  void add_frame(std::span<const float> scores, std::span<const uint8_t> labels, int64_t height, int64_t width,
                 std::string_view frame = {});
  void add(const FrameSegments& frame);
  void merge(const SegmentAccumulator& other);
  SegmentMetrics metrics() const;

 private:
  SegmentConfig config_;
  std::array<int64_t, kSiouThresholds> tp_{}, fn_{}, fp_{};
  double siou_gt_sum_ = 0, siou_pred_sum_ = 0, ppv_sum_ = 0;
  int64_t gt_count_ = 0, pred_count_ = 0, frames_ = 0;
};

}  // namespace pixood::eval
