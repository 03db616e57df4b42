// The CPU backend's execution context: its own oneDNN stream, and the per-shape kernel state (oneDNN primitives,
// packed layouts) that lives as long as the plan it belongs to.
#pragma once
#include <dnnl.hpp>

#include "backend/backend.h"
#include "backend/kernel_cache.h"

namespace pixood::cpu {

// cached(owner, a, b, make): the kernel state of KernelCache.
class CpuContext : public ExecContext, public KernelCache {
 public:
  CpuContext();
  dnnl::stream& stream() { return stream_; }

 private:
  dnnl::stream stream_;
};

}  // namespace pixood::cpu
