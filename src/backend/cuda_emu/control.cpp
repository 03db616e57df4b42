// cuda-emu's control table (emu_api.h), exported by the emulated plugin beside the backend's table.
#include <mutex>

#include "emu_api.h"
#include "runtime_state.h"

namespace pixood::emu {

bool& heuristic_returns_none();  // cublaslt.cpp
bool& fail_captures();           // streams.cpp
void set_capture_hook(void (*hook)(void*), void* arg);

namespace {

EmuStats stats_now() {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  return stats();
}

void reset() {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  const uint64_t live = stats().bytes_allocated;
  stats() = EmuStats{};
  stats().bytes_allocated = live;
}

void set_none(bool none) {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  heuristic_returns_none() = none;
}

void set_fail(bool fail) {
  std::lock_guard<std::recursive_mutex> g(big_lock());
  fail_captures() = fail;
}

}  // namespace

}  // namespace pixood::emu

extern "C" __attribute__((visibility("default"))) const pixood::emu::EmuApi* pixood_cuda_emu_api() {
  using namespace pixood::emu;
  static const EmuApi api{kEmuApiAbi, &set_seed, &seed,     &launched_kernels, &set_none,
                          &stats_now, &reset,   &set_fail, &set_capture_hook};
  return &api;
}
