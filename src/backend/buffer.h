// Buffer: memory a backend owns (host memory for host backends, device memory for device backends), released
// by the backend that made it, which it names (owner: another backend refuses it). Move-only.
#pragma once
#include <cstddef>
#include <utility>

namespace pixood {

class Backend;

class Buffer {
 public:
  using Release = void (*)(void* data, void* context);

  Buffer() = default;
  Buffer(void* data, size_t bytes, Release release, void* context, const Backend* owner)
      : data_(data), bytes_(bytes), release_(release), context_(context), owner_(owner) {}
  Buffer(Buffer&& o) noexcept { swap(o); }
  Buffer& operator=(Buffer&& o) noexcept {
    if (this != &o) {
      Buffer(std::move(o)).swap(*this);
    }
    return *this;
  }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  ~Buffer() {
    if (data_ && release_) release_(data_, context_);
  }

  void* data() const { return data_; }
  size_t bytes() const { return bytes_; }
  bool empty() const { return data_ == nullptr; }
  const Backend* owner() const { return owner_; }
  template <class T>
  T* as() const {
    return static_cast<T*>(data_);
  }
  // A buffer's address as float*, or null for an empty one (optional kernel arguments).
  float* floats() const { return static_cast<float*>(data_); }

 private:
  void swap(Buffer& o) noexcept {
    std::swap(data_, o.data_);
    std::swap(bytes_, o.bytes_);
    std::swap(release_, o.release_);
    std::swap(context_, o.context_);
    std::swap(owner_, o.owner_);
  }
  void* data_ = nullptr;
  size_t bytes_ = 0;
  Release release_ = nullptr;
  void* context_ = nullptr;
  const Backend* owner_ = nullptr;
};

}  // namespace pixood
