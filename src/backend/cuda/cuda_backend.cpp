// The CUDA backend: device memory, prepared weights (GEMM weights in the precision's type, prototypes padded to
// tiles with their norms, the N–P scorer's tables), every kernel of the interface on the plan context's stream,
// the fused backbone (cuda_backbone.cpp), and frames run through the context (eager, then a CUDA graph).
#include "backend/cuda/cuda_backend.h"

#include <cmath>
#include <limits>

#include "backend/backend.h"
#include "backend/checks.h"
#include "backend/cuda/capabilities.h"
#include "backend/cuda/cuda_backbone.h"
#include "backend/cuda/cuda_context.h"
#include "backend/cuda/gemm.h"
#include "backend/cuda/kernels.h"
#include "backend/resample.h"
#include "backend/scoring.h"
#include "backend/upsample_tables.h"
#include "core/check.h"
#include "core/half.h"
#include "model/np_params.h"

namespace pixood::cuda {

namespace {

// Context scratch slots of the interface kernels.
enum Slot : int { kConvertIn = 1, kConvertOut = 2, kPreprocessTmp = 3 };

void release_device(void* data, void*) { cudaFree(data); }

float round_to(DType t, float v) {
  switch (t) {
    case DType::F32: return v;
    case DType::F16: return f16_to_f32(f32_to_f16(v));
    case DType::BF16: return bf16_to_f32(f32_to_bf16(v));
  }
  return v;
}

template <class T>
DeviceMemory upload_vector(const std::vector<T>& v) {
  return upload_table(v.data(), v.size() * sizeof(T));
}

class CudaPrototypes : public PreparedPrototypes {
 public:
  PrototypeArgs args;  // pointers into the memory below; e, rows, out set per call
  DeviceMemory mu, norm, tiles;
};

class CudaScorer : public PreparedScorer {
 public:
  ScorerArgs args;
  std::vector<DeviceMemory> memory;
};

ResampleAxis identity_axis(int n) {
  ResampleAxis a;
  a.in = a.out = n;
  a.taps = 1;
  a.identity = true;
  return a;
}

class CudaBackend final : public Backend {
 public:
  using Backend::supports;
  bool supports(Kernel, Precision p) const override { return computes(p); }
  bool host_memory() const override { return false; }

  Buffer allocate(size_t bytes) override {
    DeviceMemory m(bytes < 256 ? 256 : bytes);  // zero-filled
    return Buffer(m.release(), bytes, release_device, nullptr, this);
  }
  void upload(Buffer& dst, size_t dst_offset, const void* src, size_t bytes) override {
    check_buffer(dst, "upload");
    PIXOOD_CHECK(dst_offset + bytes <= dst.bytes(), "upload: {} bytes at {} into a buffer of {}", bytes, dst_offset,
                 dst.bytes());
    copy_to_device(static_cast<char*>(dst.data()) + dst_offset, src, bytes);
  }
  void download(void* dst, const Buffer& src, size_t src_offset, size_t bytes) override {
    check_buffer(src, "download");
    PIXOOD_CHECK(src_offset + bytes <= src.bytes(), "download: {} bytes at {} from a buffer of {}", bytes, src_offset,
                 src.bytes());
    copy_to_host(dst, static_cast<const char*>(src.data()) + src_offset, bytes);
  }
  void download_in_frame(ExecContext& ctx, void* dst, const Buffer& src, size_t src_offset, size_t bytes) override {
    check_buffer(src, "download");
    PIXOOD_CHECK(src_offset + bytes <= src.bytes(), "download: {} bytes at {} from a buffer of {}", bytes, src_offset,
                 src.bytes());
    cuda_context(ctx).download(dst, static_cast<const char*>(src.data()) + src_offset, bytes);
  }

 protected:
  std::unique_ptr<ExecContext> make_context() override { return std::make_unique<CudaContext>(); }

  std::unique_ptr<PreparedLinear> make_linear(const Tensor& weight, const Tensor& bias, Precision p) override {
    return cuda::prepare_linear(weight, bias, p);
  }

