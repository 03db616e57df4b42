// Test backends and device arrays.
#include "support/backends.h"

#include <cctype>

#include "backend/cuda_plugin.h"
#include "pixood/runtime.h"

namespace pixood::test {

void register_test_backends() {
  static const bool done = [] {
    if (cuda_plugin::emu_present())
      register_backend(BackendKind::CudaEmu, [] { return cuda_plugin::make_emu_backend(); }, cuda_plugin::precisions());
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
  // Every kind of options.h; a new BackendKind goes here too.
  for (BackendKind k : {BackendKind::Ref, BackendKind::Cpu, BackendKind::Cuda, BackendKind::CudaEmu}) {
    if (backend_available(k)) continue;
    BackendCase c{k, Precision::FP32, "this build has no such backend"};
    if (k == BackendKind::Cuda)
      c.absent = cuda_plugin::built() ? cuda_plugin::device_status()
                                      : "this build has no CUDA backend (configured without nvcc: cmake/Cuda.cmake)";
    if (k == BackendKind::CudaEmu) c.absent = "this build has no cuda-emu plugin (PIXOOD_CUDA_EMU; cmake/Cuda.cmake)";
    if (c.absent.empty()) c.absent = "not registered";
    out.push_back(c);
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
