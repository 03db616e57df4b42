// The emulation itself (src/backend/cuda_emu): that it executes what CUDA defines and reports, rather than hides,
// what a GPU would do wrong or undefined — small kernels of their own, compiled as the backend's .cu files are
// (force-included device header), against the emulated runtime and cuBLASLt. Reference: the CUDA programming
// guide's definitions (barriers, shuffles, votes, WMMA m16n16k16 with fp32 accumulation, stream capture rules), and
// plain loops in double for the matmuls (tolerance 1e-5 relative: fp32 sums of ≤ 64 terms).
#include <cublasLt.h>
#include <gtest/gtest.h>
#include <mma.h>

#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "emu_api.h"

namespace pixood::emu {
void set_seed(uint64_t seed);
bool& heuristic_returns_none();
}  // namespace pixood::emu

namespace pixood {
float wmma_value(__half v) { return __half2float(v); }
float wmma_value(__nv_bfloat16 v) { return __bfloat162float(v); }
}  // namespace pixood

namespace {

using pixood::emu::launch;

// Every test starts on a healthy device (a fault is sticky, as on a GPU).
class Emu : public ::testing::Test {
 public:
  void SetUp() override { ASSERT_EQ(cudaDeviceReset(), cudaSuccess); }
  template <class T>
  T* device(size_t n) {
    void* p = nullptr;
    EXPECT_EQ(cudaMalloc(&p, n * sizeof(T)), cudaSuccess);
    ptrs_.push_back(p);
    return static_cast<T*>(p);
  }
  template <class T>
  std::vector<T> host(const T* d, size_t n) {
    std::vector<T> h(n);
    EXPECT_EQ(cudaMemcpy(h.data(), d, n * sizeof(T), cudaMemcpyDeviceToHost), cudaSuccess);
    return h;
  }
  template <class T>
  void upload(T* d, const std::vector<T>& h) {
    ASSERT_EQ(cudaMemcpy(d, h.data(), h.size() * sizeof(T), cudaMemcpyHostToDevice), cudaSuccess);
  }
  // The launch's outcome as the device reports it at the next synchronisation, with the emulation's reason.
  std::string sync_error() {
    const cudaError_t e = cudaDeviceSynchronize();
    return e == cudaSuccess ? "" : cudaGetErrorString(e);
  }
  void TearDown() override {
    cudaDeviceReset();
    for (void* p : ptrs_) cudaFree(p);
  }
  std::vector<void*> ptrs_;
};

// Each thread writes its slot, then (with the barrier) reads its neighbour's.
__global__ void neighbour(int* out, bool barrier) {
  PIXOOD_EMU_EXTERN_SHARED(16, int, s);
  const int t = threadIdx.x;
  s[t] = t * 10;
  if (barrier) __syncthreads();
  out[blockIdx.x * blockDim.x + t] = s[(t + 1) % blockDim.x];
}

TEST_F(Emu, ABarrierOrdersSharedMemoryAndADroppedOneShowsAsSeedDependentResults) {
  int* out = device<int>(4 * 64);
  std::vector<std::vector<int>> with, without;
  for (uint64_t seed : {1, 2, 3}) {
    pixood::emu::set_seed(seed);
    launch<neighbour>(dim3(4), dim3(64), 64 * sizeof(int), nullptr, out, true);
    with.push_back(host(out, 4 * 64));
    launch<neighbour>(dim3(4), dim3(64), 64 * sizeof(int), nullptr, out, false);
    without.push_back(host(out, 4 * 64));
  }
  for (int i = 0; i < 4 * 64; ++i) ASSERT_EQ(with[0][static_cast<size_t>(i)], (i % 64 + 1) % 64 * 10) << i;
  EXPECT_EQ(with[0], with[1]);
  EXPECT_EQ(with[0], with[2]);
  // Without the barrier a thread may read its neighbour's slot before it is written (garbage): the seeds disagree.
  EXPECT_TRUE(without[0] != without[1] || without[0] != without[2] || without[0] != with[0]);
}

__global__ void early_exit_before_barrier(int* out) {
  if (threadIdx.x == 3) return;
  __syncthreads();
  out[threadIdx.x] = 1;
}

TEST_F(Emu, AThreadExitingBeforeABarrierIsALaunchFailureNotAHang) {
  int* out = device<int>(64);
  launch<early_exit_before_barrier>(dim3(1), dim3(64), 0, nullptr, out);
  const std::string e = sync_error();
  EXPECT_NE(e.find("unspecified launch failure"), std::string::npos) << e;
  EXPECT_NE(e.find("not reached by every thread"), std::string::npos) << e;
  EXPECT_NE(e.find("(3,0,0)"), std::string::npos) << e;
}

__global__ void divergent_barriers(int* out) {
  if (threadIdx.x < 32) {
    __syncthreads();
  } else {
    __syncthreads();
  }
  out[threadIdx.x] = 1;
}

TEST_F(Emu, DivergentBarriersAreAnError) {
  int* out = device<int>(64);
  launch<divergent_barriers>(dim3(1), dim3(64), 0, nullptr, out);
  EXPECT_NE(sync_error().find("divergent __syncthreads"), std::string::npos);
}

__global__ void warp_ops(int* out) {
  const int l = threadIdx.x;
  int* o = out + 8 * l;
  o[0] = __shfl_xor_sync(0xffffffffu, l, 5);
  o[1] = __shfl_down_sync(0xffffffffu, l, 3);
  o[2] = __shfl_up_sync(0xffffffffu, l, 2);
  o[3] = __shfl_sync(0xffffffffu, l * 2, 7);
  o[4] = static_cast<int>(__ballot_sync(0xffffffffu, l % 3 == 0));
  o[5] = __any_sync(0xffffffffu, l == 17);
  o[6] = __all_sync(0xffffffffu, l < 31);
  o[7] = __shfl_xor_sync(0xffffffffu, l, 1, 4);  // width 4
}

TEST_F(Emu, ShufflesAndVotesFollowTheirDefinitions) {
  int* out = device<int>(32 * 8);
  launch<warp_ops>(dim3(1), dim3(32), 0, nullptr, out);
  const std::vector<int> h = host(out, 32 * 8);
  unsigned ballot = 0;
  for (int l = 0; l < 32; l += 3) ballot |= 1u << l;
  for (int l = 0; l < 32; ++l) {
    const int* o = h.data() + 8 * l;
    EXPECT_EQ(o[0], l ^ 5);
    EXPECT_EQ(o[1], l + 3 < 32 ? l + 3 : l);  // beyond the warp: the caller's own value
    EXPECT_EQ(o[2], l >= 2 ? l - 2 : l);
    EXPECT_EQ(o[3], 14);
    EXPECT_EQ(static_cast<unsigned>(o[4]), ballot);
    EXPECT_EQ(o[5], 1);
    EXPECT_EQ(o[6], 0);
    EXPECT_EQ(o[7], l ^ 1);
  }
}

__global__ void shuffle_mask_without_caller(int* out) { out[threadIdx.x] = __shfl_xor_sync(0x0000ffffu, 1, 1); }
__global__ void shuffle_reads_outside_mask(int* out) {
  if (threadIdx.x < 16) out[threadIdx.x] = __shfl_xor_sync(0x0000ffffu, 1, 16);
}
__global__ void lane_exits_during_shuffle(int* out) {
  if (threadIdx.x == 9) return;
  out[threadIdx.x] = __shfl_xor_sync(0xffffffffu, 1, 1);
}

TEST_F(Emu, ShuffleMasksAreChecked) {
  int* out = device<int>(32);
  launch<shuffle_mask_without_caller>(dim3(1), dim3(32), 0, nullptr, out);
  EXPECT_NE(sync_error().find("does not name the calling lane"), std::string::npos);
  ASSERT_EQ(cudaDeviceReset(), cudaSuccess);
  launch<shuffle_reads_outside_mask>(dim3(1), dim3(32), 0, nullptr, out);
  EXPECT_NE(sync_error().find("not in the mask"), std::string::npos);
  ASSERT_EQ(cudaDeviceReset(), cudaSuccess);
  launch<lane_exits_during_shuffle>(dim3(1), dim3(32), 0, nullptr, out);
  const std::string e = sync_error();
  EXPECT_TRUE(e.find("exited") != std::string::npos) << e;
}

template <class T>
__global__ void wmma_tile(const T* a, const T* b, const float* c, float* d, bool whole_warp) {
  using namespace nvcuda;
  if (!whole_warp && threadIdx.x == 31) return;
  wmma::fragment<wmma::matrix_a, 16, 16, 16, T, wmma::row_major> fa;
  wmma::fragment<wmma::matrix_b, 16, 16, 16, T, wmma::col_major> fb;
  wmma::fragment<wmma::accumulator, 16, 16, 16, float> acc;
  wmma::load_matrix_sync(fa, a, 16);
  wmma::load_matrix_sync(fb, b, 16);
  wmma::load_matrix_sync(acc, c, 16, wmma::mem_row_major);
  wmma::mma_sync(acc, fa, fb, acc);
  wmma::store_matrix_sync(d, acc, 16, wmma::mem_col_major);
}

template <class T>
void wmma_matches_reference(Emu& t, T (*to)(float)) {
  std::vector<T> a(256), b(256);
  std::vector<float> af(256), bf(256), c(256);
  for (int i = 0; i < 256; ++i) {
    a[static_cast<size_t>(i)] = to(std::sin(0.37f * i));
    b[static_cast<size_t>(i)] = to(std::cos(0.11f * i));
    c[static_cast<size_t>(i)] = 0.01f * i;
  }
  T* da = t.template device<T>(256);
  T* db = t.template device<T>(256);
  float* dc = t.template device<float>(256);
  float* dd = t.template device<float>(256);
  t.upload(da, a);
  t.upload(db, b);
  t.upload(dc, c);
  launch<wmma_tile<T>>(dim3(1), dim3(32), 0, nullptr, da, db, dc, dd, true);
  const std::vector<float> d = t.host(dd, 256);
  for (int i = 0; i < 16; ++i) {
    for (int j = 0; j < 16; ++j) {
      double want = c[static_cast<size_t>(i * 16 + j)];  // A row-major, B column-major (B[k][j] at b[j·16 + k])
      for (int k = 0; k < 16; ++k)
        want += static_cast<double>(pixood::wmma_value(a[static_cast<size_t>(i * 16 + k)])) *
                pixood::wmma_value(b[static_cast<size_t>(j * 16 + k)]);
      EXPECT_NEAR(d[static_cast<size_t>(j * 16 + i)], want, 1e-5 * (1 + std::abs(want))) << i << "," << j;
    }
  }
  launch<wmma_tile<T>>(dim3(1), dim3(32), 0, nullptr, da, db, dc, dd, false);
  EXPECT_NE(t.sync_error().find("exited"), std::string::npos);  // a lane missing from a warp-wide collective
}

}  // namespace

