// MappedFile: a whole file mapped read-only into memory, shared so that borrowed tensors keep it mapped.
#pragma once
#include <cstddef>
#include <memory>
#include <span>
#include <string>

namespace pixood {

class MappedFile {
 public:
  // Throws pixood::Error naming the path when it is missing, a directory, not a regular file, unreadable or empty.
  static std::shared_ptr<const MappedFile> open(const std::string& path);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  std::span<const std::byte> bytes() const { return {data_, size_}; }
  size_t size() const { return size_; }
  const std::string& path() const { return path_; }

 private:
  MappedFile(std::string path, const std::byte* data, size_t size) : path_(std::move(path)), data_(data), size_(size) {}
  std::string path_;
  const std::byte* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace pixood
