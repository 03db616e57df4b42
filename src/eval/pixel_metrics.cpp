// Pixel metrics: float16 histogram accumulation (vectorised) and the exact, ood_metrics and SMIYC curves built from it.
#include "eval/pixel_metrics.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define PIXOOD_EVAL_X86 1
#endif

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numeric>

#include <hwy/targets.h>

#include "core/check.h"
#include "core/half.h"

namespace pixood::eval {

namespace {

constexpr size_t kBins = PixelAccumulator::kBins;
constexpr uint32_t kVoidSlot = 2u << 16;  // index of the void counter in a [2 * kBins + 1] histogram
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTpr = 0.95;
__extension__ typedef unsigned __int128 U128;

inline uint32_t pixel_index(float score, uint8_t label) {
  const uint32_t key = f16_order_key(f32_to_f16(score));
  return label < 2 ? (static_cast<uint32_t>(label) << 16) | key : kVoidSlot;
}

void count_scalar(const float* scores, const uint8_t* labels, size_t n, uint32_t* hist) {
  for (size_t i = 0; i < n; ++i) ++hist[pixel_index(scores[i], labels[i])];
}

#ifdef PIXOOD_EVAL_X86
// Converts 8 pixels per step with F16C and computes their histogram indices with AVX2 into a small buffer, then
// increments without branches (void pixels land in the void slot).
__attribute__((target("avx2,f16c"))) void count_avx2(const float* scores, const uint8_t* labels, size_t n,
                                                      uint32_t* hist) {
  constexpr size_t kChunk = 512;
  alignas(32) uint32_t index[kChunk];
  const __m128i sign = _mm_set1_epi16(static_cast<short>(0x8000));
  const __m256i two = _mm256_set1_epi32(2);
  const __m256i void_slot = _mm256_set1_epi32(static_cast<int>(kVoidSlot));
  size_t i = 0;
  while (n - i >= 8) {
    const size_t len = std::min(kChunk, (n - i) & ~size_t{7});
    for (size_t k = 0; k < len; k += 8) {
      __m128i h = _mm256_cvtps_ph(_mm256_loadu_ps(scores + i + k), _MM_FROUND_TO_NEAREST_INT);
      h = _mm_andnot_si128(_mm_cmpeq_epi16(h, sign), h);  // -0 -> +0
      const __m128i key = _mm_xor_si128(h, _mm_or_si128(_mm_srai_epi16(h, 15), sign));
      const __m256i label =
          _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(labels + i + k)));
      const __m256i valid = _mm256_cmpgt_epi32(two, label);
      const __m256i slot = _mm256_or_si256(_mm256_slli_epi32(label, 16), _mm256_cvtepu16_epi32(key));
      _mm256_store_si256(reinterpret_cast<__m256i*>(index + k), _mm256_blendv_epi8(void_slot, slot, valid));
    }
    for (size_t k = 0; k < len; ++k) ++hist[index[k]];
    i += len;
  }
  count_scalar(scores + i, labels + i, n - i, hist);
}
#endif

bool cpu_has_avx2_f16c() {
#ifdef PIXOOD_EVAL_X86
  // Highway's AVX2 target implies F16C (clang 14's __builtin_cpu_supports does not know "f16c").
  static const bool has = (hwy::SupportedTargets() & HWY_AVX2) != 0;
  return has;
#else
  return false;
#endif
}

double key_value(uint32_t key) { return f16_to_f32(f16_from_order_key(static_cast<uint16_t>(key))); }

// Emulates numpy's float16 scalar subtraction (computed in float32, rounded to float16).
double f16_subtract(double b, double a) {
  return f16_to_f32(f32_to_f16(static_cast<float>(b) - static_cast<float>(a)));
}

// One point per distinct score, highest score first (sklearn `_binary_clf_curve`).
struct ExactCurve {
  std::vector<uint64_t> tp, fp;
  std::vector<double> threshold;
};

