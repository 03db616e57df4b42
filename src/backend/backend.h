// The backend interface: memory, prepared weights and the short, fixed list of kernels the stages are written
// in, plus two coarse entry points (the whole backbone, the whole head) a device backend may fuse or capture.
// Stages own the algorithm (shapes, checks, the layer loop, the scoring variant); a backend owns the arithmetic
// and the memory. `ref` is the oracle every other backend is tested against. What a new backend implements and
// which tests it must pass: docs/architecture.md.
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "backend/buffer.h"
#include "backend/plugin_abi.h"
#include "core/stopwatch.h"
#include "core/tensor.h"
#include "pixood/image.h"
#include "pixood/options.h"

namespace pixood {

class Resampler;
struct NpParams;
struct UpsampleTables;
struct PreparedBackbone;
struct BackbonePlan;
struct PreparedHead;
struct HeadPlan;
enum class TapLayout;
class Backend;

// What every object a backend makes for later calls (prepared weights, contexts) carries: the backend that made
// it, stamped by Backend::prepare_* / create_context, so that another backend's object is caught (backend_cast).
class BackendObject {
 public:
  virtual ~BackendObject() = default;
  const Backend* owner() const { return owner_; }

 private:
  friend class Backend;
  const Backend* owner_ = nullptr;
};

// A Linear layer's weights after Backend::prepare_linear: packed / converted / uploaded as the backend likes.
class PreparedLinear : public BackendObject {
 public:
  int64_t in_features = 0;
  int64_t out_features = 0;
  Precision precision = Precision::FP32;
  size_t bytes = 0;  // memory the prepared weights hold
};

// Per-class prototype sets after Backend::prepare_prototypes.
class PreparedPrototypes : public BackendObject {
 public:
  int64_t dim = 0;
  std::vector<int64_t> counts;  // prototypes per class
  Precision precision = Precision::FP32;
  size_t bytes = 0;
};

// The Neyman–Pearson model after Backend::prepare_scorer (per-class constants, tables, the LUT).
class PreparedScorer : public BackendObject {
 public:
  int classes = 0;
  bool has_lut = false;
  size_t bytes = 0;
};

// What linear() does after y = x·Wᵀ + b.
struct Epilogue {
  enum class Kind {
    None,
    Gelu,            // y = gelu_erf(y)
    ScaledResidual,  // y = y_before + gamma ⊙ (x·Wᵀ + b): y holds the residual stream on entry
  };
  Kind kind = Kind::None;
  const float* gamma = nullptr;  // [N], ScaledResidual only (backend memory)
};

// Multi-head self-attention over a packed qkv buffer.
struct AttentionShape {
  int64_t tokens = 0;
  int heads = 0;
  int head_dim = 0;
  // 2-D RoPE (DINOv3): per patch token p, cos/sin [P, head_dim] with P = tokens - prefix; the first `prefix`
  // tokens (cls + registers) are not rotated. Null for no RoPE.
  const float* rope_cos = nullptr;
  const float* rope_sin = nullptr;
  int64_t prefix = 0;
  // BF16/FP16: q·kᵀ and p·v with low-precision operands and fp32 accumulation; the softmax stays fp32.
  Precision precision = Precision::FP32;
};

// The stages of a frame, in order (timing marks).
enum class StageId : int { Preprocess, Backbone, Decoder, Prototypes, Scoring, Upsample, kCount };

// Per-plan execution state: whatever a backend builds for one input size and reuses on every frame of it
// (oneDNN primitives, a CUDA graph, streams, events), and the stage timing marks. Made by
// Backend::create_context, used by one thread at a time, destroyed with its plan (so it is bounded by the
// plan cache).
class ExecContext : public BackendObject {
 public:
  // Timing marks. The default reads the host's steady clock; device backends record events instead.
  virtual void begin_frame();
  virtual void mark(StageId stage);
  // Waits until the frame's work is done and its times are known.
  virtual void end_frame();
  double stage_ms(StageId stage) const { return ms_[static_cast<size_t>(stage)]; }
  double total_ms() const { return total_ms_; }

  // How a device backend runs this context's frames as graphs (host backends: nothing captured or replayed).
  struct GraphStatus {
    bool captured = false;       // the plan's frame is captured: later frames replay it
    bool failed = false;         // a capture failed: the frames run kernel by kernel
    uint64_t replays = 0;        // frames run as replays
    bool last_replayed = false;  // the last frame was one
    std::string error;           // why the capture failed
  };
  virtual GraphStatus graph_status() const { return {}; }

 protected:
  std::array<double, static_cast<size_t>(StageId::kCount)> ms_{};
  double total_ms_ = 0;

