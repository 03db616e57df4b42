// The CUDA backend's kernel launchers: plain host functions over device pointers, each enqueuing its kernel(s) on
// `stream` (so they can be captured into a graph). The .cu files implement them; the host code (cuda_*.cpp) calls
// them. Activations are fp32 or the precision's 16-bit type (DType); accumulations, LayerNorm statistics, the
// softmax and every epilogue are fp32.
#pragma once
#include <cuda_runtime.h>

#include <cstddef>
#include <cstdint>

namespace pixood::cuda {

// Throw pixood::Error (defined in cuda_util.cpp): a kernel launch failed (cudaGetLastError), or a call did.
void check_launch(const char* kernel);
[[noreturn]] void fail_cuda(const char* what, cudaError_t error);
// The current device's opt-in shared memory per block (bytes): the most a kernel's dynamic tiles may take.
int max_dynamic_smem();

enum class DType : int { F32 = 0, F16 = 1, BF16 = 2 };
inline size_t dtype_bytes(DType t) { return t == DType::F32 ? 4 : 2; }

// y = x converted, n elements.
void convert(cudaStream_t s, const void* x, DType xt, void* y, DType yt, int64_t n);
// Rows of `cols` elements, x_pitch and y_pitch elements apart: y = x converted (the padding of y is left alone).
void convert_rows(cudaStream_t s, const void* x, DType xt, int64_t x_pitch, void* y, DType yt, int64_t y_pitch,
                  int64_t rows, int64_t cols);
// x = gelu_erf(x) in place (exact erf GELU, as torch.nn.GELU()).
void gelu_inplace(cudaStream_t s, void* x, DType t, int64_t n);
// x12 [rows, 2·hidden] → out [rows, hidden] = silu(x12[:, :hidden]) ⊙ x12[:, hidden:], both of type t.
void swiglu(cudaStream_t s, const void* x12, DType t, int64_t rows, int64_t hidden, void* out);
// sims = 1 / (1 + slope · √d2).
void similarity(cudaStream_t s, const float* d2, int64_t n, float slope, float* sims);
// y [rows, cols] += gamma[col] ⊙ t [rows, cols].
void scaled_add(cudaStream_t s, float* y, const float* t, const float* gamma, int64_t rows, int64_t cols);
// LayerScale folded into a Linear layer: w_out [rows, cols] = gamma[row] · w [rows, cols] (type t, computed in fp32
// from w), b_out [rows] = gamma ⊙ b (fp32; b may be null: then b_out = 0).
void fold_scale(cudaStream_t s, const void* w, DType t, const float* gamma, const float* b, int64_t rows, int64_t cols,
                void* w_out, float* b_out);

// Token assembly of `frames` frames of 1 + registers + patches rows each, `frame_rows` apart: row 0 = cls
// (+ pos_cls), rows 1..registers = registers, the patch rows = patch_tokens [frames · patches, dim] (null: the rows
// already in x) + pos_patch [patches, dim] (null: none).
void embed_tokens(cudaStream_t s, float* x, int64_t dim, const float* cls, const float* pos_cls, const float* registers,
                  int64_t num_registers, const float* pos_patch, int64_t patches, int frames, int64_t frame_rows,
                  const float* patch_tokens = nullptr);
// input [frames, 3, H, W] f32 → patches [frames · gh · gw, 3·p·p] of type t (conv weight order: channel, ky, kx),
// rows `pitch` elements apart (0: 3·p·p; the padding is left alone); a remainder at the bottom/right is skipped.
void im2col(cudaStream_t s, const float* input, int height, int width, int patch, int grid_h, int grid_w, int frames,
            void* patches, DType t, int64_t pitch = 0);

// Row LayerNorm (biased variance, two passes in fp32) of x [rows, dim] f32 → y of type yt. Rows come in groups of
// `group_rows`: row j of group g is read at x + (g·x_group_rows + j)·dim and written at
// y + g·y_group_stride + j·y_stride (elements). One group: group_rows = rows. y may alias x (same layout).
struct LayerNormArgs {
  const float* x = nullptr;
  int64_t rows = 0, dim = 0;
  const float* weight = nullptr;
  const float* bias = nullptr;
  float eps = 1e-6f;
  void* y = nullptr;
  DType yt = DType::F32;
  int64_t y_stride = 0;
  int64_t group_rows = 0, x_group_rows = 0, y_group_stride = 0;
};
void layer_norm(cudaStream_t s, const LayerNormArgs& a);

// Fused multi-head attention (flash-style: online softmax over key tiles, the N×N scores never stored) of
// `frames` frames: qkv [frames, N, 3·H·d] → out [frames, N, H·d], both of type t. fp16/bf16: tensor-core tiles
// with fp32 accumulation, fp32 softmax; fp32: CUDA-core fp32. Optional 2-D RoPE (rotate-half) on the patch tokens
// t ≥ prefix with cos/sin [N − prefix, d] f32. head_dim ≤ 128.
struct AttentionArgs {
  const void* qkv = nullptr;
  void* out = nullptr;
  DType t = DType::F32;
  int64_t tokens = 0;
  int heads = 0, head_dim = 0;
  const float* rope_cos = nullptr;
  const float* rope_sin = nullptr;
  int64_t prefix = 0;
  int frames = 1;
};
int max_attention_head_dim();
void attention(cudaStream_t s, const AttentionArgs& a);

// Per-class nearest-prototype squared distance with the minimum fused into the GEMM tiles:
// out[r, c] = max(0, ‖e_r‖² + min over class c's prototypes (‖μ‖² − 2 e_r·μ)). Prototypes are stored per class
// padded to whole tiles of kPrototypeTile rows (pad rows: μ = 0, ‖μ‖² = +inf), D padded to a multiple of 16 with
// zeros; e [rows, dim] f32 with a row stride, converted to t on load (the norms of the rounded vectors).
inline constexpr int kPrototypeTile = 64;
struct PrototypeArgs {
  const void* mu = nullptr;        // [tiles · kPrototypeTile, dim_pad] of type t
  const float* mu_norm = nullptr;  // [tiles · kPrototypeTile]
  const int* class_tiles = nullptr;  // [classes + 1]: class c owns tiles class_tiles[c] .. class_tiles[c+1]
  DType t = DType::F32;
  int classes = 0;
  int64_t dim = 0, dim_pad = 0;
  const float* e = nullptr;
  int64_t rows = 0, e_stride = 0;
  float* out = nullptr;            // [rows, classes]
};
void min_sq_distance(cudaStream_t s, const PrototypeArgs& a);

// The N–P scorer's constants on the device (NpScorer::tables() uploaded): see backend/scoring.h for the variants.
struct ScorerArgs {
  int classes = 0;
  // lut: values [C, ns, nl]; u = clamp((l − l0) · lscale, 0, nl − 1), v likewise for the sim.
  const float* lut = nullptr;
  int nl = 0, ns = 0;
  float l0 = 0, s0 = 0, lscale = 0, sscale = 0;
  // exact: per class 11 constants (m0, m1, k, w0, w1, ko, wo0, wo1, g0, g1, c0); tables concatenated with offsets
  const float* exact_class = nullptr;
  const float* log_x = nullptr;
  const float* y32 = nullptr;
  const float* inv_seg = nullptr;
  const int* offsets32 = nullptr;  // [C + 1]
  // baseline: per class 6 doubles (m0, m1, k, w0, w1, log_norm), the OOD's 6, tables (x, y) with offsets
  const double* class64 = nullptr;
  const double* ood64 = nullptr;
  const double* x64 = nullptr;
  const double* y64 = nullptr;
  const int* offsets64 = nullptr;  // [C + 1]
};
enum class ScoreVariant : int { Baseline = 0, Exact = 1, Lut = 2 };
void np_score(cudaStream_t s, const ScorerArgs& a, ScoreVariant v, const float* logits, const float* sims,
              int64_t patches, float* scores);

// One axis of a separable resampling: output o reads count[o] inputs index[o·taps + k] with weights weight[o·taps + k]
// (backend/resample.h's ResampleAxis on the device; an identity axis is one tap of weight 1).
struct Axis {
  int in = 0, out = 0, taps = 0;
  const int* count = nullptr;
  const int* index = nullptr;
  const float* weight = nullptr;
};

// The image (device memory: RGB8 interleaved with a row stride in bytes, or planar f32 [3, H, W]) → out [3, h, w]:
// to float (RGB8 / 255), horizontal pass into tmp [3, H, w], vertical pass, then (x − mean) / std.
struct PreprocessArgs {
  const void* image = nullptr;
  bool rgb8 = true;
  int64_t row_stride = 0;  // bytes (RGB8)
  Axis rows, cols;
  float mean[3] = {0, 0, 0}, std[3] = {1, 1, 1};
  float* tmp = nullptr;
  float* out = nullptr;
};
void preprocess(cudaStream_t s, const PreprocessArgs& a);

// Rows [h·w, C] (row p at in + p·in_stride) → [h'·w', C], horizontal taps first, then vertical (as the host).
void resample_rows(cudaStream_t s, Axis rows, Axis cols, const float* in, int64_t in_stride, int64_t channels,
                   float* out);

// scores [h·w, C] → anomaly [H, W] = 1 − max over `chosen` (device list of n_chosen class indices) of the
// bilinearly upsampled scores; per_class [n_chosen, H, W] when non-null.
void upsample_anomaly(cudaStream_t s, Axis rows, Axis cols, const float* scores, int num_classes, const int* chosen,
                      int n_chosen, float* anomaly, float* per_class);
// logits [h·w, C] → out [H, W]: first arg-max per patch, nearest rows/cols (device tables [H], [W]).
void class_map(cudaStream_t s, const int* nearest_rows, const int* nearest_cols, int out_h, int out_w, int grid_w,
               const float* logits, int num_classes, uint8_t* out);

}  // namespace pixood::cuda
