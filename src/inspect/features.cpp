// One image through the backbone to a .npy of features.
#include "inspect/features.h"

#include <algorithm>

#include "bench/memory.h"
#include "core/check.h"
#include "core/stopwatch.h"
#include "io/npy.h"
#include "model/arch.h"
#include "stages/preprocess.h"

namespace pixood::inspect {

FeaturesResult write_features(Backbone& bb, const FeaturesRequest& r) {
  PIXOOD_CHECK(r.repeat >= 0, "features: repeat {} is negative", r.repeat);
  const std::vector<int> taps = taps_or_default(r.taps, bb.info().depth);
  const NetworkInput in = network_input(load_rgb(r.image), r.label, bb.info().patch, r.rounding);
  const Tensor& input = in.tensor;
  const InputSize size = in.size;
  if (!r.dump_input.empty()) write_npy(r.dump_input, input);
  std::vector<float> features;
  bb.extract(input.data_as<float>(), size.height, size.width, taps, features);
  FeaturesResult out;
  std::tie(out.grid_h, out.grid_w) = bb.grid(size.height, size.width);
  write_npy(r.out, Tensor::from_f32({static_cast<int64_t>(taps.size()), out.grid_h, out.grid_w, bb.info().embed_dim},
                                    features));
  if (r.repeat > 0) {
    std::vector<double> ms;
    for (int i = 0; i < r.repeat; ++i) {
      auto t = Clock::now();
      bb.extract(input.data_as<float>(), size.height, size.width, taps, features);
      ms.push_back(ms_since(t));
    }
    std::sort(ms.begin(), ms.end());
    const size_t n = ms.size();
    out.backbone_ms = n % 2 ? ms[n / 2] : 0.5 * (ms[n / 2 - 1] + ms[n / 2]);
    out.peak_rss_mb = static_cast<double>(bench::memory_usage().peak_rss_bytes) / (1024.0 * 1024.0);
  }
  return out;
}

}  // namespace pixood::inspect
