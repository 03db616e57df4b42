// AtomicFile: writes go to a temporary file beside the target, renamed over it only on commit().
#pragma once
#include <cstddef>
#include <span>
#include <string>
#include <string_view>

namespace pixood {

class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  // Removes the temporary file unless commit() succeeded.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void write(std::span<const std::byte> bytes);
  void write(const void* data, size_t size) { write({static_cast<const std::byte*>(data), size}); }
  void commit();

 private:
  std::string path_;
  std::string temp_path_;
  int fd_ = -1;
  bool committed_ = false;
};

// The whole file at once, atomically.
void write_file_atomic(const std::string& path, std::span<const std::byte> bytes);
inline void write_file_atomic(const std::string& path, std::string_view text) {
  write_file_atomic(path, {reinterpret_cast<const std::byte*>(text.data()), text.size()});
}

}  // namespace pixood