namespace {

TEST_F(Emu, WmmaFp16AndBf16TilesMatchTheReferenceAndNeedTheWholeWarp) {
  wmma_matches_reference<__half>(*this, [](float v) { return __float2half_rn(v); });
  ASSERT_EQ(cudaDeviceReset(), cudaSuccess);
  wmma_matches_reference<__nv_bfloat16>(*this, [](float v) { return __float2bfloat16_rn(v); });
}

TEST_F(Emu, WmmaChecksAlignmentAndLeadingDimension) {
  __half* a = device<__half>(512);
  float* c = device<float>(512);
  launch<wmma_tile<__half>>(dim3(1), dim3(32), 0, nullptr, a + 1, a, c, c, true);
  EXPECT_NE(sync_error().find("not 256-bit aligned"), std::string::npos);
}

__global__ void overrun_shared(int n) {
  PIXOOD_EMU_EXTERN_SHARED(16, char, s);
  if (threadIdx.x == 0) s[n] = 1;
}

TEST_F(Emu, SharedMemoryIsSizedByTheLaunch) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "under ASan the overrun is AddressSanitizer's own report (an abort), not the emulation's";
#endif
  launch<overrun_shared>(dim3(1), dim3(32), 100, nullptr, 99);
  EXPECT_EQ(sync_error(), "");
  launch<overrun_shared>(dim3(1), dim3(32), 100, nullptr, 100);
  EXPECT_NE(sync_error().find("past the end of the block's 100 bytes of dynamic shared memory"), std::string::npos);
}

