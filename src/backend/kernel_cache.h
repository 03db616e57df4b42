// Per-context kernel state built on first use (oneDNN primitives, cuBLASLt plans, device tables), kept as long as
// the context (and so the plan it belongs to). CpuContext and CudaContext derive from it.
#pragma once
#include <cstdint>
#include <map>
#include <memory>
#include <tuple>
#include <typeinfo>

#include "core/check.h"

namespace pixood {

class KernelCache {
 public:
  // The state `make()` builds for (owner, a, b), built on the first call. `owner` is the kernel's own key (a
  // prepared weight, or a tag address); T must be the same type for a given key (checked: two kernels that
  // share a key by mistake are an Error, not a wrong cast).
  template <class T, class Make>
  T& cached(const void* owner, int64_t a, int64_t b, Make&& make) {
    const auto key = std::make_tuple(owner, a, b);
    auto it = cache_.find(key);
    if (it == cache_.end()) it = cache_.emplace(key, Entry{std::make_shared<T>(make()), &typeid(T)}).first;
    PIXOOD_CHECK(*it->second.type == typeid(T), "kernel cache: an entry of type {} asked for as {}",
                 it->second.type->name(), typeid(T).name());
    return *static_cast<T*>(it->second.state.get());
  }
  // Drops every entry now (a context whose entries hold handles it destroys first).
  void clear_cache() { cache_.clear(); }

 private:
  struct Entry {
    std::shared_ptr<void> state;
    const std::type_info* type;
  };
  std::map<std::tuple<const void*, int64_t, int64_t>, Entry> cache_;
};

}  // namespace pixood
