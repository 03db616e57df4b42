// pixood::Model: open, prepare per (backend, precision), make sessions.
#include "api/model_impl.h"
#include "core/check.h"
#include "core/limits.h"
#include "model/model_integrity.h"
#include "pixood/runtime.h"
#include "model/backbone_loader.h"

namespace pixood {

namespace {

// The model's backbone as the loader checks it (embedded tensors or the referenced checkpoint).
LoadedBackbone load_model_backbone(const std::string& path, const PixoodModel& m) {
  BackboneLoadOptions bo;
  bo.heads = m.backbone.heads;
  bo.heads_source = "the model's backbone.heads";
  bo.pos_interp = m.backbone.pos_interp;
  if (m.backbone.path.empty()) {
    bo.sibling_config = false;
    return load_backbone_tensors(m.backbone.embedded, path + " (embedded backbone)", "embedded", bo);
  }
  return load_backbone(resolve_backbone_path(path, m), bo);
}

Tensor owned(const Tensor& t) { return t.empty() ? Tensor() : t.to_f32(); }

}  // namespace

std::shared_ptr<const PreparedModel> Model::Impl::prepare(BackendKind backend, Precision precision) const {
  std::lock_guard<std::mutex> lock(mutex);
  auto it = prepared.find({backend, precision});
  if (it != prepared.end()) return it->second;
  std::shared_ptr<Backend> b = get_backend(backend);
  PIXOOD_CHECK(b->supports(precision), "the {} backend does not compute in {} on this machine", b->name(),
               name(precision));
  // An embedded backbone is read from the model file again (its tensors were not kept).
  const bool embedded = head.backbone.path.empty();
  const LoadedBackbone loaded = load_model_backbone(path, embedded ? read_model(path) : head);
  std::shared_ptr<const PreparedModel> p = prepare_model(std::move(b), loaded.weights, head, precision, path);
  prepared.emplace(std::make_pair(backend, precision), p);
  return p;
}

Model::Model(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

Model Model::open(const std::string& path) {
  auto impl = std::make_shared<Impl>();
  impl->path = path;
  PixoodModel m = read_model(path);
  const LoadedBackbone loaded = load_model_backbone(path, m);
  check_head_fits_backbone(m, loaded.weights.arch, path);
  ModelInfo& i = impl->info;
  i.path = path;
  i.classes = m.classes;
  i.eval_classes = m.eval_classes;
  i.taps = m.backbone.taps;
  i.label = m.label;
  i.rounding = m.rounding == Rounding::Paper ? "paper" : "original";
  i.threshold = m.threshold;
  i.eval_scale_factor = m.eval_scale_factor;
  i.backbone = backbone_info(loaded);
  // Owned copies of the head, so the file's mapping (and the backbone's pages in it) can go.
  m.backbone.embedded.clear();
  for (DecoderLayer& l : m.decoder) {
    l.weight = owned(l.weight);
    l.bias = owned(l.bias);
  }
  for (Tensor& t : m.prototypes) t = owned(t);
  impl->head = std::move(m);
  return Model(std::move(impl));
}

const ModelInfo& Model::info() const { return impl_->info; }

void check_environment() {
  for (Limit l : {Limit::ImagePixels, Limit::TensorBytes, Limit::HeaderBytes, Limit::Rank, Limit::JsonDepth})
    (void)limit_value(l);
  (void)backbone_digest_from_env();
  check_backend_plugins();
}

size_t Model::prepared_bytes() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  size_t b = 0;
  for (const auto& [key, p] : impl_->prepared) b += p->bytes();
  return b;
}

}  // namespace pixood