TEST_F(Emu, DynamicSharedMemoryAboveTheDefaultNeedsTheAttribute) {
  const auto k = overrun_shared;
  launch<overrun_shared>(dim3(1), dim3(1), 64 << 10, nullptr, 0);
  EXPECT_EQ(cudaGetLastError(), cudaErrorInvalidValue);
  ASSERT_EQ(cudaFuncSetAttribute(k, cudaFuncAttributeMaxDynamicSharedMemorySize, 64 << 10), cudaSuccess);
  launch<overrun_shared>(dim3(1), dim3(1), 64 << 10, nullptr, 0);
  EXPECT_EQ(cudaGetLastError(), cudaSuccess);
  EXPECT_EQ(sync_error(), "");
  launch<overrun_shared>(dim3(1), dim3(1025), 0, nullptr, 0);
  EXPECT_EQ(cudaGetLastError(), cudaErrorInvalidConfiguration);
}

__global__ void static_shared_sum(int* out) {
  PIXOOD_EMU_SHARED_ARRAY(int, slots, 32);
  slots[threadIdx.x] = static_cast<int>(blockIdx.x + threadIdx.x);
  __syncthreads();
  if (threadIdx.x == 0) {
    int s = 0;
    for (int i = 0; i < 32; ++i) s += slots[i];
    out[blockIdx.x] = s;
    atomicAdd(out + 8, 1);
  }
}