ExactCurve exact_curve(const PixelAccumulator& acc) {
  ExactCurve c;
  uint64_t tp = 0, fp = 0;
  for (size_t k = kBins; k-- > 0;) {
    const uint64_t p = acc.count(true, static_cast<uint16_t>(k));
    const uint64_t n = acc.count(false, static_cast<uint16_t>(k));
    if (p + n == 0) continue;
    tp += p;
    fp += n;
    c.tp.push_back(tp);
    c.fp.push_back(fp);
    c.threshold.push_back(key_value(static_cast<uint32_t>(k)));
  }
  return c;
}

// FPR at the first point with TPR >= 0.95, its threshold, and the best F1 on a curve given as cumulative counts.
void fill_fpr95_and_f1(PixelMetrics& m, std::span<const uint64_t> tp, std::span<const uint64_t> fp,
                       std::span<const double> threshold) {
  const double P = static_cast<double>(m.positives), N = static_cast<double>(m.negatives);
  m.fpr95 = m.fpr95_threshold = kNaN;
  m.tpr95_reached = false;
  if (m.positives > 0 && m.negatives > 0) {
    for (size_t i = 0; i < tp.size(); ++i) {
      if (static_cast<double>(tp[i]) / P >= kTpr) {
        m.fpr95 = static_cast<double>(fp[i]) / N;
        m.fpr95_threshold = threshold[i];
        m.tpr95_reached = !(tp[i] == m.positives && fp[i] == m.negatives);
        break;
      }
    }
  }
  m.best_f1 = m.best_f1_threshold = kNaN;
  if (m.positives > 0) {
    for (size_t i = 0; i < tp.size(); ++i) {
      const double t = static_cast<double>(tp[i]);
      const double f1 = 2 * t / (2 * t + static_cast<double>(fp[i]) + (P - t));
      if (std::isnan(m.best_f1) || f1 > m.best_f1) {
        m.best_f1 = f1;
        m.best_f1_threshold = threshold[i];
      }
    }
  }
}

// Trapezoid area under TPR(FPR) from (0, 0), in 128-bit integers so that it is exact up to the final division.
double roc_area(std::span<const uint64_t> tp, std::span<const uint64_t> fp, uint64_t P, uint64_t N) {
  U128 twice = 0;
  uint64_t tp_prev = 0, fp_prev = 0;
  for (size_t i = 0; i < tp.size(); ++i) {
    twice += static_cast<U128>(fp[i] - fp_prev) * (tp[i] + tp_prev);
    tp_prev = tp[i];
    fp_prev = fp[i];
  }
  return static_cast<double>(static_cast<long double>(twice) / (2.0L * P * N));
}

// numpy.quantile(values, linspace(0, 1, m)) (method "linear", numpy 1.23) of one class's float16 scores, given as
// ascending distinct keys with inclusive cumulative counts.
std::vector<double> smiyc_quantiles(const std::vector<uint32_t>& keys, const std::vector<uint64_t>& cum) {
  const uint64_t n = cum.empty() ? 0 : cum.back();
  std::vector<double> out;
  if (n == 0) return out;
  const uint64_t m = std::min<uint64_t>(384, n);
  auto order_statistic = [&](uint64_t rank) {  // sorted[rank]
    const size_t i = static_cast<size_t>(std::upper_bound(cum.begin(), cum.end(), rank) - cum.begin());
    return key_value(keys[i]);
  };
  const double step = m > 1 ? 1.0 / static_cast<double>(m - 1) : 0.0;
  out.reserve(m);
  for (uint64_t j = 0; j < m; ++j) {
    const double q = (m > 1 && j == m - 1) ? 1.0 : static_cast<double>(j) * step;
    const double virtual_index = static_cast<double>(n - 1) * q;
    if (virtual_index >= static_cast<double>(n - 1)) {
      out.push_back(order_statistic(n - 1));
      continue;
    }
    const double prev = std::floor(virtual_index);
    const double gamma = virtual_index - prev;
    const double a = order_statistic(static_cast<uint64_t>(prev));
    const double b = order_statistic(static_cast<uint64_t>(prev) + 1);
    const double d = f16_subtract(b, a);
    out.push_back(gamma >= 0.5 ? b - d * (1 - gamma) : a + d * gamma);
  }
  return out;
}

}  // namespace

