// Test backends and device arrays.
#include "support/backends.h"

#include <cctype>

#include "backend/cuda/capabilities.h"
#include "backend/cuda_emu/probe.h"
#include "backend/plugin_loader.h"
#include "pixood/runtime.h"

namespace pixood::test {

void register_test_backends() {
  static const bool done = [] {
    // Without PIXOOD_CUDA_EMU=1: listed at once (its precisions are the cuda backend's), loaded through the generic
    // plugin loader only when made, so that listing the cases maps no plugin.
    if (cuda_plugin::emu_present()) {
      BackendDescriptor d;
      d.name = "cuda-emu";
      for (Precision p : all_precisions())
        if (cuda::computes(p)) d.precisions.push_back(p);
      d.make = [] { return make_with(load_backend_plugin(cuda_plugin::emu_plugin_path())); };
      d.origin = "the test suites' registration";
      register_backend(std::move(d));
    }
    return true;
  }();
  (void)done;
}

std::vector<BackendCase> backend_cases(bool with_ref, bool fp32_only) {
  register_test_backends();
  std::vector<BackendCase> out;
  for (BackendKind k : available_backends()) {
    if (k == BackendKind::Ref && !with_ref) continue;
    for (Precision p : backend_precisions(k))
      if (!fp32_only || p == Precision::FP32) out.push_back({k, p});
  }
  return out;
}

std::vector<BackendCase> backend_params(bool with_ref, bool fp32_only) {
  std::vector<BackendCase> out = backend_cases(with_ref, fp32_only);
  // Every shipped backend, with the reason its own descriptor gives.
  for (BackendKind k : all_backend_kinds()) {
    if (backend_available(k)) continue;
    out.push_back(BackendCase{k, Precision::FP32, backend_status(name(k))});
  }
  return out;
}

std::string backend_case_name(const BackendCase& c) {
  std::string s = std::string(name(c.kind)) + "_" + (c.absent.empty() ? std::string(name(c.precision)) : "absent");
  for (char& ch : s)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';  // test names: cuda-emu → cuda_emu
  return s;
}

void PrintTo(const BackendCase& c, std::ostream* os) { *os << backend_case_name(c); }

double kernel_tolerance(Precision p) {
  switch (p) {
    case Precision::FP32: return 1e-5;
    case Precision::BF16: return 2e-2;
    case Precision::FP16: return 1e-2;
    case Precision::INT8: return 4e-2;
  }
  return 0;
}

DeviceArray::DeviceArray(Backend& backend, const std::vector<float>& values)
    : backend_(&backend), buffer_(backend.constant(values)), count_(values.size()) {}

DeviceArray::DeviceArray(Backend& backend, size_t count)
    : backend_(&backend), buffer_(backend.allocate(count * sizeof(float))), count_(count) {}

std::vector<float> DeviceArray::host() const {
  std::vector<float> v(count_);
  backend_->download(v.data(), buffer_, 0, count_ * sizeof(float));
  return v;
}

}  // namespace pixood::test