 private:
  Clock::time_point start_, last_;
};

struct Normalization {
  std::array<float, 3> mean{}, std{};
};

struct PatchGrid {
  int height = 0, width = 0;  // patches
  int64_t patches() const { return static_cast<int64_t>(height) * width; }
};

// The arguments of the kernels below that take more than a few: shapes and buffers by name, so that a call reads
// as what it passes (designated initialisers). Pointers are the backend's memory unless stated otherwise; a stride
// of 0 means packed rows (the row length).

// Backend::preprocess: the caller's image (host memory) → out [3, h, w]: to float, resized and normalised.
struct PreprocessArgs {
  ImageView image;
  Resampler* resize = nullptr;  // null when the size is unchanged: a copy
  Normalization norm;
  float* staging = nullptr;     // [3, H, W] floats for an RGB8 image
  float* out = nullptr;         // [3, h, w]
};

// Backend::patch_embed: input [3, H, W] → tokens [P, D] = im2col(input) · Wᵀ + b, P = grid.patches(); a DINOv3
// remainder at the bottom/right is skipped.
struct PatchEmbedArgs {
  const float* input = nullptr;
  int height = 0, width = 0;  // H, W of input
  int patch = 0;              // p
  PatchGrid grid;
  float* patches = nullptr;   // [P, 3·p·p] scratch
  float* tokens = nullptr;    // [P, D]
};

// Backend::embed_tokens: x [prefix + P, D], prefix = 1 + registers: row 0 = cls (+ pos_cls), rows 1..registers =
// the register tokens, rows prefix.. += pos_patch.
struct EmbedTokensArgs {
  float* x = nullptr;
  int64_t dim = 0;                  // D
  const float* cls = nullptr;       // [D]
  const float* pos_cls = nullptr;   // [D]; null: no position embedding (DINOv3)
  const float* registers = nullptr; // [registers, D]
  int64_t num_registers = 0;
  const float* pos_patch = nullptr; // [P, D]; null: no position embedding (DINOv3)
  int64_t patches = 0;              // P
};

// Backend::layer_norm: row-wise LayerNorm (biased variance), y = (x − μ)/√(σ² + eps)·w + b.
struct LayerNormArgs {
  const float* x = nullptr;  // [M, D] contiguous
  int64_t rows = 0, dim = 0;
  const float* weight = nullptr;  // [D]
  const float* bias = nullptr;    // [D]
  float eps = 1e-6f;
  float* y = nullptr;       // row m at y + m·y_stride; may alias x when packed
  int64_t y_stride = 0;     // ≥ D (0: D)
  int64_t y_pitch() const { return y_stride > 0 ? y_stride : dim; }
};

// Backend::resample_rows: bilinear resampling of row-layout data, in [h·w, C] → out [h'·w', C].
struct ResampleRowsArgs {
  const float* in = nullptr;  // row p at in + p·in_stride
  int64_t in_stride = 0;      // ≥ C (0: C)
  int64_t channels = 0;       // C
  float* out = nullptr;
  float* planes = nullptr;    // C·(h·w + h'·w') floats of scratch
  int64_t in_pitch() const { return in_stride > 0 ? in_stride : channels; }
};

// Backend::min_sq_distance: e [P, D] → out [P, C] = min over class c's prototypes μ of ‖e − μ‖², clamped at 0.
// Never holds a P × ΣK matrix.
struct MinSqDistanceArgs {
  const float* e = nullptr;  // row p at e + p·e_stride
  int64_t rows = 0;          // P
  int64_t e_stride = 0;      // ≥ D (0: D, the prototypes' dimension)
  float* out = nullptr;
  int64_t e_pitch(int64_t dim) const { return e_stride > 0 ? e_stride : dim; }
};

// Backend::np_score: logits, sims, scores [patches, C]: scores = F_c(r_c(logit, sim)) in the chosen variant.
struct NpScoreArgs {
  Scoring variant = Scoring::Exact;
  const float* logits = nullptr;
  const float* sims = nullptr;
  int64_t patches = 0;
  float* scores = nullptr;
};

// Backend::upsample_anomaly: scores [h·w, C] → anomaly [H, W] = 1 − max over `classes` of the bilinearly upsampled
// scores.
struct UpsampleAnomalyArgs {
  const float* scores = nullptr;
  int num_classes = 0;              // C
  std::span<const int> classes;     // host memory, each in 0..C−1
  float* anomaly = nullptr;
  float* per_class = nullptr;       // [classes.size(), H, W]; null: not wanted
  float* scratch = nullptr;         // classes.size()·h·W floats
};

// Backend::class_map: logits [h·w, C] → out [H, W]: arg-max per patch, nearest-neighbour upsampled.
struct ClassMapArgs {
  const float* logits = nullptr;
  int num_classes = 0;           // C ≤ 256
  uint8_t* out = nullptr;
  uint8_t* scratch = nullptr;    // h·w bytes
};

// The kernels of the interface, for Backend::supports(kernel, precision).
enum class Kernel : int {
  Preprocess, PatchEmbed, EmbedTokens, Linear, LayerNorm, Attention, Swiglu, ResampleRows, MinSqDistance,
  Similarity, NpScore, UpsampleAnomaly, ClassMap, kCount
};

class Backend {
 public:
  virtual ~Backend() = default;
  // The name it is registered under (the descriptor's: backend/plugin_abi.h); empty until the registry made it.
  std::string_view name() const { return name_; }
  // Whether `kernel` computes for a model of `precision` (the precision the model's weights are prepared in and
  // its AttentionShape carries: a kernel may compute parts in another one, as int8's attention in bf16). Kernels
  // without a precision argument are asked with the model's precision too.
  virtual bool supports(Kernel kernel, Precision precision) const = 0;
  // Every kernel does: a model of this precision runs here.
  bool supports(Precision precision) const;

