// LruCache: per-key objects built on first use and kept while they fit a count and a byte budget, the least
// recently used evicted first (never the one just asked for). What sessions keep their per-size plans in.
#pragma once
#include <cstddef>
#include <cstdint>
#include <list>
#include <map>
#include <memory>
#include <utility>

namespace pixood {

// The byte budget of a plan cache: `max_bytes` when set, else (0, PlanLimits' default) half the bytes of the
// prepared weights its plans serve, at least 64 MiB. Plans of a size cost a fraction of the weights, so over many
// input sizes the memory stays within about 1.5 times that of one size (docs/architecture.md "Weights, plans and
// memory"); a small model still keeps several small plans.
inline size_t plan_byte_budget(size_t max_bytes, size_t weight_bytes) {
  constexpr size_t kFloor = size_t{64} << 20;
  return max_bytes > 0 ? max_bytes : (weight_bytes / 2 > kFloor ? weight_bytes / 2 : kFloor);
}

// Value must have `size_t bytes() const`.
template <class Key, class Value>
class LruCache {
 public:
  LruCache(size_t max_entries, size_t max_bytes) : max_entries_(max_entries < 1 ? 1 : max_entries), max_bytes_(max_bytes) {}

  // The value of `key`; on a miss `make()` (returning std::unique_ptr<Value>) builds it. Valid until the next get.
  template <class Make>
  Value& get(const Key& key, Make&& make) {
    auto it = index_.find(key);
    if (it != index_.end()) {
      order_.splice(order_.begin(), order_, it->second);
      ++reused_;
      return *it->second->second;
    }
    std::unique_ptr<Value> v = make();
    ++built_;
    bytes_ += v->bytes();
    order_.emplace_front(key, std::move(v));
    index_[key] = order_.begin();
    evict();
    return *order_.front().second;
  }

  size_t size() const { return order_.size(); }
  size_t max_bytes() const { return max_bytes_; }
  void set_max_bytes(size_t max_bytes) {
    max_bytes_ = max_bytes;
    evict();
  }
  size_t bytes() const { return bytes_; }
  uint64_t built() const { return built_; }
  uint64_t reused() const { return reused_; }
  uint64_t evicted() const { return evicted_; }
  void clear() {
    evicted_ += order_.size();
    order_.clear();
    index_.clear();
    bytes_ = 0;
  }

 private:
  void evict() {
    while (order_.size() > 1 && (order_.size() > max_entries_ || bytes_ > max_bytes_)) {
      bytes_ -= order_.back().second->bytes();
      index_.erase(order_.back().first);
      order_.pop_back();
      ++evicted_;
    }
  }

  size_t max_entries_, max_bytes_;
  std::list<std::pair<Key, std::unique_ptr<Value>>> order_;  // most recent first
  std::map<Key, typename std::list<std::pair<Key, std::unique_ptr<Value>>>::iterator> index_;
  size_t bytes_ = 0;
  uint64_t built_ = 0, reused_ = 0, evicted_ = 0;
};

}  // namespace pixood