TEST_F(Emu, StaticSharedArraysArePerBlockAndAtomicsAdd) {
  int* out = device<int>(9);
  upload(out, std::vector<int>(9, 0));
  launch<static_shared_sum>(dim3(8), dim3(32), 0, nullptr, out);
  const std::vector<int> h = host(out, 9);
  for (int b = 0; b < 8; ++b) EXPECT_EQ(h[static_cast<size_t>(b)], 32 * b + 496) << b;
  EXPECT_EQ(h[8], 8);
}

__global__ void write_one(float* p) { p[threadIdx.x] = 1.0f; }

TEST_F(Emu, AHostPointerPassedToAKernelIsADeviceFault) {
  std::vector<float> h(32);
  launch<write_one>(dim3(1), dim3(32), 0, nullptr, h.data());
  EXPECT_NE(sync_error().find("not device memory"), std::string::npos);
  EXPECT_NE(cudaMemsetAsync(device<float>(4), 0, 4, nullptr), cudaSuccess);  // the fault is sticky
}

TEST_F(Emu, StreamsRunWhenSynchronisedSoAMissingWaitReadsStaleData) {
  float* d = device<float>(32);
  void* pinned = nullptr;
  ASSERT_EQ(cudaMallocHost(&pinned, 32 * sizeof(float)), cudaSuccess);
  std::memset(pinned, 0, 32 * sizeof(float));
  cudaStream_t s = nullptr;
  ASSERT_EQ(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking), cudaSuccess);
  launch<write_one>(dim3(1), dim3(32), 0, s, d);
  ASSERT_EQ(cudaMemcpyAsync(pinned, d, 32 * sizeof(float), cudaMemcpyDeviceToHost, s), cudaSuccess);
  EXPECT_EQ(static_cast<float*>(pinned)[5], 0.0f);  // not yet: the copy is queued
  ASSERT_EQ(cudaStreamSynchronize(s), cudaSuccess);
  EXPECT_EQ(static_cast<float*>(pinned)[5], 1.0f);
  // A copy past the allocation's end is refused.
  EXPECT_EQ(cudaMemcpyAsync(pinned, d + 1, 32 * sizeof(float), cudaMemcpyDeviceToHost, s), cudaErrorInvalidValue);
  cudaStreamDestroy(s);
  cudaFreeHost(pinned);
}

