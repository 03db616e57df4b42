// The CPU backend's execution context: its own oneDNN stream, and the per-shape kernel state (oneDNN primitives,
// packed layouts) that lives as long as the plan it belongs to.
#pragma once
#include <dnnl.hpp>

#include <map>
#include <memory>
#include <tuple>

#include "backend/backend.h"

namespace pixood::cpu {

class CpuContext : public ExecContext {
 public:
  CpuContext();
  dnnl::stream& stream() { return stream_; }

  // The state `make()` builds for (owner, a, b), built on the first call and kept with this context. `owner` is
  // the kernel's own key (a prepared weight, or a tag address); T must be the same type for a given key.
  template <class T, class Make>
  T& cached(const void* owner, int64_t a, int64_t b, Make&& make) {
    const auto key = std::make_tuple(owner, a, b);
    auto it = cache_.find(key);
    if (it == cache_.end()) it = cache_.emplace(key, std::make_shared<T>(make())).first;
    return *static_cast<T*>(it->second.get());
  }

 private:
  dnnl::stream stream_;
  std::map<std::tuple<const void*, int64_t, int64_t>, std::shared_ptr<void>> cache_;
};

}  // namespace pixood::cpu
