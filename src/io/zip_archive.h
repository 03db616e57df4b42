// ZipArchive: a thin read-only libzip wrapper (open a file or bytes in memory, list entries, read one entry).
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace pixood {

class ZipArchive {
 public:
  static ZipArchive open_file(const std::string& path);
  // `bytes` must stay valid while the archive is used; `name` only labels errors.
  static ZipArchive open_memory(std::span<const std::byte> bytes, const std::string& name);
  ZipArchive(ZipArchive&&) noexcept;
  ZipArchive& operator=(ZipArchive&&) noexcept;
  ~ZipArchive();

  const std::string& name() const;
  // Entry names in central-directory order (duplicates are rejected when opening).
  const std::vector<std::string>& entry_names() const;
  bool contains(const std::string& entry) const;
  // Uncompressed size; throws if the entry is missing or its declared size is implausible for its compressed size.
  uint64_t entry_size(const std::string& entry) const;
  // Whole entry; throws if it is larger than max_size, shorter or longer than declared, or fails its CRC.
  std::vector<std::byte> read(const std::string& entry, uint64_t max_size = uint64_t{1} << 30) const;
  // Whole entry into `out`, whose size must equal entry_size(entry).
  void read_into(const std::string& entry, std::span<std::byte> out) const;

 private:
  struct Impl;
  explicit ZipArchive(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood
