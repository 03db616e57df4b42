// Per-precision fidelity on a labelled split (fidelity.h).
#include "bench/fidelity.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "core/check.h"
#include "eval/dataset_protocol.h"
#include "eval/pixel_metrics.h"
#include "pixood/model.h"
#include "pixood/runtime.h"

namespace pixood::bench {

FidelityReport measure_fidelity(const FidelityOptions& o, const std::function<void(int64_t, int64_t)>& progress) {
  using namespace pixood::eval;
  EvalDatasetOptions dopt;
  dopt.subset = o.subset;
  EvalDataset ds = EvalDataset::open(o.dataset, o.root, dopt);
  const std::string protocol = o.protocol.empty() ? ds.protocols().front() : o.protocol;
  const std::vector<std::string> protocols = {protocol};
  check_protocols(ds.definition(), protocols);
  if (ds.needs_derived_roi(protocols)) ds.set_roi(ds.derive_roi());

  std::vector<Precision> precisions = {Precision::FP32};
  for (Precision p : o.precisions.empty() ? backend_precisions(o.session.backend) : o.precisions) {
    if (p == Precision::FP32) continue;
    PIXOOD_CHECK(std::find(precisions.begin(), precisions.end(), p) == precisions.end(),
                 "--accuracy: precision {} given twice", name(p));
    precisions.push_back(p);
  }
  const Model model = Model::open(o.model);
  std::vector<Session> sessions;
  for (Precision p : precisions) {
    SessionOptions s = o.session;
    s.precision = p;
    sessions.push_back(model.session(s));
  }
  std::vector<PixelAccumulator> acc(precisions.size());
  std::vector<double> max_abs(precisions.size(), 0), sum_abs(precisions.size(), 0);
  FidelityReport r;
  r.dataset = o.dataset;
  r.subset = ds.subset();
  r.protocol = protocol;
  const auto& frames = ds.frames();
  for (size_t i = 0; i < frames.size(); ++i) {
    PIXOOD_CHECK(!frames[i].image_path.empty(), "frame {}: its image was not found under {}", frames[i].id, o.root);
    const Image image = load_rgb(frames[i].image_path);
    const GroundTruth gt = std::move(ds.ground_truth(i, protocols).front());
    Detection ref;
    for (size_t p = 0; p < precisions.size(); ++p) {
      Detection d = sessions[p].detect(image);
      PIXOOD_CHECK(d.width == gt.width && d.height == gt.height, "frame {}: the image is {}x{} but its labels are {}x{}",
                   frames[i].id, d.width, d.height, gt.width, gt.height);
      acc[p].add_frame(d.anomaly, gt.labels, frames[i].id);
      if (p == 0) {
        ref = std::move(d);
        continue;
      }
      for (size_t k = 0; k < d.anomaly.size(); ++k) {
        const double e = std::abs(static_cast<double>(d.anomaly[k]) - ref.anomaly[k]);
        max_abs[p] = std::max(max_abs[p], e);
        sum_abs[p] += e;
      }
    }
    r.pixels += ref.anomaly.size();
    ++r.frames;
    if (progress) progress(static_cast<int64_t>(i + 1), static_cast<int64_t>(frames.size()));
  }
  for (size_t p = 0; p < precisions.size(); ++p) {
    const PixelMetrics m = acc[p].metrics();
    PrecisionFidelity f;
    f.precision = precisions[p];
    f.ap = m.ap;
    f.fpr95 = m.fpr95;
    f.auroc = m.auroc;
    f.max_abs = max_abs[p];
    f.mean_abs = r.pixels ? sum_abs[p] / static_cast<double>(r.pixels) : 0.0;
    f.ap_delta_points = r.rows.empty() ? 0.0 : 100.0 * (m.ap - r.rows.front().ap);
    f.within_bound = std::abs(f.ap_delta_points) <= kFidelityApPoints && f.mean_abs <= kFidelityMeanAbs;
    r.rows.push_back(f);
  }
  return r;
}

std::string fidelity_text(const FidelityReport& r) {
  std::string t = fmt::format(
      "\nfidelity vs fp32: {} ({}), protocol {}, {} frame(s), {} pixels per precision (bound: |ΔAP| <= {} points, "
      "mean |Δ anomaly| <= {}):\n",
      r.dataset, r.subset, r.protocol, r.frames, r.pixels, kFidelityApPoints, kFidelityMeanAbs);
  t += fmt::format("  {:<9} {:>7} {:>7} {:>7} {:>9} {:>13} {:>14}  {}\n", "precision", "AP", "FPR95", "AUROC",
                   "ΔAP (pts)", "max |Δ anom|", "mean |Δ anom|", "bound");
  for (const PrecisionFidelity& f : r.rows) {
    const bool ref = f.precision == Precision::FP32;
    t += fmt::format("  {:<9} {:>7.2f} {:>7.2f} {:>7.2f} {:>9} {:>13} {:>14}  {}\n", name(f.precision), 100 * f.ap,
                     100 * f.fpr95, 100 * f.auroc, ref ? "-" : fmt::format("{:+.2f}", f.ap_delta_points),
                     ref ? "-" : fmt::format("{:.4f}", f.max_abs), ref ? "-" : fmt::format("{:.5f}", f.mean_abs),
                     ref ? "reference" : f.within_bound ? "met" : "MISSED");
  }
  return t;
}

}  // namespace pixood::bench