std::string_view compat_name(Compat compat) {
  switch (compat) {
    case Compat::Exact: return "exact";
    case Compat::OodMetrics: return "ood_metrics";
    case Compat::Smiyc: return "smiyc";
  }
  return "?";
}

std::optional<Compat> compat_from_name(std::string_view name) {
  for (Compat c : {Compat::Exact, Compat::OodMetrics, Compat::Smiyc})
    if (compat_name(c) == name) return c;
  return std::nullopt;
}

Compat parse_compat(std::string_view name) {
  const std::optional<Compat> c = compat_from_name(name);
  PIXOOD_CHECK(c.has_value(), "'{}' is not exact, smiyc or ood_metrics", name);
  return *c;
}

uint16_t f16_order_key(uint16_t h) {
  if (h == 0x8000u) h = 0;
  return static_cast<uint16_t>(h & 0x8000u ? ~h : h | 0x8000u);
}

uint16_t f16_from_order_key(uint16_t key) {
  return static_cast<uint16_t>(key & 0x8000u ? key & 0x7fffu : ~key);
}

namespace detail {
bool simd_available() { return cpu_has_avx2_f16c(); }

// Heap of idx[lo, lo + n) in 1-based positions, largest value at the root.
static void numpy_heapsort_range(std::span<const double> v, std::vector<uint32_t>& idx, size_t lo, size_t n) {
  auto at = [&](size_t pos) -> uint32_t& { return idx[lo + pos - 1]; };
  auto sift_down = [&](size_t pos, size_t size, uint32_t item) {
    for (size_t child = 2 * pos; child <= size; child = 2 * pos) {
      if (child < size && v[at(child)] < v[at(child + 1)]) ++child;
      if (!(v[item] < v[at(child)])) break;
      at(pos) = at(child);
      pos = child;
    }
    at(pos) = item;
  };
  for (size_t l = n / 2; l > 0; --l) sift_down(l, n, at(l));
  for (size_t size = n; size > 1;) {
    const uint32_t item = at(size);
    at(size) = at(1);
    --size;
    sift_down(1, size, item);
  }
}

std::vector<uint32_t> numpy_heapsort(std::span<const double> values) {
  std::vector<uint32_t> idx(values.size());
  std::iota(idx.begin(), idx.end(), 0u);
  numpy_heapsort_range(values, idx, 0, idx.size());
  return idx;
}

// Introsort: median-of-3 pivot parked before the last element, partitions that stop on equal values, the larger
// side deferred, insertion sort for ranges of at most 16, heapsort once 2 * floor(log2 n) partitions deep.
std::vector<uint32_t> numpy_argsort(std::span<const double> v) {
  PIXOOD_CHECK(v.size() < std::numeric_limits<uint32_t>::max(), "numpy_argsort: {} values", v.size());
  std::vector<uint32_t> idx(v.size());
  std::iota(idx.begin(), idx.end(), 0u);
  if (v.size() < 2) return idx;
  struct Range {
    ptrdiff_t lo, hi;
    int depth;
  };
  std::vector<Range> stack;
  ptrdiff_t lo = 0, hi = static_cast<ptrdiff_t>(v.size()) - 1;
  int depth = 2 * (std::bit_width(v.size()) - 1);
  auto less = [&](ptrdiff_t a, ptrdiff_t b) { return v[idx[a]] < v[idx[b]]; };
  for (;;) {
    if (depth < 0) {
      numpy_heapsort_range(v, idx, static_cast<size_t>(lo), static_cast<size_t>(hi - lo + 1));
    } else {
      while (hi - lo > 15) {
        const ptrdiff_t mid = lo + ((hi - lo) >> 1);
        if (less(mid, lo)) std::swap(idx[mid], idx[lo]);
        if (less(hi, mid)) std::swap(idx[hi], idx[mid]);
        if (less(mid, lo)) std::swap(idx[mid], idx[lo]);
        const double pivot = v[idx[mid]];
        ptrdiff_t i = lo, j = hi - 1;
        std::swap(idx[mid], idx[j]);
        for (;;) {
          do ++i; while (v[idx[i]] < pivot);
          do --j; while (pivot < v[idx[j]]);
          if (i >= j) break;
          std::swap(idx[i], idx[j]);
        }
        std::swap(idx[i], idx[hi - 1]);
        --depth;
        if (i - lo < hi - i) {
          stack.push_back({i + 1, hi, depth});
          hi = i - 1;
        } else {
          stack.push_back({lo, i - 1, depth});
          lo = i + 1;
        }
      }
      for (ptrdiff_t i = lo + 1; i <= hi; ++i) {
        const uint32_t item = idx[i];
        ptrdiff_t j = i;
        for (; j > lo && v[item] < v[idx[j - 1]]; --j) idx[j] = idx[j - 1];
        idx[j] = item;
      }
    }
    if (stack.empty()) break;
    lo = stack.back().lo;
    hi = stack.back().hi;
    depth = stack.back().depth;
    stack.pop_back();
  }
  return idx;
}

void count_pixels(const float* scores, const uint8_t* labels, size_t n, uint32_t* hist, bool force_scalar) {
#ifdef PIXOOD_EVAL_X86
  if (!force_scalar && cpu_has_avx2_f16c()) {
    count_avx2(scores, labels, n, hist);
    return;
  }
#endif
  count_scalar(scores, labels, n, hist);
}
}  // namespace detail