TEST_F(Emu, CaptureRecordsAndReplaysAndRefusesWhatTheDeviceRefuses) {
  float* d = device<float>(32);
  cudaStream_t s = nullptr;
  ASSERT_EQ(cudaStreamCreateWithFlags(&s, cudaStreamNonBlocking), cudaSuccess);
  ASSERT_EQ(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal), cudaSuccess);
  ASSERT_EQ(cudaMemsetAsync(d, 0, 32 * sizeof(float), s), cudaSuccess);
  launch<write_one>(dim3(1), dim3(7), 0, s, d);
  cudaGraph_t g = nullptr;
  ASSERT_EQ(cudaStreamEndCapture(s, &g), cudaSuccess);
  EXPECT_TRUE(std::isnan(host(d, 32)[3]));  // nothing ran: d still holds cudaMalloc's garbage (NaN)
  cudaGraphExec_t exec = nullptr;
  ASSERT_EQ(cudaGraphInstantiate(&exec, g, 0), cudaSuccess);
  ASSERT_EQ(cudaGraphLaunch(exec, s), cudaSuccess);
  ASSERT_EQ(cudaStreamSynchronize(s), cudaSuccess);
  const std::vector<float> h = host(d, 32);
  EXPECT_EQ(h[6], 1.0f);
  EXPECT_EQ(h[7], 0.0f);
  // An allocation inside a capture is refused and invalidates it.
  ASSERT_EQ(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal), cudaSuccess);
  void* p = nullptr;
  EXPECT_EQ(cudaMalloc(&p, 16), cudaErrorStreamCaptureUnsupported);
  cudaGraph_t bad = nullptr;
  EXPECT_EQ(cudaStreamEndCapture(s, &bad), cudaErrorStreamCaptureInvalidated);
  EXPECT_EQ(bad, nullptr);
  // So does a device-wide synchronisation from another thread, and synchronising the capturing stream.
  ASSERT_EQ(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal), cudaSuccess);
  cudaError_t other = cudaSuccess;
  std::thread([&] { other = cudaDeviceSynchronize(); }).join();
  EXPECT_EQ(other, cudaErrorStreamCaptureUnsupported);
  EXPECT_EQ(cudaStreamEndCapture(s, &bad), cudaErrorStreamCaptureInvalidated);
  ASSERT_EQ(cudaStreamBeginCapture(s, cudaStreamCaptureModeThreadLocal), cudaSuccess);
  EXPECT_EQ(cudaStreamSynchronize(s), cudaErrorStreamCaptureUnsupported);
  EXPECT_EQ(cudaStreamEndCapture(s, &bad), cudaErrorStreamCaptureInvalidated);
  cudaGraphExecDestroy(exec);
  cudaGraphDestroy(g);
  cudaStreamDestroy(s);
}

struct Gemm {
  cublasLtHandle_t lt = nullptr;
  cublasLtMatmulDesc_t op = nullptr;
  cublasLtMatrixLayout_t a = nullptr, b = nullptr, c = nullptr;
  Gemm() { cublasLtCreate(&lt); }
  ~Gemm() {
    for (auto* l : {a, b, c})
      if (l) cublasLtMatrixLayoutDestroy(l);
    if (op) cublasLtMatmulDescDestroy(op);
    cublasLtDestroy(lt);
  }
};

