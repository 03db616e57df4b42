// The backend registry: the built-in backends, register_backend / get_backend, and the public queries.
#include <map>
#include <mutex>
#include <string>

#include "backend/backend.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/cuda_plugin.h"
#include "backend/ref/ref_kernels.h"
#include "core/check.h"
#include "core/thread_pool.h"
#include "core/threads.h"
#include "pixood/runtime.h"

namespace pixood {

namespace {

struct Registry {
  std::mutex mutex;
  std::map<BackendKind, BackendFactory> factories;
  std::map<BackendKind, std::shared_ptr<Backend>> instances;
  // The precisions of a plugin backend, known without loading it (listing the test cases maps no plugin).
  std::map<BackendKind, std::vector<Precision>> precisions;
  bool cuda_probed = false;

  Registry() {
    factories[BackendKind::Ref] = [] { return std::shared_ptr<Backend>(ref::make_backend()); };
    factories[BackendKind::Cpu] = [] { return std::shared_ptr<Backend>(cpu::make_backend()); };
  }

  // The driver probe runs on the first question about cuda (not for a process that only asks for ref or cpu);
  // the plugin itself loads only when the cuda backend is made. A factory registered by hand stays.
  void probe_cuda() {
    if (cuda_probed) return;
    cuda_probed = true;
    if (cuda_plugin::device_count() > 0 && factories.count(BackendKind::Cuda) == 0) {
      factories[BackendKind::Cuda] = [] { return cuda_plugin::make_backend(); };
      precisions[BackendKind::Cuda] = cuda_plugin::precisions();
    }
    // cuda-emu (cuda_plugin.h): the CUDA backend on the CPU, where built and PIXOOD_CUDA_EMU=1.
    if (cuda_plugin::emu_enabled() && factories.count(BackendKind::CudaEmu) == 0) {
      factories[BackendKind::CudaEmu] = [] { return cuda_plugin::make_emu_backend(); };
      precisions[BackendKind::CudaEmu] = cuda_plugin::precisions();
    }
  }
};

bool is_plugin(BackendKind kind) { return kind == BackendKind::Cuda || kind == BackendKind::CudaEmu; }

Registry& registry() {
  static Registry r;
  return r;
}

std::string registered_names(const Registry& r) {
  std::string s;
  for (const auto& [kind, f] : r.factories) s += (s.empty() ? "" : ", ") + std::string(name(kind));
  return s;
}

}  // namespace

void register_backend(BackendKind kind, BackendFactory factory) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.factories[kind] = std::move(factory);
  r.instances.erase(kind);
  r.precisions.erase(kind);
}

void register_backend(BackendKind kind, BackendFactory factory, std::vector<Precision> precisions) {
  register_backend(kind, std::move(factory));
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.precisions[kind] = std::move(precisions);
}

std::shared_ptr<Backend> get_backend(BackendKind kind) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  auto it = r.instances.find(kind);
  if (it != r.instances.end()) return it->second;
  if (is_plugin(kind)) r.probe_cuda();
  auto f = r.factories.find(kind);
  if (f == r.factories.end()) {
    std::string why;
    if (kind == BackendKind::Cuda)
      why = cuda_plugin::built() ? " (built with CUDA, but no usable GPU: " + cuda_plugin::device_status() + ")"
                                 : " (this build has no CUDA: configure with -DPIXOOD_CUDA=ON)";
    if (kind == BackendKind::CudaEmu) why = " (" + cuda_plugin::emu_status() + ")";
    fail("backend '{}' is not available{}; this build has: {}", name(kind), why, registered_names(r));
  }
  return r.instances.emplace(kind, f->second()).first->second;
}

std::vector<BackendKind> available_backends() {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.probe_cuda();
  std::vector<BackendKind> out;
  for (const auto& [kind, f] : r.factories) out.push_back(kind);
  return out;
}

bool backend_available(BackendKind kind) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  if (is_plugin(kind)) r.probe_cuda();
  return r.factories.count(kind) > 0;
}

std::vector<Precision> backend_precisions(BackendKind kind) {
  {
    Registry& r = registry();
    std::lock_guard<std::mutex> lock(r.mutex);
    if (is_plugin(kind)) r.probe_cuda();
    auto it = r.precisions.find(kind);
    if (it != r.precisions.end() && r.factories.count(kind) && !r.instances.count(kind)) return it->second;
  }
  const std::shared_ptr<Backend> b = get_backend(kind);
  std::vector<Precision> out;
  for (Precision p : all_precisions())
    if (b->supports(p)) out.push_back(p);
  return out;
}

void set_default_threads(int threads) {
  PIXOOD_CHECK(threads >= 0, "set_default_threads: {} is negative", threads);
  process_default_threads().store(threads);
}

int default_threads() {
  const int n = process_default_threads().load();
  return n > 0 ? n : unset_thread_count();
}

}  // namespace pixood