  // --- memory ---
  // True when buffers are plain host memory (kernels may then also read and write any host pointer).
  virtual bool host_memory() const = 0;
  // Zero-filled, 64-byte aligned (or the device's alignment); owned by this backend (Buffer::owner).
  virtual Buffer allocate(size_t bytes) = 0;
  // Both refuse another backend's buffer (check_buffer).
  virtual void upload(Buffer& dst, size_t dst_offset, const void* src, size_t bytes) = 0;
  virtual void download(void* dst, const Buffer& src, size_t src_offset, size_t bytes) = 0;
  std::unique_ptr<ExecContext> create_context();
  // allocate + upload.
  Buffer constant(std::span<const float> values);

  // --- weights (prepared once, shared read-only by every context afterwards; each knows this backend) ---
  // weight [N, K] f32, bias [N] f32 or empty.
  std::unique_ptr<PreparedLinear> prepare_linear(const Tensor& weight, const Tensor& bias, Precision precision);
  // One [K_c, D] f32 tensor per class (K_c ≥ 1).
  std::unique_ptr<PreparedPrototypes> prepare_prototypes(const std::vector<Tensor>& classes, Precision precision);
  // Validates the model (throws naming the class at fault).
  std::unique_ptr<PreparedScorer> prepare_scorer(const NpParams& model);

  // --- kernels: every pointer is this backend's memory unless stated otherwise; the arguments: the structs above ---
  virtual void preprocess(ExecContext& ctx, const PreprocessArgs& args) = 0;
  virtual void patch_embed(ExecContext& ctx, const PreparedLinear& proj, const PatchEmbedArgs& args) = 0;
  virtual void embed_tokens(ExecContext& ctx, const EmbedTokensArgs& args) = 0;
  // x [M, K] f32 → y [M, N] f32, with the epilogue.
  virtual void linear(ExecContext& ctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
                      const Epilogue& epilogue) = 0;
  virtual void layer_norm(ExecContext& ctx, const LayerNormArgs& args) = 0;
  // qkv [N, 3·H·d] (q | k | v, each head-major) → out [N, H·d]: softmax(q·kᵀ/√d)·v per head.
  virtual void attention(ExecContext& ctx, const float* qkv, const AttentionShape& shape, float* out) = 0;
  // SwiGLU gate: x12 [M, 2H] → out [M, H] = silu(x12[:, :H]) ⊙ x12[:, H:].
  virtual void swiglu(ExecContext& ctx, const float* x12, int64_t rows, int64_t hidden, float* out) = 0;
  // Bilinear resampling with `resample`'s grid geometry.
  virtual void resample_rows(ExecContext& ctx, Resampler& resample, const ResampleRowsArgs& args) = 0;
  // Min over each class's `prototypes` of the squared distance.
  virtual void min_sq_distance(ExecContext& ctx, const PreparedPrototypes& prototypes,
                               const MinSqDistanceArgs& args) = 0;
  // sims[i] = 1 / (1 + slope · √d2[i]).
  virtual void similarity(ExecContext& ctx, const float* d2, int64_t n, float slope, float* sims) = 0;
  virtual void np_score(ExecContext& ctx, const PreparedScorer& scorer, const NpScoreArgs& args) = 0;
  // Both upsample with `tables`' geometry (the grid h × w → the image H × W).
  virtual void upsample_anomaly(ExecContext& ctx, const UpsampleTables& tables, const UpsampleAnomalyArgs& args) = 0;
  virtual void class_map(ExecContext& ctx, const UpsampleTables& tables, const ClassMapArgs& args) = 0;