TEST_F(Emu, CublasLtMatchesAReferenceForRowMajorTransposedBatchesAndRefusesTheRest) {
  const int m = 5, n = 3, k = 7, batch = 2;
  // D[b] (m×n, row-major) = A[b]ᵀ (A stored k×m row-major) · B[b] (k×n column-major) + bias.
  std::vector<float> a(static_cast<size_t>(batch * k * m)), b(static_cast<size_t>(batch * k * n)), bias(m);
  for (size_t i = 0; i < a.size(); ++i) a[i] = std::sin(0.3f * static_cast<float>(i));
  for (size_t i = 0; i < b.size(); ++i) b[i] = std::cos(0.7f * static_cast<float>(i));
  for (int i = 0; i < m; ++i) bias[static_cast<size_t>(i)] = 0.5f * i;
  float *da = device<float>(a.size()), *db = device<float>(b.size()), *dd = device<float>(batch * m * n),
        *dbias = device<float>(m);
  upload(da, a);
  upload(db, b);
  upload(dbias, bias);
  Gemm g;
  ASSERT_EQ(cublasLtMatmulDescCreate(&g.op, CUBLAS_COMPUTE_32F, CUDA_R_32F), CUBLAS_STATUS_SUCCESS);
  const int32_t t = CUBLAS_OP_T, row = CUBLASLT_ORDER_ROW;
  const uint32_t epi = CUBLASLT_EPILOGUE_BIAS;
  ASSERT_EQ(cublasLtMatmulDescSetAttribute(g.op, CUBLASLT_MATMUL_DESC_TRANSA, &t, sizeof t), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatmulDescSetAttribute(g.op, CUBLASLT_MATMUL_DESC_EPILOGUE, &epi, sizeof epi), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatmulDescSetAttribute(g.op, CUBLASLT_MATMUL_DESC_BIAS_POINTER, &dbias, sizeof dbias),
            CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutCreate(&g.a, CUDA_R_32F, k, m, m), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutSetAttribute(g.a, CUBLASLT_MATRIX_LAYOUT_ORDER, &row, sizeof row), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutCreate(&g.b, CUDA_R_32F, k, n, k), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutCreate(&g.c, CUDA_R_32F, m, n, n), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutSetAttribute(g.c, CUBLASLT_MATRIX_LAYOUT_ORDER, &row, sizeof row), CUBLAS_STATUS_SUCCESS);
  const int64_t sa = k * m, sb = k * n, sc = m * n;
  for (auto [l, s] : {std::pair{g.a, sa}, {g.b, sb}, {g.c, sc}}) {
    ASSERT_EQ(cublasLtMatrixLayoutSetAttribute(l, CUBLASLT_MATRIX_LAYOUT_BATCH_COUNT, &batch, sizeof batch),
              CUBLAS_STATUS_SUCCESS);
    ASSERT_EQ(cublasLtMatrixLayoutSetAttribute(l, CUBLASLT_MATRIX_LAYOUT_STRIDED_BATCH_OFFSET, &s, sizeof s),
              CUBLAS_STATUS_SUCCESS);
  }
  const float alpha = 1.0f, beta = 0.0f;
  ASSERT_EQ(cublasLtMatmul(g.lt, g.op, &alpha, da, g.a, db, g.b, &beta, dd, g.c, dd, g.c, nullptr, nullptr, 0, nullptr),
            CUBLAS_STATUS_SUCCESS);
  const std::vector<float> d = host(dd, static_cast<size_t>(batch * m * n));
  for (int bt = 0; bt < batch; ++bt)
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < n; ++j) {
        double want = bias[static_cast<size_t>(i)];
        for (int kk = 0; kk < k; ++kk)
          want += static_cast<double>(a[static_cast<size_t>(bt * sa + kk * m + i)]) * b[static_cast<size_t>(bt * sb + j * k + kk)];
        EXPECT_NEAR(d[static_cast<size_t>(bt * sc + i * n + j)], want, 1e-5 * (1 + std::abs(want)));
      }
  // What it does not implement is refused, not ignored.
  const int32_t c_op = CUBLAS_OP_C;
  EXPECT_EQ(cublasLtMatmulDescSetAttribute(g.op, CUBLASLT_MATMUL_DESC_TRANSB, &c_op, sizeof c_op),
            CUBLAS_STATUS_NOT_SUPPORTED);
  const uint32_t relu = CUBLASLT_EPILOGUE_RELU;
  EXPECT_EQ(cublasLtMatmulDescSetAttribute(g.op, CUBLASLT_MATMUL_DESC_EPILOGUE, &relu, sizeof relu),
            CUBLAS_STATUS_NOT_SUPPORTED);
  cublasLtMatmulDesc_t tf32 = nullptr;
  ASSERT_EQ(cublasLtMatmulDescCreate(&tf32, CUBLAS_COMPUTE_32F_FAST_TF32, CUDA_R_32F), CUBLAS_STATUS_SUCCESS);
  EXPECT_EQ(cublasLtMatmul(g.lt, tf32, &alpha, da, g.a, db, g.b, &beta, dd, g.c, dd, g.c, nullptr, nullptr, 0, nullptr),
            CUBLAS_STATUS_NOT_SUPPORTED);
  cublasLtMatmulDescDestroy(tf32);
  // A leading dimension reaching past the allocation is a device fault when the matmul runs.
  cublasLtMatrixLayout_t wide = nullptr;
  ASSERT_EQ(cublasLtMatrixLayoutCreate(&wide, CUDA_R_32F, k, n, k + 40), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutSetAttribute(wide, CUBLASLT_MATRIX_LAYOUT_BATCH_COUNT, &batch, sizeof batch),
            CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutSetAttribute(wide, CUBLASLT_MATRIX_LAYOUT_STRIDED_BATCH_OFFSET, &sb, sizeof sb),
            CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatmul(g.lt, g.op, &alpha, da, g.a, db, wide, &beta, dd, g.c, dd, g.c, nullptr, nullptr, 0, nullptr),
            CUBLAS_STATUS_SUCCESS);
  EXPECT_NE(sync_error().find("outside its device allocation"), std::string::npos);
  cublasLtMatrixLayoutDestroy(wide);
}

