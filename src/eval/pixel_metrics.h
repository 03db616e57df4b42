// Pixel-level anomaly metrics over a dataset's pooled pixels: AP, AUROC, FPR@95TPR, best F1 (docs/ground-truth.md).
#pragma once
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace pixood::eval {

// Which published computation the numbers reproduce.
//   Exact:      sklearn `average_precision_score` / `roc_auc_score`, FPR at the first curve point with TPR >= 0.95
//               (Fishyscapes `eval.py`), all over the float16-rounded scores. The curve has a point per distinct
//               score (`roc_curve(drop_intermediate=False)`; the default could skip a collinear FPR95 point).
//   OodMetrics: the `ood_metrics` package: AP = trapezoid `auc(recall, precision)`, FPR95 = `np.interp(0.95, tpr, fpr)`.
//   Smiyc:      the SMIYC leaderboard `PixBinaryClass` (768 per-frame "percentiles" bins, pooled, step-sum AP).
enum class Compat : uint8_t { Exact, OodMetrics, Smiyc };
std::string_view compat_name(Compat compat);  // "exact", "ood_metrics", "smiyc"
std::optional<Compat> compat_from_name(std::string_view name);
// compat_from_name or an Error "'x' is not exact, smiyc or ood_metrics".
Compat parse_compat(std::string_view name);

// Metrics of one pooled curve. Rates and AP are fractions in [0, 1]; thresholds are scores (a pixel is positive when
// score >= threshold). Quantities that need positives (AP, F1) or both classes (AUROC, FPR95) are NaN without them.
struct PixelMetrics {
  Compat compat = Compat::Exact;
  uint64_t positives = 0;  // valid pixels labelled 1
  uint64_t negatives = 0;  // valid pixels labelled 0
  double ap = 0;
  double auroc = 0;
  double fpr95 = 0;
  // False when only the threshold that accepts every valid pixel reaches TPR >= 0.95 (then fpr95 = 1).
  bool tpr95_reached = false;
  double fpr95_threshold = 0;  // threshold of the first curve point with TPR >= 0.95
  double best_f1 = 0;          // max over curve points of 2TP / (2TP + FP + FN)
  double best_f1_threshold = 0;
  size_t curve_points = 0;  // points of the curve the numbers were computed on
};

// Accumulates valid pixels of any number of frames for the metrics above.
//
// Exact and OodMetrics are exact over the float16-rounded scores: two 2^16-bin histograms (positives, negatives)
// indexed by the float16 bit pattern in numeric order, 64-bit counts. The results equal scikit-learn's on the same
// pixels whenever the scores are representable in float16 (otherwise: on their float16 roundings, so scores that
// round to the same float16 tie); -0 counts as +0, scores beyond ±65504 become ±inf. Memory: 1.5 MiB.
// With `smiyc_bins` the accumulator also keeps the SMIYC per-frame bins: at most 769 (threshold, ΔTP, ΔFP) entries
// of 24 bytes per frame, needed for Compat::Smiyc.
//
// Labels: 0 = negative, 1 = positive, anything else is ignored (void). A NaN score on a valid pixel is an Error
// naming the frame, and leaves the accumulator as it was. Not thread-safe: use one accumulator per thread, then
// merge; merge appends the other's frames after this one's (SMIYC tie order follows frame order).
class PixelAccumulator {
 public:
  static constexpr size_t kBins = size_t{1} << 16;

  explicit PixelAccumulator(bool smiyc_bins = false);

  // scores[i] and labels[i] describe pixel i; `frame` names the frame in errors (default: its index).
  void add_frame(std::span<const float> scores, std::span<const uint8_t> labels, std::string_view frame = {});
  void merge(const PixelAccumulator& other);
  // Adds pooled counts [2 * kBins] (negatives then positives, by order key, as count() reads them) of `frames`
  // frames: how an accumulator travels between processes (the Python module's pickling). Not with SMIYC bins (their
  // per-frame entries are not in the counts); counts on NaN keys are an Error.
  void add_counts(std::span<const uint64_t> counts, int64_t frames);

  bool smiyc_bins() const { return smiyc_; }
  int64_t frames() const { return frames_; }
  uint64_t positives() const;
  uint64_t negatives() const;
  // Valid pixels whose float16 score has order key `key` (see f16_order_key).
  uint64_t count(bool positive, uint16_t key) const;

  // Compat::Smiyc needs smiyc_bins (an Error otherwise).
  PixelMetrics metrics(Compat compat = Compat::Exact) const;

 private:
  struct SmiycBin {
    double threshold;  // lower edge of the bin
    uint64_t positives;
    uint64_t negatives;
  };
  std::string frame_label(std::string_view frame) const;
  void flush_pending();
  void rollback(std::span<const float> scores, std::span<const uint8_t> labels);
  void add_smiyc_frame(const uint32_t* frame_hist, std::string_view frame);
  PixelMetrics smiyc_metrics() const;

  bool smiyc_ = false;
  int64_t frames_ = 0;
  std::vector<uint64_t> total_;    // [2, kBins]: negatives then positives
  std::vector<uint32_t> pending_;  // [2 * kBins + 1]: recent counts, the last entry absorbs void pixels
  uint64_t pending_pixels_ = 0;    // pixels counted into pending_ since the last flush
  std::vector<uint32_t> frame_hist_;  // SMIYC only: this frame's counts, same layout as pending_
  std::vector<SmiycBin> smiyc_bins_;  // SMIYC only: every frame's bins, frame after frame
};

// Numeric order of float16 bit patterns: for non-NaN a, b: a < b <=> key(a) < key(b), a == b <=> key(a) == key(b)
// (-0 shares +0's key). NaNs map to the keys below -inf's and above +inf's.
uint16_t f16_order_key(uint16_t half_bits);
uint16_t f16_from_order_key(uint16_t key);

namespace detail {
// Adds each pixel to hist[(label << 16) | f16_order_key(score)] when label < 2, else to hist[2 << 16]. Vectorised
// (AVX2 + F16C) when the CPU has it, unless force_scalar.
void count_pixels(const float* scores, const uint8_t* labels, size_t n, uint32_t* hist, bool force_scalar = false);
bool simd_available();
// np.argsort(values) of numpy < 1.25 (kind "quicksort", float64, no NaN), ties included, and its heapsort
// fallback (= kind "heapsort"). SMIYC's curve depends on the order of equal thresholds.
std::vector<uint32_t> numpy_argsort(std::span<const double> values);
std::vector<uint32_t> numpy_heapsort(std::span<const double> values);
}  // namespace detail

}  // namespace pixood::eval
