// Typed options of the public API: compute backend, precision, scoring variant, position-grid resampling, side
// rounding, backbone family and class selection, with the names the CLI, the Python module and the error messages
// use.
//
// Contract: parse_* accept exactly the names that name() returns and throw pixood::Error naming the valid ones
// otherwise. ClassSelection is resolved against a model's class names when a Session is created.
#pragma once
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace pixood {

// Where the arithmetic runs: a backend by the name it is registered under (the built-in ones, the plugin files of
// $PIXOOD_BACKEND_PLUGINS, register_backend). The constants name the shipped ones; parse_backend() takes any
// registered name, so a plugin is chosen like them. Which of them this build and machine have: available_backends()
// and available_backend_names() (include/pixood/runtime.h).
class BackendKind {
 public:
  constexpr BackendKind() = default;  // cpu
  // Any name: whether a backend is registered under it is checked where it is used (Model::session,
  // Backbone::load), with the registered names in the error; parse_backend() checks at once.
  static BackendKind named(std::string_view name);

  static const BackendKind Ref;   // plain loops with double accumulation: the oracle every other backend is tested against
  static const BackendKind Cpu;   // oneDNN GEMMs + Highway kernels, OpenMP threads
  static const BackendKind Cuda;  // NVIDIA GPUs (built with PIXOOD_CUDA)
  // The cuda backend's own kernels executed on the CPU by an emulation of the GPU (tests and the device check's
  // dry runs: slow, never a GPU figure). Offered where built (PIXOOD_CUDA_EMU) and PIXOOD_CUDA_EMU=1 is set.
  static const BackendKind CudaEmu;

  constexpr std::string_view name() const { return name_; }
  friend constexpr bool operator==(const BackendKind& a, const BackendKind& b) { return a.name_ == b.name_; }
  friend constexpr auto operator<=>(const BackendKind& a, const BackendKind& b) { return a.name_ <=> b.name_; }

 private:
  constexpr explicit BackendKind(std::string_view interned) : name_(interned) {}
  std::string_view name_ = "cpu";  // a literal or a name interned for the process's lifetime
};
inline constexpr BackendKind BackendKind::Ref{"ref"};
inline constexpr BackendKind BackendKind::Cpu{"cpu"};
inline constexpr BackendKind BackendKind::Cuda{"cuda"};
inline constexpr BackendKind BackendKind::CudaEmu{"cuda-emu"};

enum class Precision {
  FP32,
  BF16,  // bf16 operands, fp32 accumulation; LayerNorm statistics and softmax stay fp32
  FP16,  // fp16 operands, fp32 accumulation (GPU backends)
  // int8 linear layers (backbone, patch embedding, decoder): weights quantized per output channel once when the
  // model is prepared, activations per token on the fly, int32 products; LayerNorm, softmax, the residual stream
  // and the scoring in fp32, attention and prototype distances in bf16 (docs/int8.md). CPU backends.
  INT8,
};

// The attention of the GPU backends in fp16/bf16: pixood's own fused kernel, or cuDNN's fused scaled-dot-product
// attention (flash attention; a GPU with cuDNN 9, models without RoPE: DINOv2).
enum class AttentionKernel {
  Own,
  Cudnn,
};

// How DINOv2's learned 37x37 position grid is resampled to the input's patch grid (docs/vit.md#dinov2-position-grid).
enum class PosInterp {
  ScaleOffset,    // torch-hub dinov2_vits14: bicubic with scale_factor (g + 0.1) / 37, no antialias
  Size,           // Hugging Face Dinov2: bicubic to size (gh, gw), no antialias
  SizeAntialias,  // torch-hub *_reg and Hugging Face Dinov2WithRegisters: bicubic to size, antialias
};

// How a resolution label's sides are rounded to the patch size p.
//  Paper:    both sides rounded down to a multiple of p (label 640, p 14, 2048×1024 → 630×308).
//  Original: the long side is the label itself, which must be a multiple of p (the original asserts it).
enum class Rounding { Paper, Original };

// The backbone families (DINOv2: learned position grid; DINOv3: RoPE).
enum class Family { DINOv2, DINOv3 };

// The Neyman–Pearson scoring variants of the paper.
enum class Scoring {
  Baseline,  // float64 linear-space densities, as the original
  Exact,     // float32 log-space densities, searchsorted table lookup
  Lut,       // bilinear interpolation in the model's 200×200 grid
};

std::string_view name(BackendKind kind);
std::string_view name(Precision precision);
std::string_view name(Scoring scoring);
std::string_view name(AttentionKernel kernel);
std::string_view name(PosInterp interp);
std::string_view name(Rounding rounding);
std::string_view name(Family family);
// Any registered backend's name (include/pixood/runtime.h), or a shipped one this build lacks (its absence is then
// reported, with the reason, where it is used); an unknown name throws listing the registered ones.
BackendKind parse_backend(std::string_view text);
Precision parse_precision(std::string_view text);
Scoring parse_scoring(std::string_view text);
AttentionKernel parse_attention(std::string_view text);
PosInterp parse_pos_interp(std::string_view text);
Rounding parse_rounding(std::string_view text);
Family parse_family(std::string_view text);
// Every value of the enum, in declaration order (for help texts and tests); all_backend_kinds(): the shipped ones.
std::vector<BackendKind> all_backend_kinds();
std::vector<Precision> all_precisions();
std::vector<Scoring> all_scorings();
std::vector<AttentionKernel> all_attention_kernels();
std::vector<PosInterp> all_pos_interps();
std::vector<Rounding> all_roundings();

// How many per-input-size plans a Session keeps (least recently used evicted first).
struct PlanLimits {
  size_t max_plans = 4;  // input sizes kept
  // Buffers of all kept plans; the plan in use is never evicted. 0 = automatic: half the bytes of the prepared
  // weights (Model::prepared_bytes() of this backend and precision), at least 64 MiB, which keeps a run over many
  // input sizes within about 1.5 times the memory of one size.
  size_t max_bytes = 0;
  // One frame's working set (its plan's buffers and tables and the Detection's maps), checked from the image's
  // size before anything is allocated: a larger frame is refused with an Error naming the estimate. 0 = no limit.
  size_t max_frame_bytes = size_t{4} << 30;
};

// Which classes `anomaly = 1 − max_c F_c` runs over.
class ClassSelection {
 public:
  // The model's evaluation classes (what it was fitted to score against).
  ClassSelection() = default;
  static ClassSelection model_default() { return {}; }
  static ClassSelection all();
  // Cityscapes train ids 0 and 1 (road, sidewalk).
  static ClassSelection road();
  // Class indices or names, in order (names are matched exactly against the model's class names).
  static ClassSelection list(std::vector<std::string> items);
  // "" (model default) | "all" | "road" | "0,1" | "road,sidewalk" | a mix of indices and names.
  static ClassSelection parse(std::string_view text);

  // The selected indices for a model with these class names and default classes. Throws pixood::Error naming the
  // item that is neither a class name nor an index in range, and the model's classes.
  std::vector<int> resolve(const std::vector<std::string>& class_names, const std::vector<int>& defaults) const;
  // The selection as parse() reads it back.
  std::string text() const;

 private:
  enum class Kind { ModelDefault, All, Road, List };
  Kind kind_ = Kind::ModelDefault;
  std::vector<std::string> items_;
};

}  // namespace pixood
