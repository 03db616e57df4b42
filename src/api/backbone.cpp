// pixood::Backbone: the public face of the loader + backbone stage.
#include "pixood/backbone.h"

#include <cmath>

#include "backend/backend.h"
#include "backend/checks.h"
#include "core/check.h"
#include "core/limits.h"
#include "core/threads.h"
#include "model/arch.h"
#include "model/backbone_loader.h"
#include "stages/backbone.h"
#include "stages/frame.h"
#include "stages/preprocess.h"

namespace pixood {

struct Backbone::Impl {
  std::unique_ptr<BackboneStage> stage;
  BackboneInfo info;
  int threads = 0;
};

Backbone::Backbone(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Backbone::Backbone(Backbone&&) noexcept = default;
Backbone& Backbone::operator=(Backbone&&) noexcept = default;
Backbone::~Backbone() = default;

Backbone Backbone::load(const std::string& path, const BackboneOptions& options) {
  check_thread_count(options.threads, "BackboneOptions::threads");
  auto impl = std::make_unique<Impl>();
  std::shared_ptr<Backend> backend = get_backend(options.backend);
  require_precision(*backend, options.precision);
  BackboneLoadOptions lo;
  lo.arch = options.arch;
  lo.heads = options.heads;
  lo.pos_interp = options.pos_interp;
  LoadedBackbone loaded = load_backbone(path, lo);
  impl->stage = std::make_unique<BackboneStage>(loaded.weights, std::move(backend), options.precision);
  impl->info = backbone_info(loaded);
  impl->threads = options.threads;
  return Backbone(std::move(impl));
}

const BackboneInfo& Backbone::info() const { return impl_->info; }

std::pair<int, int> Backbone::grid(int height, int width) const {
  const PatchGrid g = impl_->stage->grid_for(height, width);
  return {g.height, g.width};
}

void Backbone::extract(const float* input, int height, int width, std::span<const int> taps,
                       std::vector<float>& out) {
  ThreadScope threads(impl_->threads);
  const PatchGrid g = impl_->stage->grid_for(height, width);
  out.resize(taps.size() * static_cast<size_t>(g.patches()) * static_cast<size_t>(impl_->info.embed_dim));
  impl_->stage->forward(input, height, width, taps, out.data());
  // Features of NaN are no features: refused, as a detection's maps are (stages/frame.h check_frame_finite).
  size_t bad = 0;
  for (float v : out) bad += std::isfinite(v) ? 0 : 1;
  PIXOOD_CHECK(bad == 0, "backbone: {} of the {} feature values of this {}x{} input are NaN or Inf: the checkpoint's "
               "weights overflow float32 on it; no features are given", bad, out.size(), width, height);
}

std::pair<int, int> Backbone::features(const Image& image, int label, std::span<const int> taps,
                                       std::vector<float>& out, Rounding rounding) {
  check_image(ImageView(image));  // finite and in [0, 1], as Session::detect requires
  const NetworkInput in = network_input(image, label, impl_->info.patch, rounding);
  extract(in.tensor.data_as<float>(), in.size.height, in.size.width, taps_or_default(taps, impl_->info.depth), out);
  return grid(in.size.height, in.size.width);
}

}  // namespace pixood
