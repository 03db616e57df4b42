// `pixood bench --accuracy --dataset KIND --root DIR`: the price of each reduced precision on a labelled split. Every
// frame runs through one Session per precision (fp32, the reference, and each other precision the backend offers:
// bf16, int8) on the same backend; per precision the pooled AP / FPR95 / AUROC under one protocol (eval's metrics,
// src/eval/pixel_metrics.h), the AP difference to fp32 in points, and max / mean |anomaly − anomaly_fp32| over every
// pixel of every map. The bound the demo world is judged by: |ΔAP| ≤ 0.5 points and mean |Δ anomaly| ≤ 0.01
// (docs/int8.md).
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "pixood/options.h"
#include "pixood/session.h"

namespace pixood::bench {

struct FidelityOptions {
  std::string model;
  std::string dataset, root, subset, protocol;  // eval's names (docs/eval.md); protocol "" = the dataset's first
  SessionOptions session;             // backend, scoring, classes, label, threads; its precision is ignored
  std::vector<Precision> precisions;  // compared with fp32; empty = every other precision the backend offers
};

struct PrecisionFidelity {
  Precision precision = Precision::FP32;
  double ap = 0, fpr95 = 0, auroc = 0;  // fractions
  double ap_delta_points = 0;           // 100 · (ap − ap_fp32)
  double max_abs = 0, mean_abs = 0;     // |anomaly − anomaly_fp32| over every pixel
  bool within_bound = true;             // |ΔAP| ≤ 0.5 points and mean |Δ| ≤ 0.01
};

struct FidelityReport {
  std::string dataset, subset, protocol;
  size_t frames = 0;
  uint64_t pixels = 0;                 // map pixels per precision
  std::vector<PrecisionFidelity> rows;  // rows[0] is fp32
};

inline constexpr double kFidelityApPoints = 0.5, kFidelityMeanAbs = 0.01;

FidelityReport measure_fidelity(const FidelityOptions& options,
                                const std::function<void(int64_t done, int64_t total)>& progress = {});
std::string fidelity_text(const FidelityReport& report);

}  // namespace pixood::bench
