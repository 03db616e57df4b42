// pixood::Session: options checked once, one plan per input size in an LRU, frames run on the plan.
#include "pixood/session.h"

#include <mutex>
#include <tuple>

#include "api/model_impl.h"
#include "backend/checks.h"
#include "core/check.h"
#include "core/limits.h"
#include "core/lru.h"
#include "core/threads.h"

namespace pixood {

struct Session::Impl {
  std::shared_ptr<const Model::Impl> model;
  std::shared_ptr<const PreparedNetwork> prepared;
  SessionOptions options;
  FrameSpec spec;
  std::mutex mutex;
  LruCache<std::tuple<int, int, int>, FramePlan> plans;
  PlanStats graphs;  // the graph counters (the plans' own go with them when evicted)

  Impl(std::shared_ptr<const Model::Impl> m, const SessionOptions& o)
      : model(std::move(m)), options(o), plans(o.plans.max_plans, o.plans.max_bytes) {}
};

Session::Session(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Session::Session(Session&&) noexcept = default;
Session& Session::operator=(Session&&) noexcept = default;
Session::~Session() = default;

Session Model::session(const SessionOptions& o) const {
  PIXOOD_CHECK(o.label >= 0 && o.label <= kMaxResolutionLabel,
               "SessionOptions::label: {} is outside 0..{} (0 = the model's label)", o.label, kMaxResolutionLabel);
  check_thread_count(o.threads, "SessionOptions::threads");
  PIXOOD_CHECK(o.plans.max_plans >= 1, "SessionOptions::plans.max_plans must be at least 1");
  const PixoodFile& m = impl_->head;
  auto impl = std::make_unique<Session::Impl>(impl_, o);
  FrameSpec& s = impl->spec;
  s.classes = o.classes.resolve(m.classes, m.eval_classes);
  s.label = o.label > 0 ? o.label : m.label;
  s.rounding = m.rounding;
  s.norm = Normalization{m.mean, m.std};
  s.taps = m.backbone.taps;
  s.scoring = o.scoring;
  s.class_scores = o.class_scores;
  s.class_map = o.class_map;
  s.attention = o.attention;
  if (o.attention == AttentionKernel::Cudnn) {
    PIXOOD_CHECK(o.backend == BackendKind::Cuda,
                 "attention 'cudnn' runs cuDNN's kernels on the cuda backend only{}",
                 o.backend == BackendKind::CudaEmu ? " (cuda-emu executes pixood's own kernels, not cuDNN's)" : "");
    PIXOOD_CHECK(o.precision != Precision::FP32, "attention 'cudnn' computes in fp16 or bf16, not fp32");
  }
  impl->prepared = impl_->prepare(o.backend, o.precision);
  impl->plans.set_max_bytes(plan_byte_budget(o.plans.max_bytes, impl->prepared->bytes()));
  PIXOOD_CHECK(o.attention != AttentionKernel::Cudnn || impl->prepared->backbone->arch.family != Family::DINOv3,
               "attention 'cudnn': {} rotates q and k (RoPE), which cuDNN's fused attention does not: use the own "
               "kernel", impl->prepared->backbone->arch.name);
  require_lut(impl->prepared->head.scorer->has_lut, o.scoring, impl_->path);
  return Session(std::move(impl));
}

const SessionOptions& Session::options() const { return impl_->options; }
const std::vector<int>& Session::classes() const { return impl_->spec.classes; }
int Session::label() const { return impl_->spec.label; }

void Session::detect(const ImageView& image, Detection& out) {
  check_image(image);
  Impl& d = *impl_;
  std::lock_guard<std::mutex> lock(d.mutex);
  ThreadScope threads(d.options.threads);
  FramePlan& plan = d.plans.get(std::make_tuple(image.height, image.width, static_cast<int>(image.format)), [&] {
    const size_t budget = d.options.plans.max_frame_bytes;
    if (budget > 0) {
      const size_t need = estimate_frame_bytes(*d.prepared, d.spec, image.height, image.width, image.format);
      PIXOOD_CHECK(need <= budget,
                   "a {}x{} image needs about {:.1f} MiB of working memory at label {}, over the frame budget of "
                   "{:.1f} MiB (SessionOptions::plans.max_frame_bytes): use a smaller "
                   "image or label, or raise the budget",
                   image.width, image.height, need / 1048576.0, d.spec.label, budget / 1048576.0);
    }
    return build_frame_plan(*d.prepared, d.spec, image.height, image.width, image.format);
  });
  run_frame(*d.prepared, d.spec, plan, image, out);
  const ExecContext::GraphStatus g = plan.ctx->graph_status();
  if (out.times.graph_replay) ++d.graphs.graph_replays;
  if (!plan.graph_counted && (g.captured || g.failed)) {
    plan.graph_counted = true;  // counted once per plan, on the frame that captured it (or failed to)
    ++(g.captured ? d.graphs.graphs_captured : d.graphs.graph_failures);
    if (g.failed && d.graphs.graph_error.empty()) d.graphs.graph_error = g.error;
  }
  check_frame_finite(*d.prepared, plan, out);
}

Detection Session::detect(const ImageView& image) {
  Detection d;
  detect(image, d);
  return d;
}

PlanStats Session::plan_stats() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  const auto& p = impl_->plans;
  PlanStats s = impl_->graphs;
  s.plans = p.size();
  s.bytes = p.bytes();
  s.built = p.built();
  s.reused = p.reused();
  s.evicted = p.evicted();
  return s;
}

size_t Session::memory_bytes() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->plans.bytes();
}

}  // namespace pixood
