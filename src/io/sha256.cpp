// SHA-256 through OpenSSL's EVP interface (SHA-NI / AVX2 code paths picked by libcrypto at run time).
#include "io/sha256.h"

#include <fcntl.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include "core/check.h"

namespace pixood {

struct Sha256::Ctx {
  EVP_MD_CTX* md = nullptr;
  bool done = false;
  ~Ctx() { EVP_MD_CTX_free(md); }
};

Sha256::Sha256() : ctx_(std::make_unique<Ctx>()) {
  ctx_->md = EVP_MD_CTX_new();
  PIXOOD_CHECK(ctx_->md != nullptr && EVP_DigestInit_ex(ctx_->md, EVP_sha256(), nullptr) == 1,
               "SHA-256: cannot initialise OpenSSL's digest");
}

Sha256::~Sha256() = default;

void Sha256::update(std::span<const std::byte> bytes) {
  PIXOOD_CHECK(!ctx_->done, "SHA-256: update after hex()");
  if (!bytes.empty()) PIXOOD_CHECK(EVP_DigestUpdate(ctx_->md, bytes.data(), bytes.size()) == 1, "SHA-256: update failed");
}

std::string Sha256::hex() {
  PIXOOD_CHECK(!ctx_->done, "SHA-256: hex() called twice");
  unsigned char d[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  PIXOOD_CHECK(EVP_DigestFinal_ex(ctx_->md, d, &n) == 1, "SHA-256: final failed");
  ctx_->done = true;
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s;
  for (unsigned int i = 0; i < n; ++i) {
    s.push_back(kHex[d[i] >> 4]);
    s.push_back(kHex[d[i] & 15]);
  }
  return s;
}

std::string sha256_hex(std::span<const std::byte> bytes) {
  Sha256 h;
  h.update(bytes);
  return h.hex();
}

std::string sha256_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  PIXOOD_CHECK(fd >= 0, "cannot open '{}': {}", path, std::strerror(errno));
  Sha256 h;
  std::vector<std::byte> buf(size_t{1} << 20);
  while (true) {
    const ssize_t n = ::read(fd, buf.data(), buf.size());
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const int err = errno;
      ::close(fd);
      fail("cannot read '{}': {}", path, std::strerror(err));
    }
    if (n == 0) break;
    h.update({buf.data(), static_cast<size_t>(n)});
  }
  ::close(fd);
  return h.hex();
}

}  // namespace pixood
