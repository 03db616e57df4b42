// create_backend by name, and precision names.
#include "backend/backend.h"
#include "backend/cpu/cpu_kernels.h"
#include "backend/ref/ref_kernels.h"
#include "core/check.h"

namespace pixood {

std::string_view precision_name(Precision precision) { return precision == Precision::F32 ? "fp32" : "bf16"; }

Precision precision_from_name(std::string_view name) {
  if (name == "fp32") return Precision::F32;
  if (name == "bf16") return Precision::BF16;
  fail("unknown precision '{}' (expected fp32 or bf16)", name);
}

std::unique_ptr<Backend> create_backend(std::string_view name) {
  if (name == "ref") return ref::make_backend();
  if (name == "cpu") return cpu::make_backend();
  fail("unknown backend '{}' (expected ref or cpu)", name);
}

}  // namespace pixood