PixelAccumulator::PixelAccumulator(bool smiyc_bins)
    : smiyc_(smiyc_bins), total_(2 * kBins, 0), pending_(2 * kBins + 1, 0) {
  if (smiyc_) frame_hist_.assign(2 * kBins + 1, 0);
}

std::string PixelAccumulator::frame_label(std::string_view frame) const {
  return frame.empty() ? fmt::format("frame #{}", frames_) : std::string(frame);
}

void PixelAccumulator::flush_pending() {
  for (size_t i = 0; i < 2 * kBins; ++i) total_[i] += pending_[i];
  std::fill(pending_.begin(), pending_.end(), 0u);
  pending_pixels_ = 0;
}

void PixelAccumulator::rollback(std::span<const float> scores, std::span<const uint8_t> labels) {
  for (size_t i = 0; i < scores.size(); ++i) --pending_[pixel_index(scores[i], labels[i])];
}

void PixelAccumulator::add_frame(std::span<const float> scores, std::span<const uint8_t> labels,
                                 std::string_view frame) {
  PIXOOD_CHECK(scores.size() == labels.size(), "{}: {} scores but {} labels", frame_label(frame), scores.size(),
               labels.size());
  const uint64_t n = scores.size();
  PIXOOD_CHECK(n <= std::numeric_limits<uint32_t>::max(), "{}: {} pixels in one frame (at most 2^32 - 1)",
               frame_label(frame), n);
  if (pending_pixels_ + n > std::numeric_limits<uint32_t>::max()) flush_pending();
  uint32_t* hist = pending_.data();
  if (smiyc_) {
    std::fill(frame_hist_.begin(), frame_hist_.end(), 0u);
    hist = frame_hist_.data();
  }
  detail::count_pixels(scores.data(), labels.data(), n, hist);

  bool has_nan = false;
  for (uint32_t cls = 0; cls < 2 && !has_nan; ++cls)
    for (uint32_t key = 0; key < kBins; key = key == 0x03fe ? 0xfc01 : key + 1)
      if (hist[(cls << 16) | key] != 0) {
        has_nan = true;
        break;
      }
  if (has_nan) {
    if (!smiyc_) rollback(scores, labels);
    size_t at = 0;
    while (!(labels[at] < 2 && std::isnan(scores[at]))) ++at;
    fail("{}: score of pixel {} is NaN", frame_label(frame), at);
  }
  if (smiyc_) {
    add_smiyc_frame(hist, frame);  // may throw: count the frame only once it is accepted
    for (size_t i = 0; i < 2 * kBins; ++i) pending_[i] += hist[i];
  }
  pending_pixels_ += n;
  ++frames_;
}

