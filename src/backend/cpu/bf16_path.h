// Which way the CPU backend runs bf16 on this machine (backend/cpu/onednn_context.cpp probes it).
#pragma once
#include <optional>
#include <string_view>

namespace pixood::cpu {

// How `Precision::BF16` GEMMs run on this CPU. Native: oneDNN bf16 matmul (AVX-512 BF16, AMX, or oneDNN's own
// AVX-512 emulation). Fp32Kernels, where oneDNN has no bf16 matmul (AVX2 machines: oneDNN 2.6 cannot create
// one): the fp32 kernels on operands rounded to bf16 — the same products (exact in f32) with fp32 accumulation,
// so the same math, at about fp32 speed. Probed once (a bf16 matmul primitive descriptor).
enum class Bf16Path { Native, Fp32Kernels };
Bf16Path bf16_path();
bool bf16_native_available();
std::string_view bf16_path_name(Bf16Path path);
// Tests: force a path (Fp32Kernels runs everywhere, Native only where available); nullopt = probed. Read when
// linear layers and prototypes are prepared and on each attention call.
void set_bf16_path_for_testing(std::optional<Bf16Path> path);

}  // namespace pixood::cpu
