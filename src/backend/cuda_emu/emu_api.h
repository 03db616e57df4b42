// The control table of cuda-emu's plugin (libpixood_cuda_emu.so exports it as pixood_cuda_emu_api, beside the
// backend descriptor of backend/plugin_abi.h): the scheduling seed, what ran, and the switches tests use to reach
// paths a GPU takes rarely. No CUDA header here.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace pixood::emu {

inline constexpr int kEmuApiAbi = 1;
inline constexpr const char* kEmuApiEntry = "pixood_cuda_emu_api";

struct EmuStats {
  uint64_t kernels = 0;               // kernel launches executed
  uint64_t graph_launches = 0;        // cudaGraphLaunch calls
  uint64_t gemms = 0;                 // cublasLtMatmul calls executed
  uint64_t low_alignment_gemms = 0;   // of which an operand's rows were not 16-byte aligned (a slow kernel on a GPU)
  uint64_t bytes_allocated = 0;       // device memory live now
};

struct EmuApi {
  int abi;
  // The seed of the thread and block orders (default: $PIXOOD_CUDA_EMU_SEED, else 1).
  void (*set_seed)(uint64_t seed);
  uint64_t (*seed)();
  // Every kernel executed in this process so far, by its qualified name with template arguments.
  std::vector<std::string> (*launched_kernels)();
  // When on, cublasLtMatmulAlgoGetHeuristic finds no algorithm (as cuBLASLt may for an unusual layout).
  void (*set_heuristic_returns_none)(bool none);
  EmuStats (*stats)();
  void (*reset_stats)();
  // When on, every cudaStreamEndCapture reports the capture invalidated (a capture failure, as a GPU may give).
  void (*set_fail_captures)(bool fail);
  // Called (outside the emulation's lock, on the capturing thread) right after every cudaStreamBeginCapture:
  // lets a test act while a capture is open. Null: none.
  void (*set_capture_hook)(void (*hook)(void* arg), void* arg);
};

}  // namespace pixood::emu