void PixelAccumulator::merge(const PixelAccumulator& other) {
  PIXOOD_CHECK(smiyc_ == other.smiyc_, "merging pixel accumulators with and without SMIYC bins");
  for (size_t i = 0; i < 2 * kBins; ++i) total_[i] += other.total_[i] + other.pending_[i];
  smiyc_bins_.insert(smiyc_bins_.end(), other.smiyc_bins_.begin(), other.smiyc_bins_.end());
  frames_ += other.frames_;
}

void PixelAccumulator::add_counts(std::span<const uint64_t> counts, int64_t frames) {
  PIXOOD_CHECK(!smiyc_, "pooled counts cannot refill an accumulator with SMIYC bins");
  PIXOOD_CHECK(counts.size() == 2 * kBins, "pooled counts: {} values, expected {}", counts.size(), 2 * kBins);
  PIXOOD_CHECK(frames >= 0, "pooled counts: {} frames", frames);
  for (uint32_t cls = 0; cls < 2; ++cls)
    for (uint32_t key = 0; key < kBins; key = key == 0x03fe ? 0xfc01 : key + 1)
      PIXOOD_CHECK(counts[(cls << 16) | key] == 0, "pooled counts: {} pixel(s) on the NaN key {}",
                   counts[(cls << 16) | key], key);
  for (size_t i = 0; i < 2 * kBins; ++i) total_[i] += counts[i];
  frames_ += frames;
}

uint64_t PixelAccumulator::count(bool positive, uint16_t key) const {
  const size_t i = (positive ? kBins : 0) + key;
  return total_[i] + pending_[i];
}

uint64_t PixelAccumulator::positives() const {
  uint64_t s = 0;
  for (size_t k = 0; k < kBins; ++k) s += count(true, static_cast<uint16_t>(k));
  return s;
}

uint64_t PixelAccumulator::negatives() const {
  uint64_t s = 0;
  for (size_t k = 0; k < kBins; ++k) s += count(false, static_cast<uint16_t>(k));
  return s;
}

