// The interface's shared defaults: host-clock stage marks, constants, and the stamping of what a backend makes and
// the checks against another backend's objects. The coarse entry points' defaults (run_backbone, run_head: the
// stages' kernel-level chains) are defined in stages/backend_defaults.cpp, so that the backend layer never
// includes the stages.
#include "backend/backend.h"

#include "core/check.h"

namespace pixood {

void ExecContext::begin_frame() {
  ms_.fill(0.0);
  total_ms_ = 0;
  start_ = last_ = Clock::now();
}

void ExecContext::mark(StageId stage) { ms_[static_cast<size_t>(stage)] += ms_since(last_); }

void ExecContext::end_frame() { total_ms_ = ms_between(start_, Clock::now()); }

bool Backend::supports(Precision precision) const {
  for (int k = 0; k < static_cast<int>(Kernel::kCount); ++k)
    if (!supports(static_cast<Kernel>(k), precision)) return false;
  return true;
}

std::unique_ptr<ExecContext> Backend::create_context() { return stamp(make_context()); }

std::unique_ptr<PreparedLinear> Backend::prepare_linear(const Tensor& weight, const Tensor& bias,
                                                        Precision precision) {
  return stamp(make_linear(weight, bias, precision));
}

std::unique_ptr<PreparedPrototypes> Backend::prepare_prototypes(const std::vector<Tensor>& classes,
                                                                Precision precision) {
  return stamp(make_prototypes(classes, precision));
}

std::unique_ptr<PreparedScorer> Backend::prepare_scorer(const NpParams& model) { return stamp(make_scorer(model)); }

void set_backend_name(Backend& backend, std::string_view name) { backend.name_ = name; }

namespace {
std::string_view owner_name(const Backend* owner) { return owner == nullptr ? "no" : owner->name(); }
}  // namespace

void Backend::check_buffer(const Buffer& buffer, const char* what) const {
  PIXOOD_CHECK(buffer.empty() || buffer.owner() == this, "{}: the {} backend was given a buffer of the {} backend",
               what, name(), owner_name(buffer.owner()));
}

void fail_backend_cast(std::string_view backend, const BackendObject& object, const char* what) {
  fail("the {} backend was given {} made by the {} backend", backend, what, owner_name(object.owner()));
}

Buffer Backend::constant(std::span<const float> values) {
  Buffer b = allocate(values.size_bytes());
  upload(b, 0, values.data(), values.size_bytes());
  return b;
}

}  // namespace pixood
