// The CPU backend's execution context: the per-shape kernel state (oneDNN primitives, packed layouts) that lives as
// long as the plan it belongs to. oneDNN streams are per thread (onednn_context.h thread_stream): the kernels run
// their primitives inside the pool's chunks, on whichever thread runs the chunk.
#pragma once
#include "backend/backend.h"
#include "backend/kernel_cache.h"

namespace pixood::cpu {

// cached(owner, a, b, make): the kernel state of KernelCache.
class CpuContext : public ExecContext, public KernelCache {};

}  // namespace pixood::cpu