// SMIYC `binary_confusion_matrix` with the "percentiles" strategy (num_bins 768) on one frame's float16 scores,
// with numpy 1.23 dtypes (the version SMIYC pins): eps and the outer edges are float64.
void PixelAccumulator::add_smiyc_frame(const uint32_t* hist, std::string_view frame) {
  std::vector<uint32_t> keys[2];
  std::vector<uint64_t> cum[2];
  std::vector<uint32_t> all_keys;
  for (uint32_t k = 0; k < kBins; ++k) {
    const uint32_t neg = hist[k], pos = hist[kBins + k];
    if (neg + pos == 0) continue;
    all_keys.push_back(k);
    for (int cls = 0; cls < 2; ++cls) {
      const uint32_t c = cls ? pos : neg;
      if (c == 0) continue;
      keys[cls].push_back(k);
      cum[cls].push_back((cum[cls].empty() ? 0 : cum[cls].back()) + c);
    }
  }
  if (all_keys.empty()) return;  // no valid pixel: SMIYC itself fails on such a frame (np.min of nothing)
  const double vmin = key_value(all_keys.front()), vmax = key_value(all_keys.back());
  const double eps = std::max(f16_subtract(vmax, vmin) * 1e-2, 1e-2);
  std::vector<double> edges = {vmin - eps, vmax + eps};
  for (int cls = 1; cls >= 0; --cls) {
    const std::vector<double> q = smiyc_quantiles(keys[cls], cum[cls]);
    edges.insert(edges.end(), q.begin(), q.end());
  }
  for (double e : edges)
    PIXOOD_CHECK(std::isfinite(e), "{}: SMIYC bins need finite scores (|score| well below 65504)",
                 frame_label(frame));
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());

  // below[c][i] = pixels of class c with score < edges[i] (numpy.histogram: bins [a, b), the last one closed).
  const size_t L = edges.size() - 1;
  std::vector<uint64_t> below[2] = {std::vector<uint64_t>(L + 1), std::vector<uint64_t>(L + 1)};
  uint64_t acc[2] = {0, 0};
  size_t p = 0;
  for (size_t i = 0; i <= L; ++i) {
    while (p < all_keys.size() && key_value(all_keys[p]) < edges[i]) {
      acc[0] += hist[all_keys[p]];
      acc[1] += hist[kBins + all_keys[p]];
      ++p;
    }
    below[0][i] = acc[0];
    below[1][i] = acc[1];
  }
  const uint64_t total[2] = {cum[0].empty() ? 0 : cum[0].back(), cum[1].empty() ? 0 : cum[1].back()};
  for (size_t i = L; i-- > 0;) {  // highest bin first, the order SMIYC concatenates frames' bins in
    const size_t hi = i + 1;
    const uint64_t pos = (hi == L ? total[1] : below[1][hi]) - below[1][i];
    const uint64_t neg = (hi == L ? total[0] : below[0][hi]) - below[0][i];
    smiyc_bins_.push_back({edges[i], pos, neg});
  }
}

// SMIYC `aggregate_dynamic_bins` + `curves_from_cmats`. Entries are sorted by threshold, descending, as the
// reversed np.argsort of numpy 1.23 orders them: its order of equal thresholds decides the first curve point, which
// SMIYC keeps even when its threshold repeats.
PixelMetrics PixelAccumulator::smiyc_metrics() const {
  PixelMetrics m;
  m.compat = Compat::Smiyc;
  m.positives = positives();
  m.negatives = negatives();
  const size_t n = smiyc_bins_.size();
  if (n == 0) {
    m.ap = m.auroc = m.fpr95 = m.fpr95_threshold = m.best_f1 = m.best_f1_threshold = kNaN;
    return m;
  }
  std::vector<double> thresholds(n);
  for (size_t i = 0; i < n; ++i) thresholds[i] = smiyc_bins_[i].threshold;
  std::vector<uint32_t> order = detail::numpy_argsort(thresholds);
  std::reverse(order.begin(), order.end());
  std::vector<uint64_t> tp, fp;
  std::vector<double> thr;
  uint64_t ctp = 0, cfp = 0;
  for (size_t i = 0; i < n; ++i) {
    const SmiycBin& b = smiyc_bins_[order[i]];
    ctp += b.positives;
    cfp += b.negatives;
    const bool last_of_run = i + 1 == n || b.threshold != smiyc_bins_[order[i + 1]].threshold;
    // SMIYC keeps index 0, every last index of a run and the final index (index 0 twice when its run has length 1).
    if (i == 0) {
      tp.push_back(ctp), fp.push_back(cfp), thr.push_back(b.threshold);
    }
    if (last_of_run) {
      tp.push_back(ctp), fp.push_back(cfp), thr.push_back(b.threshold);
    }
  }
  // Padding thresholds as SMIYC sets them: max + 1 in front, then (new) max - 1 at the end.
  double top = thr.front();
  if (tp.front() != 0 || fp.front() != 0) {
    tp.insert(tp.begin(), 0), fp.insert(fp.begin(), 0), thr.insert(thr.begin(), top + 1);
    top += 1;
  }
  if (tp.back() != m.positives || fp.back() != m.negatives) {
    tp.push_back(m.positives), fp.push_back(m.negatives), thr.push_back(top - 1);
  }
  m.curve_points = tp.size();
  const double P = static_cast<double>(m.positives), N = static_cast<double>(m.negatives);
  m.ap = m.auroc = kNaN;
  if (m.positives > 0) {
    double ap = 0;
    for (size_t k = 1; k < tp.size(); ++k) {
      const uint64_t preds = tp[k] + fp[k];
      const double precision = preds > 0 ? static_cast<double>(tp[k]) / static_cast<double>(preds) : 1.0;
      ap += (static_cast<double>(tp[k]) / P - static_cast<double>(tp[k - 1]) / P) * precision;
    }
    m.ap = ap;
  }
  if (m.positives > 0 && m.negatives > 0) {
    double area = 0;
    for (size_t k = 1; k < tp.size(); ++k)
      area += (static_cast<double>(fp[k]) / N - static_cast<double>(fp[k - 1]) / N) *
              (static_cast<double>(tp[k]) / P + static_cast<double>(tp[k - 1]) / P) / 2.0;
    m.auroc = area;
  }
  fill_fpr95_and_f1(m, tp, fp, thr);
  return m;
}

