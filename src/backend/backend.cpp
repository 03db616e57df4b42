// The interface's shared defaults: host-clock stage marks and constants. The coarse entry points' defaults
// (run_backbone, run_head: the stages' kernel-level chains) are defined in stages/backend_defaults.cpp, so that
// the backend layer never includes the stages.
#include "backend/backend.h"

namespace pixood {

void ExecContext::begin_frame() {
  ms_.fill(0.0);
  total_ms_ = 0;
  start_ = last_ = Clock::now();
}

void ExecContext::mark(StageId stage) { ms_[static_cast<size_t>(stage)] += ms_since(last_); }

void ExecContext::end_frame() { total_ms_ = ms_between(start_, Clock::now()); }

Buffer Backend::constant(std::span<const float> values) {
  Buffer b = allocate(values.size_bytes());
  upload(b, 0, values.data(), values.size_bytes());
  return b;
}

}  // namespace pixood