  std::unique_ptr<PreparedPrototypes> make_prototypes(const std::vector<Tensor>& classes, Precision p) override {
    PIXOOD_CHECK(!classes.empty(), "prototypes: no classes");
    auto r = std::make_unique<CudaPrototypes>();
    const DType t = dtype_of(p);
    r->precision = p;
    r->dim = classes[0].rank() == 2 ? classes[0].dim(1) : 0;
    const int64_t D = r->dim, Dp = (D + 15) / 16 * 16;
    std::vector<int> tiles = {0};
    for (const Tensor& c : classes) {
      PIXOOD_CHECK(c.rank() == 2 && c.dim(0) >= 1 && c.dim(1) == D && D >= 1,
                   "prototypes must be [K, {}] with K >= 1, got {}", D, shape_str(c.shape()));
      r->counts.push_back(c.dim(0));
      tiles.push_back(tiles.back() + static_cast<int>((c.dim(0) + kPrototypeTile - 1) / kPrototypeTile));
    }
    const size_t rows = static_cast<size_t>(tiles.back()) * kPrototypeTile;
    std::vector<float> mu(rows * static_cast<size_t>(Dp), 0.0f);
    std::vector<float> norm(rows, std::numeric_limits<float>::infinity());  // pad rows never win the minimum
    for (size_t c = 0; c < classes.size(); ++c) {
      const std::vector<float> v = classes[c].to_f32_vector();
      for (int64_t k = 0; k < classes[c].dim(0); ++k) {
        const size_t row = static_cast<size_t>(tiles[c]) * kPrototypeTile + static_cast<size_t>(k);
        double sq = 0;
        for (int64_t i = 0; i < D; ++i) {
          const float x = round_to(t, v[static_cast<size_t>(k * D + i)]);  // the norm of what the kernel multiplies
          mu[row * static_cast<size_t>(Dp) + static_cast<size_t>(i)] = x;
          sq += static_cast<double>(x) * x;
        }
        norm[row] = static_cast<float>(sq);
      }
    }
    if (t == DType::F32) {
      r->mu = upload_vector(mu);
    } else {
      std::vector<uint16_t> h(mu.size());
      for (size_t i = 0; i < mu.size(); ++i) h[i] = t == DType::F16 ? f32_to_f16(mu[i]) : f32_to_bf16(mu[i]);
      r->mu = upload_vector(h);
    }
    r->norm = upload_vector(norm);
    r->tiles = upload_vector(tiles);
    r->args.mu = r->mu.get();
    r->args.mu_norm = r->norm.as<float>();
    r->args.class_tiles = r->tiles.as<int>();
    r->args.t = t;
    r->args.classes = static_cast<int>(classes.size());
    r->args.dim = D;
    r->args.dim_pad = Dp;
    r->bytes = r->mu.bytes() + r->norm.bytes() + r->tiles.bytes();
    return r;
  }

  std::unique_ptr<PreparedScorer> make_scorer(const NpParams& model) override {
    const NpScorerTables t = NpScorer(model).tables();  // validates the model
    auto s = std::make_unique<CudaScorer>();
    s->classes = t.classes;
    s->has_lut = !t.lut.empty();
    ScorerArgs& a = s->args;
    a.classes = t.classes;
    auto keep = [&](auto& v) {
      s->memory.push_back(upload_vector(v));
      s->bytes += s->memory.back().bytes();
      return s->memory.back().get();
    };
    a.exact_class = static_cast<const float*>(keep(t.exact_class));
    a.log_x = static_cast<const float*>(keep(t.log_x));
    a.y32 = static_cast<const float*>(keep(t.y32));
    a.inv_seg = static_cast<const float*>(keep(t.inv_seg));
    a.offsets32 = static_cast<const int*>(keep(t.offsets32));
    a.class64 = static_cast<const double*>(keep(t.class64));
    a.ood64 = static_cast<const double*>(keep(t.ood64));
    a.x64 = static_cast<const double*>(keep(t.x64));
    a.y64 = static_cast<const double*>(keep(t.y64));
    a.offsets64 = static_cast<const int*>(keep(t.offsets64));
    if (s->has_lut) {
      a.lut = static_cast<const float*>(keep(t.lut));
      a.nl = t.n_logit;
      a.ns = t.n_sim;
      a.l0 = t.logit0;
      a.s0 = t.sim0;
      a.lscale = t.logit_scale;
      a.sscale = t.sim_scale;
    }
    return s;
  }