PixelMetrics PixelAccumulator::metrics(Compat compat) const {
  if (compat == Compat::Smiyc) {
    PIXOOD_CHECK(smiyc_, "SMIYC metrics need a PixelAccumulator built with smiyc_bins = true");
    return smiyc_metrics();
  }
  PixelMetrics m;
  m.compat = compat;
  m.positives = positives();
  m.negatives = negatives();
  const ExactCurve c = exact_curve(*this);
  m.curve_points = c.tp.size();
  const double P = static_cast<double>(m.positives), N = static_cast<double>(m.negatives);
  fill_fpr95_and_f1(m, c.tp, c.fp, c.threshold);
  m.ap = m.auroc = kNaN;
  if (m.positives > 0) {
    double ap = 0;
    if (compat == Compat::Exact) {  // sum (R_i - R_{i-1}) P_i
      uint64_t prev = 0;
      for (size_t i = 0; i < c.tp.size(); ++i) {
        ap += static_cast<double>(c.tp[i] - prev) * static_cast<double>(c.tp[i]) /
              static_cast<double>(c.tp[i] + c.fp[i]);
        prev = c.tp[i];
      }
      ap /= P;
    } else {  // trapezoid from (recall 0, precision 1)
      double r_prev = 0, p_prev = 1;
      for (size_t i = 0; i < c.tp.size(); ++i) {
        const double r = static_cast<double>(c.tp[i]) / P;
        const double p = static_cast<double>(c.tp[i]) / static_cast<double>(c.tp[i] + c.fp[i]);
        ap += (r - r_prev) * (p + p_prev) / 2.0;
        r_prev = r;
        p_prev = p;
      }
    }
    m.ap = ap;
  }
  if (m.positives > 0 && m.negatives > 0) {
    m.auroc = roc_area(c.tp, c.fp, m.positives, m.negatives);
    if (compat == Compat::OodMetrics) {  // np.interp(0.95, tpr, fpr) over the curve from (0, 0)
      size_t j = 0;  // 1 + index into c of the last point with TPR <= 0.95; 0 is the (0, 0) point
      while (j < c.tp.size() && static_cast<double>(c.tp[j]) / P <= kTpr) ++j;
      const double x0 = j == 0 ? 0.0 : static_cast<double>(c.tp[j - 1]) / P;
      const double y0 = j == 0 ? 0.0 : static_cast<double>(c.fp[j - 1]) / N;
      if (x0 == kTpr) {
        m.fpr95 = y0;
      } else {  // j < size: the last point has TPR 1
        const double x1 = static_cast<double>(c.tp[j]) / P, y1 = static_cast<double>(c.fp[j]) / N;
        const double slope = (y1 - y0) / (x1 - x0);
        m.fpr95 = slope * (kTpr - x0) + y0;
      }
    }
  }
  return m;
}

}  // namespace pixood::eval
