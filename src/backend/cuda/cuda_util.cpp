// Error reporting and allocations of the CUDA backend.
#include "backend/cuda/cuda_util.h"

#include <cstring>

#include "backend/cuda/cuda_context.h"
#include "core/check.h"

namespace pixood::cuda {

cudaStream_t transfer_stream() {
  static const cudaStream_t s = [] {
    cudaStream_t t = nullptr;
    PIXOOD_CUDA_CHECK(cudaStreamCreateWithFlags(&t, cudaStreamNonBlocking));
    return t;
  }();
  return s;
}

void fail_cuda(const char* what, cudaError_t error) {
  fail("CUDA: {} failed: {} ({})", what, cudaGetErrorString(error), cudaGetErrorName(error));
}

void fail_cublas(const char* what, cublasStatus_t status) {
  fail("cuBLASLt: {} failed: {} (status {})", what, cublasLtGetStatusString(status), static_cast<int>(status));
}

void check_launch(const char* kernel) {
  const cudaError_t e = cudaGetLastError();
  if (e != cudaSuccess) fail("CUDA: launching kernel '{}' failed: {} ({})", kernel, cudaGetErrorString(e), cudaGetErrorName(e));
}

int max_dynamic_smem() {
  static const int bytes = [] {
    int device = 0, v = 0;
    PIXOOD_CUDA_CHECK(cudaGetDevice(&device));
    PIXOOD_CUDA_CHECK(cudaDeviceGetAttribute(&v, cudaDevAttrMaxSharedMemoryPerBlockOptin, device));
    return v;
  }();
  return bytes;
}

DeviceMemory::DeviceMemory(size_t bytes) : bytes_(bytes) {
  if (bytes == 0) return;
  const cudaError_t e = cudaMalloc(&ptr_, bytes);
  if (e != cudaSuccess) {
    ptr_ = nullptr;
    fail("CUDA: cannot allocate {} bytes of device memory: {}", bytes, cudaGetErrorString(e));
  }
  PIXOOD_CUDA_CHECK(cudaMemsetAsync(ptr_, 0, bytes, transfer_stream()));
  PIXOOD_CUDA_CHECK(cudaStreamSynchronize(transfer_stream()));
}

DeviceMemory::~DeviceMemory() {
  if (ptr_) cudaFree(ptr_);
}

PinnedMemory::PinnedMemory(size_t bytes) : bytes_(bytes) {
  if (bytes == 0) return;
  const cudaError_t e = cudaMallocHost(&ptr_, bytes);
  if (e != cudaSuccess) {
    ptr_ = nullptr;
    fail("CUDA: cannot allocate {} bytes of pinned host memory: {}", bytes, cudaGetErrorString(e));
  }
  std::memset(ptr_, 0, bytes);
}

PinnedMemory::~PinnedMemory() {
  if (ptr_) cudaFreeHost(ptr_);
}

void copy_to_device(void* dst, const void* src, size_t bytes) {
  if (!bytes) return;
  wait_for_this_threads_work();  // a kernel of this thread may still read dst
  PIXOOD_CUDA_CHECK(cudaMemcpyAsync(dst, src, bytes, cudaMemcpyHostToDevice, transfer_stream()));
  // A pageable source is staged before the call returns, but the DMA lands only by the stream's end.
  PIXOOD_CUDA_CHECK(cudaStreamSynchronize(transfer_stream()));
}

void copy_to_host(void* dst, const void* src, size_t bytes) {
  if (!bytes) return;
  wait_for_this_threads_work();  // a kernel of this thread may still write src
  PIXOOD_CUDA_CHECK(cudaMemcpyAsync(dst, src, bytes, cudaMemcpyDeviceToHost, transfer_stream()));
  PIXOOD_CUDA_CHECK(cudaStreamSynchronize(transfer_stream()));
}

DeviceMemory upload_table(const void* data, size_t bytes) {
  DeviceMemory m(bytes);
  copy_to_device(m.get(), data, bytes);
  return m;
}

}  // namespace pixood::cuda
