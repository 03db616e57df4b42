// Host-side CUDA helpers of the CUDA backend: error checks that throw pixood::Error, and owning device and pinned
// host allocations.
#pragma once
#include <cublasLt.h>
#include <cuda_runtime.h>

#include <cstddef>
#include <utility>

#include "backend/cuda/kernels.h"

namespace pixood::cuda {

[[noreturn]] void fail_cublas(const char* what, cublasStatus_t status);

#define PIXOOD_CUDA_CHECK(expr)                                              \
  do {                                                                       \
    const cudaError_t pixood_cuda_err_ = (expr);                             \
    if (pixood_cuda_err_ != cudaSuccess) ::pixood::cuda::fail_cuda(#expr, pixood_cuda_err_); \
  } while (0)
#define PIXOOD_CUBLAS_CHECK(expr)                                            \
  do {                                                                       \
    const cublasStatus_t pixood_cublas_st_ = (expr);                         \
    if (pixood_cublas_st_ != CUBLAS_STATUS_SUCCESS) ::pixood::cuda::fail_cublas(#expr, pixood_cublas_st_); \
  } while (0)

// Device memory (cudaMalloc, zero-filled), released with cudaFree.
class DeviceMemory {
 public:
  DeviceMemory() = default;
  explicit DeviceMemory(size_t bytes);
  DeviceMemory(DeviceMemory&& o) noexcept { swap(o); }
  DeviceMemory& operator=(DeviceMemory&& o) noexcept {
    DeviceMemory(std::move(o)).swap(*this);
    return *this;
  }
  ~DeviceMemory();
  void* get() const { return ptr_; }
  template <class T>
  T* as() const { return static_cast<T*>(ptr_); }
  size_t bytes() const { return bytes_; }
  // Gives up ownership (the caller cudaFree()s it).
  void* release() {
    bytes_ = 0;
    return std::exchange(ptr_, nullptr);
  }
  void swap(DeviceMemory& o) noexcept {
    std::swap(ptr_, o.ptr_);
    std::swap(bytes_, o.bytes_);
  }

 private:
  void* ptr_ = nullptr;
  size_t bytes_ = 0;
};

// Page-locked host memory (cudaMallocHost), released with cudaFreeHost.
class PinnedMemory {
 public:
  PinnedMemory() = default;
  explicit PinnedMemory(size_t bytes);
  PinnedMemory(PinnedMemory&& o) noexcept { swap(o); }
  PinnedMemory& operator=(PinnedMemory&& o) noexcept {
    PinnedMemory(std::move(o)).swap(*this);
    return *this;
  }
  ~PinnedMemory();
  void* get() const { return ptr_; }
  size_t bytes() const { return bytes_; }
  void swap(PinnedMemory& o) noexcept {
    std::swap(ptr_, o.ptr_);
    std::swap(bytes_, o.bytes_);
  }

 private:
  void* ptr_ = nullptr;
  size_t bytes_ = 0;
};

// Synchronous copies that first wait for the work the calling thread enqueued on its contexts' streams (the
// slow, always-correct path: weights at load time, tables, tests), not for the whole device: another thread's
// frames go on, and its graph capture is not broken (cudaDeviceSynchronize would invalidate it). They run on one
// backend-wide transfer stream, never the legacy default stream, so they add no implicit dependency either.
cudaStream_t transfer_stream();
void copy_to_device(void* dst, const void* src, size_t bytes);
void copy_to_host(void* dst, const void* src, size_t bytes);
DeviceMemory upload_table(const void* data, size_t bytes);

}  // namespace pixood::cuda
