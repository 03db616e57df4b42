// SHA-256 (OpenSSL's libcrypto) of bytes and of files: the digests a .pixood file records (docs/model-format.md).
#pragma once
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>

namespace pixood {

class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void update(std::span<const std::byte> bytes);
  void update(const void* data, size_t size) { update({static_cast<const std::byte*>(data), size}); }
  void update(std::string_view text) { update(text.data(), text.size()); }
  // Lower-case hex of the digest; the object cannot be updated afterwards.
  std::string hex();

 private:
  struct Ctx;
  std::unique_ptr<Ctx> ctx_;
};

std::string sha256_hex(std::span<const std::byte> bytes);
// Streams the file (no mapping, so a 10 GB checkpoint needs 1 MB); errors name it.
std::string sha256_file(const std::string& path);

}  // namespace pixood
