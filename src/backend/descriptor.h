// Writing a backend's descriptor (backend/plugin_abi.h) in C++: the pieces every backend's table uses, header-only
// so that a plugin needs nothing of the library to fill its table.
#pragma once
#include <cstring>
#include <exception>
#include <initializer_list>
#include <memory>
#include <string_view>

#include "backend/plugin_abi.h"
#include "pixood/options.h"

namespace pixood {

class Backend;

// Writes s NUL-terminated into buf (truncated to size - 1); returns s.size().
inline size_t copy_c_string(std::string_view s, char* buf, size_t size) {
  if (buf != nullptr && size > 0) {
    const size_t n = s.size() < size - 1 ? s.size() : size - 1;
    std::memcpy(buf, s.data(), n);
    buf[n] = '\0';
  }
  return s.size();
}

constexpr uint32_t precision_bits(std::initializer_list<Precision> precisions) {
  uint32_t bits = 0;
  for (Precision p : precisions) bits |= 1u << static_cast<unsigned>(p);
  return bits;
}

// The body of a table's make: `make()` (a std::unique_ptr<Backend>-like) released, or null with the exception's
// message in error (no exception crosses the table).
template <class Make>
void* make_backend_c(Make&& make, char* error, size_t size) noexcept {
  try {
    return static_cast<void*>(static_cast<Backend*>(make().release()));
  } catch (const std::exception& e) {
    copy_c_string(e.what(), error, size);
  } catch (...) {
    copy_c_string("an unknown exception", error, size);
  }
  return nullptr;
}

}  // namespace pixood
