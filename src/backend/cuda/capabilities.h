// What the cuda backend computes, stated once: read by the backend (supports) inside the plugin and by its
// descriptor in the library (the precisions known without loading the plugin: backend/cuda/probe.cpp).
#pragma once
#include <cstdint>

#include "pixood/options.h"

namespace pixood::cuda {

// Every kernel computes the floating precisions; int8 runs on the CPU backends.
constexpr bool computes(Precision p) { return p == Precision::FP32 || p == Precision::BF16 || p == Precision::FP16; }

// The same as the descriptor's bit set (bit 1 << p).
constexpr uint32_t precision_mask() {
  uint32_t bits = 0;
  for (Precision p : {Precision::FP32, Precision::BF16, Precision::FP16, Precision::INT8})
    if (computes(p)) bits |= 1u << static_cast<unsigned>(p);
  return bits;
}

}  // namespace pixood::cuda