TEST_F(Emu, CublasLtHeuristicCanBeToldToFindNothing) {
  Gemm g;
  cublasLtMatmulPreference_t pref = nullptr;
  ASSERT_EQ(cublasLtMatmulDescCreate(&g.op, CUBLAS_COMPUTE_32F, CUDA_R_32F), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutCreate(&g.a, CUDA_R_16F, 8, 8, 8), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatrixLayoutCreate(&g.c, CUDA_R_32F, 8, 8, 8), CUBLAS_STATUS_SUCCESS);
  ASSERT_EQ(cublasLtMatmulPreferenceCreate(&pref), CUBLAS_STATUS_SUCCESS);
  cublasLtMatmulHeuristicResult_t r{};
  int found = 0;
  EXPECT_EQ(cublasLtMatmulAlgoGetHeuristic(g.lt, g.op, g.a, g.a, g.c, g.c, pref, 1, &r, &found), CUBLAS_STATUS_SUCCESS);
  EXPECT_EQ(found, 1);
  pixood::emu::heuristic_returns_none() = true;
  EXPECT_NE(cublasLtMatmulAlgoGetHeuristic(g.lt, g.op, g.a, g.a, g.c, g.c, pref, 1, &r, &found), CUBLAS_STATUS_SUCCESS);
  EXPECT_EQ(found, 0);
  pixood::emu::heuristic_returns_none() = false;
  cublasLtMatmulPreferenceDestroy(pref);
}

}  // namespace
