// The backends the tests run on: every registered backend and the precisions it computes here, so a backend added
// later (by registering) gets every parameterised test; and host arrays copied onto a backend's memory.
#pragma once
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "backend/backend.h"

namespace pixood::test {

struct BackendCase {
  BackendKind kind = BackendKind::Cpu;
  Precision precision = Precision::FP32;
  std::string absent;  // why this backend is not here (not built, no device); empty for a registered one
};

// cuda-emu (the CUDA backend's kernels executed on the CPU) in the test process where its plugin was built: the
// backend-parameterised suites then run the real kernel bodies. backend_cases() calls it.
void register_test_backends();

// Registered backends × their precisions; `with_ref` keeps ref itself (for tests against fixtures rather than
// against ref); `fp32_only` keeps fp32.
std::vector<BackendCase> backend_cases(bool with_ref, bool fp32_only = false);
// The parameters of a suite that runs on every backend: backend_cases() plus one case per backend this build or
// machine lacks, which OnBackend skips with the reason, so the test list shows what did not run and why.
std::vector<BackendCase> backend_params(bool with_ref, bool fp32_only = false);
// "<backend>_<precision>" ("<backend>_absent" for a missing one), letters, digits and '_' only.
std::string backend_case_name(const BackendCase& c);
inline std::string backend_param_name(const ::testing::TestParamInfo<BackendCase>& info) {
  return backend_case_name(info.param);
}
void PrintTo(const BackendCase& c, std::ostream* os);

inline const BackendCase& backend_case_of(const BackendCase& c) { return c; }
template <class T>
const BackendCase& backend_case_of(const std::tuple<T, BackendCase>& t) {
  return std::get<1>(t);
}

// The fixture of suites parameterised over backend_params() (a BackendCase, or a (shape, BackendCase) tuple):
// a case of an absent backend is skipped (GTEST_SKIP, with the reason) before the test body runs.
template <class Param>
class OnBackend : public ::testing::TestWithParam<Param> {
 protected:
  void SetUp() override {
    const BackendCase& c = backend_case_of(this->GetParam());
    if (!c.absent.empty()) GTEST_SKIP() << name(c.kind) << " backend absent: " << c.absent;
  }
};

// Tolerances relative to the reference's largest magnitude, per precision: fp32 1e-5; bf16 2e-2 (operands rounded to
// 8 significant bits); fp16 1e-2 (11 bits, fp32 accumulation); int8 4e-2 against the fp32 reference (half a step
// of 127 per token and of 64–127 per weight channel on each operand; for normal inputs the largest error over
// 10⁵ outputs is measured at 0.5–2 % of the largest output; the int8 arithmetic itself is held exactly to the ref's
// int8 in cpu_int8_test.cpp).
double kernel_tolerance(Precision p);

// A host array on a backend: uploaded at construction, read back with host().
class DeviceArray {
 public:
  DeviceArray(Backend& backend, const std::vector<float>& values);
  DeviceArray(Backend& backend, size_t count);  // zeros
  float* get() { return buffer_.floats(); }
  const float* get() const { return buffer_.floats(); }
  std::vector<float> host() const;

 private:
  Backend* backend_;
  Buffer buffer_;
  size_t count_;
};

}  // namespace pixood::test
