// The fitted head and the fit's evaluation over cached frames.
#include "fit/fit_eval.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "backend/upsample_tables.h"
#include "core/check.h"
#include "fit/train_ops.h"

namespace pixood {

namespace {

constexpr int kHistogramBits = 20;

}  // namespace

struct FittedHead::Plan {
  DecoderPlan decoder;
  PrototypePlan prototypes;
};

FittedHead::FittedHead(const std::vector<DecoderLayer>& decoder, const std::vector<Tensor>& prototypes, int64_t taps,
                       int64_t dim, double sim_slope, std::shared_ptr<Backend> backend)
    : backend_(std::move(backend)),
      ctx_(backend_->create_context()),
      decoder_(prepare_decoder(*backend_, decoder, taps * dim, Precision::FP32)),
      prototypes_(prepare_prototype_stage(*backend_, prototypes, sim_slope, 1, Precision::FP32)),
      taps_(taps),
      dim_(dim),
      classes_(static_cast<int>(decoder_.classes)) {
  PIXOOD_CHECK(backend_->host_memory(), "fit runs on a host-memory backend (ref or cpu), not {}", backend_->name());
  PIXOOD_CHECK(prototypes_.classes == classes_, "fitted head: {} prototype sets for {} classes", prototypes_.classes,
               classes_);
}

FittedHead::~FittedHead() = default;

void FittedHead::run(const float* features, int64_t patches, std::vector<float>& logits, std::vector<float>& sims) {
  const auto n = static_cast<size_t>(patches * classes_);
  auto& slot = plans_[patches];
  if (!slot) {
    slot = std::make_unique<Plan>();
    slot->decoder = plan_decoder(*backend_, decoder_, patches);
    // The Detector's prototype stage (eval_scale_factor 1): the patches as one row of the grid.
    slot->prototypes = plan_prototypes(*backend_, prototypes_, 1, static_cast<int>(patches));
  }
  logits.resize(n);
  decoder_forward(*backend_, *ctx_, decoder_, slot->decoder, features, logits.data());
  const PrototypeOutput out = prototypes_forward(*backend_, *ctx_, prototypes_, slot->prototypes,
                                                 features + (taps_ - 1) * dim_, taps_ * dim_, logits.data());
  sims.assign(out.sims, out.sims + n);
}

void FittedHead::upsample(const float* scores, int grid_h, int grid_w, int height, int width,
                          const std::vector<int>& classes, std::vector<float>& anomaly) {
  const UpsampleTables t = make_upsample_tables(grid_h, grid_w, height, width);
  anomaly.resize(static_cast<size_t>(height) * static_cast<size_t>(width));
  horizontal_.resize(classes.size() * static_cast<size_t>(grid_h) * static_cast<size_t>(width));
  backend_->upsample_anomaly(*ctx_, t, {.scores = scores, .num_classes = classes_, .classes = classes,
                                        .anomaly = anomaly.data(), .scratch = horizontal_.data()});
}

UnitHistogram::UnitHistogram() : bins_(size_t{1} << kHistogramBits, 0) {}

void UnitHistogram::add(float v) {
  if (!std::isfinite(v)) return;
  const double x = std::clamp(static_cast<double>(v), 0.0, 1.0);
  const auto b = std::min(static_cast<size_t>(x * static_cast<double>(bins_.size())), bins_.size() - 1);
  ++bins_[b];
  ++count_;
}

double UnitHistogram::value_at_rank(int64_t rank) const {
  int64_t before = 0;
  const double width = 1.0 / static_cast<double>(bins_.size());
  for (size_t b = 0; b < bins_.size(); ++b) {
    if (rank < before + bins_[b]) {
      return (static_cast<double>(b) + (static_cast<double>(rank - before) + 0.5) / static_cast<double>(bins_[b])) *
             width;
    }
    before += bins_[b];
  }
  return 1.0;
}

double UnitHistogram::quantile(double q) const {
  PIXOOD_CHECK(count_ > 0, "quantile of an empty histogram");
  const double h = q * static_cast<double>(count_ - 1);
  const auto lo = static_cast<int64_t>(std::floor(h));
  const int64_t hi = std::min(lo + 1, count_ - 1);
  const double a = value_at_rank(lo), b = value_at_rank(hi);
  return a + (h - static_cast<double>(lo)) * (b - a);
}

FitEvaluation evaluate_fit(size_t frames, const TrainFrameSource& source,
                           const std::vector<std::vector<uint8_t>>& frame_patch_labels, FittedHead& head,
                           const NpScorer& scorer, const std::vector<int>& eval_classes, const FitProgress& progress) {
  const int C = head.classes();
  FitEvaluation ev;
  std::vector<int64_t> tp(static_cast<size_t>(C), 0), fp(tp), fn(tp);
  ev.np_patches.assign(static_cast<size_t>(C), 0);
  ev.np_correct.assign(static_cast<size_t>(C), 0);
  std::vector<uint8_t> in_eval(256, 0);
  for (int c : eval_classes) in_eval[static_cast<size_t>(c)] = 1;
  std::vector<float> logits, sims, lut_scores, pixels, scratch, anomaly;
  std::vector<double> base_scores;
  for (size_t f = 0; f < frames; ++f) {
    const TrainFrame t = source(f);
    const int gh = static_cast<int>(t.features.dim(0)), gw = static_cast<int>(t.features.dim(1));
    const int H = static_cast<int>(t.labels.dim(0)), W = static_cast<int>(t.labels.dim(1));
    const int64_t P = static_cast<int64_t>(gh) * gw;
    const uint8_t* labels = t.labels.data_as<uint8_t>();
    head.run(t.features.data_as<float>(), P, logits, sims);

    // Decoder: arg-max of the logits upsampled to the network size.
    const BilinearUpsampler up(gh, gw, H, W);
    pixels.resize(static_cast<size_t>(H) * static_cast<size_t>(W) * static_cast<size_t>(C));
    up.forward<float>(logits.data(), C, pixels.data(), scratch);
    for (int64_t i = 0; i < static_cast<int64_t>(H) * W; ++i) {
      const uint8_t y = labels[i];
      if (y == kIgnoreLabel) continue;
      const float* z = pixels.data() + i * C;
      const auto pred = static_cast<size_t>(std::max_element(z, z + C) - z);
      ++ev.pixels;
      if (pred == y) {
        ++tp[y];
      } else {
        ++fp[pred];
        ++fn[y];
      }
    }

    // N–P: arg-max over the classes of the baseline scores, per labelled patch.
    const std::vector<uint8_t>& pl = frame_patch_labels.at(f);
    PIXOOD_CHECK(static_cast<int64_t>(pl.size()) == P, "evaluation: frame {} has {} patch labels for {} patches", f,
                 pl.size(), P);
    base_scores.resize(static_cast<size_t>(P * C));
    scorer.score_baseline(logits.data(), sims.data(), P, base_scores.data());
    for (int64_t p = 0; p < P; ++p) {
      if (pl[static_cast<size_t>(p)] == kIgnoreLabel) continue;
      const double* s = base_scores.data() + p * C;
      const auto pred = static_cast<size_t>(std::max_element(s, s + C) - s);
      ++ev.np_patches[pl[static_cast<size_t>(p)]];
      if (pred == pl[static_cast<size_t>(p)]) ++ev.np_correct[pred];
    }

    // Anomaly score at the eval-class pixels, LUT scores upsampled as the Detector does.
    lut_scores.resize(static_cast<size_t>(P * C));
    scorer.score(Scoring::Lut, logits.data(), sims.data(), P, lut_scores.data());
    head.upsample(lut_scores.data(), gh, gw, H, W, eval_classes, anomaly);
    for (int64_t i = 0; i < static_cast<int64_t>(H) * W; ++i)
      if (in_eval[labels[i]]) ev.anomaly.add(anomaly[static_cast<size_t>(i)]);
    if (progress) progress(static_cast<int64_t>(f + 1), static_cast<int64_t>(frames), "");
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double iou_sum = 0, acc_sum = 0;
  int iou_n = 0, acc_n = 0;
  for (size_t c = 0; c < static_cast<size_t>(C); ++c) {
    const int64_t uni = tp[c] + fp[c] + fn[c];
    ev.iou.push_back(uni > 0 ? static_cast<double>(tp[c]) / static_cast<double>(uni) : nan);
    if (uni > 0) {
      iou_sum += ev.iou.back();
      ++iou_n;
    }
    const int64_t n = ev.np_patches[c];
    ev.np_accuracy.push_back(n > 0 ? static_cast<double>(ev.np_correct[c]) / static_cast<double>(n) : nan);
    if (n > 0) {
      acc_sum += ev.np_accuracy.back();
      ++acc_n;
    }
  }
  ev.miou = iou_n > 0 ? iou_sum / iou_n : nan;
  ev.np_mean_accuracy = acc_n > 0 ? acc_sum / acc_n : nan;
  return ev;
}

}  // namespace pixood
