// cuda-emu's execution of one kernel launch: its blocks one after another in a seeded order, each block's threads
// as fibers interleaved between sync points in a seeded order (include/pixood_cuda_emu.h says what that means for
// a kernel). Internal to the emulation runtime.
#pragma once
#include <cuda_runtime.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

namespace pixood::emu {

struct GridLaunch {
  const char* name = "";
  dim3 grid, block;
  size_t shared_bytes = 0;
  const std::function<void()>* body = nullptr;
  uint64_t seed = 0;  // the emulation's seed mixed with the launch's number
};

// Runs every block of the launch; "" on success, else what failed (the kernel, block, thread and why).
std::string run_grid(const GridLaunch& launch);

// Whether [p, p + bytes) is inside one device or pinned allocation (runtime.cpp): 1 inside, 0 outside every
// allocation, -1 overlapping one's end.
int device_span(const void* p, size_t bytes);

}  // namespace pixood::emu