  // --- coarse entry points ---
  // The whole backbone: patch embedding, positions or RoPE, the blocks, the tapped final norms. The default is
  // the shared layer loop of stages/backbone.cpp written in the kernels above.
  virtual void run_backbone(ExecContext& ctx, const PreparedBackbone& model, BackbonePlan& plan, const float* input,
                            std::span<const int> taps, float* features, TapLayout layout);
  // The whole head: decoder → prototype distances → similarity → N–P scores → upsample → 1 − max. The default is
  // stages/head.cpp's chain of the kernels above.
  virtual void run_head(ExecContext& ctx, const PreparedHead& model, HeadPlan& plan, const float* features);
  // One whole frame, `frame` calling the kernels in a fixed order with fixed arguments for a plan. The default
  // runs it; a device backend may capture it once per plan and replay it. Only the caller's image (preprocess) and
  // the host destinations of download_in_frame may differ from frame to frame.
  virtual void run_captured(ExecContext& ctx, const std::function<void()>& frame) { frame(); }
  // A frame's output copy, called inside `frame`: ordered after the frame's kernels, and complete when run_captured
  // returns. A device backend stages it through pinned memory. The default is download().
  virtual void download_in_frame(ExecContext& ctx, void* dst, const Buffer& src, size_t src_offset, size_t bytes) {
    download(dst, src, src_offset, bytes);
  }

 protected:
  // What the public create_context / prepare_* call; they stamp the result with this backend.
  virtual std::unique_ptr<ExecContext> make_context() = 0;
  virtual std::unique_ptr<PreparedLinear> make_linear(const Tensor& weight, const Tensor& bias,
                                                      Precision precision) = 0;
  virtual std::unique_ptr<PreparedPrototypes> make_prototypes(const std::vector<Tensor>& classes,
                                                              Precision precision) = 0;
  virtual std::unique_ptr<PreparedScorer> make_scorer(const NpParams& model) = 0;
  // Throws unless `buffer` is empty or this backend's: `what` names the call ("upload").
  void check_buffer(const Buffer& buffer, const char* what) const;
  template <class T>
  T stamp(T object) const {
    object->owner_ = this;
    return object;
  }

 private:
  friend void set_backend_name(Backend& backend, std::string_view name);
  std::string_view name_;  // the descriptor's string (static, or interned by the registry)
};
// What make_with and the registry name a backend they made.
void set_backend_name(Backend& backend, std::string_view name);

// `object` (a prepared weight or a context) as the concrete type T of the backend named `backend`: an object made
// by another backend (or of another type) is an Error naming both backends and `what`, never a wrong cast.
[[noreturn]] void fail_backend_cast(std::string_view backend, const BackendObject& object, const char* what);
template <class T, class Base>
T& backend_cast(Base& object, std::string_view backend, const char* what) {
  auto* p = dynamic_cast<T*>(&object);
  if (p == nullptr) fail_backend_cast(backend, object, what);
  return *p;
}

// A backend as the registry holds it: the C descriptor (backend/plugin_abi.h) seen from C++, or a backend a test
// registers in-process.
struct BackendDescriptor {
  std::string name;
  // Known without making it (empty: the registry makes the backend and asks supports()).
  std::vector<Precision> precisions;
  std::function<int()> devices;          // null: always 1
  std::function<std::string()> status;   // what device 0 is, or why devices() is 0
  std::function<std::shared_ptr<Backend>()> make;
  std::string origin;                    // "built in", a plugin file, "registered" (errors, `pixood backends`)
};
// Adds a backend (a later registration of a name replaces the earlier one and its instance).
void register_backend(BackendDescriptor descriptor);
// A descriptor table as a BackendDescriptor: its size, ABI and name checked, errors naming `origin`.
BackendDescriptor describe_backend(const PixoodBackendTable& table, std::string origin);
using BackendFactory = std::function<std::shared_ptr<Backend>()>;
// Shorthand for the shipped names (BackendKind): always usable, precisions as given (empty: ask it).
void register_backend(BackendKind kind, BackendFactory factory, std::vector<Precision> precisions = {});
// The process's instance of a registered backend (made on first use, shared by every Model and test); throws
// saying why it is absent, or naming the registered backends for an unknown name.
std::shared_ptr<Backend> get_backend(std::string_view name);
std::shared_ptr<Backend> get_backend(BackendKind kind);
// Every registered name, usable here or not, in registration order.
std::vector<std::string> known_backends();
// Why `name` is absent here ("" when it is usable).
std::string backend_status(std::string_view name);
// Throws the first failure to load a file of $PIXOOD_BACKEND_PLUGINS (get_backend throws it too; the listings
// do not, so that a CLI can still be built to report it).
void check_backend_plugins();

}  // namespace pixood
