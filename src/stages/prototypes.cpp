// Prototype distances and similarities, with the optional eval_scale_factor upsampling in front.
#include "stages/prototypes.h"

#include <cmath>

#include "core/check.h"

namespace pixood {

namespace {

// [P, C] rows (with a stride) ↔ [C, h, w] planes, for the planar resampler.
void to_planes(const float* x, int64_t P, int64_t C, int64_t stride, float* planes) {
  for (int64_t p = 0; p < P; ++p)
    for (int64_t c = 0; c < C; ++c) planes[c * P + p] = x[p * stride + c];
}
void from_planes(const float* planes, int64_t P, int64_t C, float* x) {
  for (int64_t p = 0; p < P; ++p)
    for (int64_t c = 0; c < C; ++c) x[p * C + c] = planes[c * P + p];
}

}  // namespace

struct PrototypeStage::GridCache {
  int out_h = 0, out_w = 0;
  std::unique_ptr<Resampler> feature_up, logit_up;      // f > 1 only
  std::vector<float> planes_in, planes_out, features, logits;
  std::vector<float> d2, sims;
};

PrototypeStage::PrototypeStage(const std::vector<Tensor>& prototypes, double sim_slope, int scale_factor,
                               Backend& backend, Precision precision)
    : backend_(backend), slope_(static_cast<float>(sim_slope)), scale_(scale_factor) {
  PIXOOD_CHECK(!prototypes.empty(), "prototype stage: no classes");
  PIXOOD_CHECK(sim_slope > 0 && scale_factor >= 1, "prototype stage: slope {} / scale factor {}", sim_slope, scale_factor);
  prepared_ = backend.prepare_prototypes(prototypes, precision);
  dim_ = prototypes[0].dim(1);
  classes_ = static_cast<int>(prototypes.size());
}

PrototypeStage::~PrototypeStage() = default;

PrototypeStage::Output PrototypeStage::forward(const float* e, int64_t e_stride, const float* logits, int grid_h,
                                               int grid_w) {
  auto key = std::make_pair(grid_h, grid_w);
  auto it = caches_.find(key);
  if (it == caches_.end()) {
    auto c = std::make_unique<GridCache>();
    c->out_h = scale_ > 1 ? scaled_size(grid_h, scale_) : grid_h;
    c->out_w = scale_ > 1 ? scaled_size(grid_w, scale_) : grid_w;
    const int64_t P = static_cast<int64_t>(grid_h) * grid_w, Po = static_cast<int64_t>(c->out_h) * c->out_w;
    if (scale_ > 1) {
      const ResampleScales s{static_cast<double>(scale_), static_cast<double>(scale_)};
      c->feature_up = std::make_unique<Resampler>(ResampleMode::Bilinear, PlanarDims{static_cast<int>(dim_), grid_h, grid_w},
                                                  c->out_h, c->out_w, s);
      c->logit_up = std::make_unique<Resampler>(ResampleMode::Bilinear, PlanarDims{classes_, grid_h, grid_w}, c->out_h,
                                                c->out_w, s);
      const int64_t widest = std::max<int64_t>(dim_, classes_);
      c->planes_in.resize(static_cast<size_t>(P * widest));
      c->planes_out.resize(static_cast<size_t>(Po * widest));
      c->features.resize(static_cast<size_t>(Po * dim_));
      c->logits.resize(static_cast<size_t>(Po * classes_));
    }
    c->d2.resize(static_cast<size_t>(Po * classes_));
    c->sims.resize(c->d2.size());
    it = caches_.emplace(key, std::move(c)).first;
  }
  GridCache& c = *it->second;
  const int64_t P = static_cast<int64_t>(grid_h) * grid_w, Po = static_cast<int64_t>(c.out_h) * c.out_w;
  Output out{c.out_h, c.out_w, logits, c.sims.data()};
  if (scale_ > 1) {
    to_planes(e, P, dim_, e_stride, c.planes_in.data());
    c.feature_up->run({c.planes_in.data(), static_cast<size_t>(P * dim_)}, {c.planes_out.data(), static_cast<size_t>(Po * dim_)});
    from_planes(c.planes_out.data(), Po, dim_, c.features.data());
    to_planes(logits, P, classes_, classes_, c.planes_in.data());
    c.logit_up->run({c.planes_in.data(), static_cast<size_t>(P * classes_)},
                    {c.planes_out.data(), static_cast<size_t>(Po * classes_)});
    from_planes(c.planes_out.data(), Po, classes_, c.logits.data());
    e = c.features.data();
    e_stride = dim_;
    out.logits = c.logits.data();
  }
  backend_.min_sq_distance(*prepared_, e, Po, e_stride, c.d2.data());
  for (size_t i = 0; i < c.d2.size(); ++i) c.sims[i] = 1.0f / (1.0f + slope_ * std::sqrt(c.d2[i]));
  return out;
}

}  // namespace pixood