 public:
  // The kernels' argument structs are pixood::'s (backend.h); cuda::'s of the same names are the launchers'.
  void preprocess(ExecContext& ctx, const pixood::PreprocessArgs& args) override {
    CudaContext& c = cuda_context(ctx);
    const ImageView& image = args.image;
    Resampler* resize = args.resize;
    if (resize) {
      const PlanarDims i = resize->input();
      PIXOOD_CHECK(i.channels == 3 && i.height == image.height && i.width == image.width,
                   "preprocess: the resampler expects {}x{}, the image is {}x{}", i.width, i.height, image.width,
                   image.height);
    }
    const void* img = c.image_on_device(image);
    if (c.skip()) return;
    PreprocessArgs a;
    a.image = img;
    a.rgb8 = image.format == PixelFormat::RGB8;
    a.row_stride = 3LL * image.width;
    a.rows = c.axis(resize ? resize->rows() : identity_axis(image.height));
    a.cols = c.axis(resize ? resize->cols() : identity_axis(image.width));
    for (int k = 0; k < 3; ++k) {
      a.mean[k] = args.norm.mean[static_cast<size_t>(k)];
      a.std[k] = args.norm.std[static_cast<size_t>(k)];
    }
    a.tmp = static_cast<float*>(c.scratch(kPreprocessTmp, sizeof(float) * 3 * static_cast<size_t>(a.rows.in) *
                                                              static_cast<size_t>(a.cols.out)));
    a.out = args.out;
    cuda::preprocess(c.stream(), a);
  }

  void patch_embed(ExecContext& ctx, const PreparedLinear& proj, const PatchEmbedArgs& a) override {
    CudaContext& c = cuda_context(ctx);
    if (c.skip()) return;
    im2col(c.stream(), a.input, a.height, a.width, a.patch, a.grid.height, a.grid.width, 1, a.patches, DType::F32);
    linear(ctx, proj, a.patches, a.grid.patches(), a.tokens, Epilogue{});
  }

  void embed_tokens(ExecContext& ctx, const EmbedTokensArgs& a) override {
    CudaContext& c = cuda_context(ctx);
    if (c.skip()) return;
    cuda::embed_tokens(c.stream(), a.x, a.dim, a.cls, a.pos_cls, a.registers, a.num_registers, a.pos_patch, a.patches,
                       1, 0);
  }

  void linear(ExecContext& ctx, const PreparedLinear& layer, const float* x, int64_t rows, float* y,
              const Epilogue& e) override {
    CudaContext& c = cuda_context(ctx);
    if (c.skip() || rows <= 0) return;
    const auto& l = backend_cast<const CudaLinear>(layer, name(), "a linear layer");
    const void* a = x;
    if (l.wt != DType::F32) {  // the GEMM's operands share one type: the activations are rounded once here
      void* conv = c.scratch(kConvertIn, static_cast<size_t>(rows * l.a_pitch) * dtype_bytes(l.wt));
      if (l.a_pitch == l.in_features)
        convert(c.stream(), x, DType::F32, conv, l.wt, rows * l.in_features);
      else  // rows padded to 16 bytes (gemm.h)
        convert_rows(c.stream(), x, DType::F32, l.in_features, conv, l.wt, l.a_pitch, rows, l.in_features);
      a = conv;
    }
    switch (e.kind) {
      case Epilogue::Kind::None: gemm(c, l, a, rows, y, DType::F32); break;
      case Epilogue::Kind::Gelu:
        gemm(c, l, a, rows, y, DType::F32);
        gelu_inplace(c.stream(), y, DType::F32, rows * l.out_features);
        break;
      case Epilogue::Kind::ScaledResidual:
        PIXOOD_CHECK(e.gamma != nullptr, "linear: the scaled residual needs gamma");
        gemm(c, l, a, rows, y, DType::F32, e.gamma);
        break;
    }
  }

