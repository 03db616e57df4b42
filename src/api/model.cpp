// pixood::Model: open, prepare per (backend, precision), make sessions.
#include "api/model_impl.h"
#include "backend/checks.h"
#include "core/check.h"
#include "core/limits.h"
#include "io/fingerprint.h"
#include "model/model_backbone.h"
#include "model/model_integrity.h"
#include "pixood/runtime.h"

namespace pixood {

namespace {

Tensor owned(const Tensor& t) { return t.empty() ? Tensor() : t.to_f32(); }

}  // namespace

std::shared_ptr<const PreparedNetwork> Model::Impl::prepare(BackendKind backend, Precision precision) const {
  std::lock_guard<std::mutex> lock(mutex);
  auto it = prepared.find({backend, precision});
  if (it != prepared.end()) return it->second;
  std::shared_ptr<Backend> b = get_backend(backend);
  require_precision(*b, precision);
  // An embedded backbone is read from the model file again (its tensors were not kept), and must be the one
  // opened: a file replaced in between would otherwise pair this head with another backbone. (A referenced one is
  // checked against the size and digest the model records.)
  // The file read again lives only while its backbone is loaded: its head (the prototypes' copy) must not be
  // held while the weights are prepared (the peak memory).
  const LoadedBackbone loaded = [&] {
    if (!head.backbone.path.empty()) return load_model_backbone(path, head);
    const PixoodFile again = read_model(path);
    PIXOOD_CHECK(tensors_fingerprint(again.backbone.embedded) == embedded_fingerprint,
                 "{}: the embedded backbone differs from the one Model::open read (the file was replaced or "
                 "rewritten since): open the model again",
                 path);
    return load_model_backbone(path, again);
  }();
  std::shared_ptr<const PreparedNetwork> p = prepare_network(std::move(b), loaded.weights, head, precision, path);
  prepared.emplace(std::make_pair(backend, precision), p);
  return p;
}

Model::Model(std::shared_ptr<const Impl> impl) : impl_(std::move(impl)) {}

Model Model::open(const std::string& path) {
  auto impl = std::make_shared<Impl>();
  impl->path = path;
  PixoodFile m = read_model(path);
  const LoadedBackbone loaded = load_model_backbone(path, m);
  check_head_fits_backbone(m, loaded.weights.arch, path);
  ModelInfo& i = impl->info;
  i.path = path;
  i.classes = m.classes;
  i.eval_classes = m.eval_classes;
  i.taps = m.backbone.taps;
  i.label = m.label;
  i.rounding = m.rounding;
  i.threshold = m.threshold;
  i.eval_scale_factor = m.eval_scale_factor;
  i.backbone = backbone_info(loaded);
  if (m.backbone.path.empty()) impl->embedded_fingerprint = tensors_fingerprint(m.backbone.embedded);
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
