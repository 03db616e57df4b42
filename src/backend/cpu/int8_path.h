// How the CPU backend's int8 products run on this CPU (backend/cpu/int8_path.cpp probes it once).
#pragma once
#include <optional>
#include <string_view>

namespace pixood::cpu {

// Exact8: oneDNN's int8 matmul sums the u8 × s8 products straight into int32 (VNNI vpdpbusd, AMX): 8-bit weights
// (Q_w = 127). Pairs16: it has no VNNI and adds each pair of u8 × s8 products in a saturating int16 first
// (vpmaddubsw: AVX2, AVX-512 without VNNI), which 8-bit weights can overflow (2 · 255 · 127 > 32767; the s8
// activations are offset by 128 to u8 inside oneDNN): 7-bit weights (Q_w = 64, 2 · 255 · 64 ≤ 32767), so the
// products are exact there too. None: no int8 matmul (Precision::INT8 is not offered).
// The probe runs a product whose pair sums would saturate and checks it against its exact value.
enum class Int8Path { Exact8, Pairs16, None };
Int8Path int8_path();
// Q_w for the path: 127, 64 (0 for None).
int int8_weight_max(Int8Path path);
std::string_view int8_path_name(Int8Path path);
// Tests: force a path (Pairs16 runs everywhere int8 runs; Exact8 only where probed); nullopt = probed. Read when
// linear layers are prepared.
void set_int8_path_for_testing(std::optional<Int8Path> path);
Int8Path probed_int8_path();

}  // namespace pixood::cpu