  void layer_norm(ExecContext& ctx, const pixood::LayerNormArgs& args) override {
    CudaContext& c = cuda_context(ctx);
    if (c.skip()) return;
    LayerNormArgs a;
    a.x = args.x;
    a.rows = args.rows;
    a.dim = args.dim;
    a.weight = args.weight;
    a.bias = args.bias;
    a.eps = args.eps;
    a.y = args.y;
    a.yt = DType::F32;
    a.y_stride = args.y_pitch();
    cuda::layer_norm(c.stream(), a);
  }

  void attention(ExecContext& ctx, const float* qkv, const AttentionShape& s, float* out) override {
    CudaContext& c = cuda_context(ctx);
    PIXOOD_CHECK(s.head_dim >= 1 && s.head_dim <= max_attention_head_dim() && (!s.rope_cos || s.head_dim % 2 == 0),
                 "CUDA attention: head dimension {} is not supported (1 to {}, even with RoPE)", s.head_dim,
                 max_attention_head_dim());
    if (c.skip()) return;
    AttentionArgs a;
    a.tokens = s.tokens;
    a.heads = s.heads;
    a.head_dim = s.head_dim;
    a.rope_cos = s.rope_cos;
    a.rope_sin = s.rope_sin;
    a.prefix = s.prefix;
    a.t = dtype_of(s.precision);
    const int64_t n_in = s.tokens * 3 * s.heads * s.head_dim, n_out = s.tokens * s.heads * s.head_dim;
    if (a.t == DType::F32) {
      a.qkv = qkv;
      a.out = out;
      cuda::attention(c.stream(), a);
      return;
    }
    void* in_t = c.scratch(kConvertIn, static_cast<size_t>(n_in) * 2);
    void* out_t = c.scratch(kConvertOut, static_cast<size_t>(n_out) * 2);
    convert(c.stream(), qkv, DType::F32, in_t, a.t, n_in);
    a.qkv = in_t;
    a.out = out_t;
    cuda::attention(c.stream(), a);
    convert(c.stream(), out_t, a.t, out, DType::F32, n_out);
  }

  void swiglu(ExecContext& ctx, const float* x12, int64_t rows, int64_t hidden, float* out) override {
    CudaContext& c = cuda_context(ctx);
    if (c.skip()) return;
    cuda::swiglu(c.stream(), x12, DType::F32, rows, hidden, out);
  }

  void resample_rows(ExecContext& ctx, Resampler& resample, const ResampleRowsArgs& a) override {
    CudaContext& c = cuda_context(ctx);
    PIXOOD_CHECK(resample.input().channels == a.channels, "resample_rows: {} channels, the resampler has {}",
                 a.channels, resample.input().channels);
    if (c.skip()) return;
    cuda::resample_rows(c.stream(), c.axis(resample.rows()), c.axis(resample.cols()), a.in, a.in_pitch(), a.channels,
                        a.out);
  }

  void min_sq_distance(ExecContext& ctx, const PreparedPrototypes& prototypes, const MinSqDistanceArgs& args) override {
    CudaContext& c = cuda_context(ctx);
    if (c.skip()) return;
    PrototypeArgs a = backend_cast<const CudaPrototypes>(prototypes, name(), "prototypes").args;
    a.e = args.e;
    a.rows = args.rows;
    a.e_stride = args.e_pitch(prototypes.dim);
    a.out = args.out;
    cuda::min_sq_distance(c.stream(), a);
  }

  void similarity(ExecContext& ctx, const float* d2, int64_t n, float slope, float* sims) override {
    CudaContext& c = cuda_context(ctx);
    if (c.skip()) return;
    cuda::similarity(c.stream(), d2, n, slope, sims);
  }

