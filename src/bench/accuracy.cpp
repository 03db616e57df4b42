#include "bench/accuracy.h"

#include <algorithm>
#include <cmath>

#include "bench/baseline.h"
#include "core/check.h"

namespace pixood::bench {

namespace {

StageDeviation deviation(const std::string& stage, const std::vector<float>& x, const std::vector<float>& ref) {
  PIXOOD_CHECK(x.size() == ref.size(), "accuracy: stage {} has {} values in one precision and {} in fp32", stage,
               x.size(), ref.size());
  StageDeviation d;
  d.stage = stage;
  double sum = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    const double e = std::abs(static_cast<double>(x[i]) - static_cast<double>(ref[i]));
    d.max_abs = std::max(d.max_abs, e);
    d.max_ref = std::max(d.max_ref, std::abs(static_cast<double>(ref[i])));
    sum += e;
  }
  d.mean_abs = x.empty() ? 0 : sum / static_cast<double>(x.size());
  return d;
}

double argmax_agreement(const std::vector<float>& x, const std::vector<float>& ref, size_t classes) {
  const size_t rows = classes ? ref.size() / classes : 0;
  size_t same = 0;
  for (size_t r = 0; r < rows; ++r) {
    const auto* a = x.data() + r * classes;
    const auto* b = ref.data() + r * classes;
    same += (std::max_element(a, a + classes) - a) == (std::max_element(b, b + classes) - b);
  }
  return rows ? static_cast<double>(same) / static_cast<double>(rows) : 1.0;
}

}  // namespace

std::vector<StageDeviation> compare_with_fp32(const std::string& model_path, const DetectorOptions& options,
                                              const Image& frame) {
  StageOutputs test, ref;
  {
    BaselinePipeline p(model_path, options);
    p.run(frame, test);
  }
  {
    DetectorOptions fp32 = options;
    fp32.precision = Precision::FP32;
    BaselinePipeline p(model_path, fp32);
    p.run(frame, ref);
  }
  std::vector<StageDeviation> out = {deviation("features", test.features, ref.features),
                                     deviation("logits", test.logits, ref.logits),
                                     deviation("sims", test.sims, ref.sims),
                                     deviation("scores", test.scores, ref.scores),
                                     deviation("anomaly", test.anomaly, ref.anomaly)};
  out[1].argmax_agree = argmax_agreement(test.logits, ref.logits, static_cast<size_t>(ref.classes));
  return out;
}

}  // namespace pixood::bench