  void np_score(ExecContext& ctx, const PreparedScorer& scorer, const NpScoreArgs& a) override {
    CudaContext& c = cuda_context(ctx);
    const auto& s = backend_cast<const CudaScorer>(scorer, name(), "a scorer");
    require_lut(s.has_lut, a.variant, "scoring");
    if (c.skip()) return;
    const ScoreVariant v = a.variant == Scoring::Baseline ? ScoreVariant::Baseline
                           : a.variant == Scoring::Exact  ? ScoreVariant::Exact
                                                          : ScoreVariant::Lut;
    cuda::np_score(c.stream(), s.args, v, a.logits, a.sims, a.patches, a.scores);
  }

  void upsample_anomaly(ExecContext& ctx, const UpsampleTables& t, const UpsampleAnomalyArgs& a) override {
    CudaContext& c = cuda_context(ctx);
    PIXOOD_CHECK(!a.classes.empty(), "upsample: no classes selected");
    for (int k : a.classes)
      PIXOOD_CHECK(k >= 0 && k < a.num_classes, "upsample: class {} out of range 0..{}", k, a.num_classes - 1);
    if (c.skip()) return;
    cuda::upsample_anomaly(c.stream(), c.axis(t.rows), c.axis(t.cols), a.scores, a.num_classes, c.ints(a.classes),
                           static_cast<int>(a.classes.size()), a.anomaly, a.per_class);
  }

  void class_map(ExecContext& ctx, const UpsampleTables& t, const ClassMapArgs& a) override {
    CudaContext& c = cuda_context(ctx);
    PIXOOD_CHECK(a.num_classes >= 1 && a.num_classes <= 256, "class map: {} classes do not fit 8 bits",
                 a.num_classes);
    if (c.skip()) return;
    cuda::class_map(c.stream(), c.ints(t.nearest_rows), c.ints(t.nearest_cols), t.out_h(), t.out_w(), t.grid_w(),
                    a.logits, a.num_classes, a.out);
  }

  void run_backbone(ExecContext& ctx, const PreparedBackbone& model, BackbonePlan& plan, const float* input,
                    std::span<const int> taps, float* features, TapLayout layout) override {
    fused_backbone(cuda_context(ctx), model, plan, input, taps, features, layout);
  }

  void run_captured(ExecContext& ctx, const std::function<void()>& frame) override { cuda_context(ctx).run(frame); }
};

struct DeviceInfo {
  int usable = 0;
  std::string status;
};

const DeviceInfo& device_info() {
  static const DeviceInfo info = [] {
    DeviceInfo d;
    int n = 0;
    const cudaError_t e = cudaGetDeviceCount(&n);
    if (e != cudaSuccess || n == 0) {
      cudaGetLastError();
      d.status = e == cudaSuccess ? "no CUDA device is visible"
                                  : std::string("no usable CUDA driver or device (cudaGetDeviceCount: ") +
                                        cudaGetErrorString(e) + ")";
      return d;
    }
    cudaDeviceProp p{};
    if (cudaGetDeviceProperties(&p, 0) != cudaSuccess) {
      cudaGetLastError();
      d.status = "cudaGetDeviceProperties failed for GPU 0";
      return d;
    }
    d.status = std::string("GPU 0: ") + p.name + ", compute capability " + std::to_string(p.major) + "." +
               std::to_string(p.minor) + ", " + std::to_string(p.totalGlobalMem >> 20) + " MiB";
    if (p.major < 8) {
      d.status += " (this build needs compute capability 8.0 or newer)";
      return d;
    }
    d.usable = n;
    return d;
  }();
  return info;
}

}  // namespace

int device_count() { return device_info().usable; }
std::string device_status() { return device_info().status; }

std::unique_ptr<Backend> make_backend() {
  PIXOOD_CHECK(device_count() > 0, "the cuda backend has no device: {}", device_status());
  return std::make_unique<CudaBackend>();
}

}  // namespace pixood::cuda
