// Regular-file checks and a read that cannot block on a FIFO.
#include "io/regular_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "core/check.h"

namespace pixood {

namespace {

std::string role(std::string_view what) { return what.empty() ? std::string("file") : std::string(what); }

// What a non-regular file is, for the message.
const char* kind_of(mode_t mode) {
  if (S_ISDIR(mode)) return "a folder, not a file";
  if (S_ISFIFO(mode)) return "a FIFO (named pipe), not a regular file";
  if (S_ISCHR(mode)) return "a character device, not a regular file";
  if (S_ISBLK(mode)) return "a block device, not a regular file";
  if (S_ISSOCK(mode)) return "a socket, not a regular file";
  return "not a regular file";
}

[[noreturn]] void fail_errno(const std::string& path, std::string_view what, int err) {
  if (err == ENOENT || err == ENOTDIR) fail("{} '{}' does not exist", role(what), path);
  if (err == ELOOP) fail("{} '{}': too many levels of symbolic links (a symlink loop)", role(what), path);
  if (err == EACCES) fail("{} '{}': permission denied", role(what), path);
  fail("{} '{}': {}", role(what), path, std::strerror(err));
}

void check_mode(const std::string& path, std::string_view what, mode_t mode) {
  if (!S_ISREG(mode)) fail("{} '{}' is {}", role(what), path, kind_of(mode));
}

struct Fd {
  int fd;
  ~Fd() { ::close(fd); }
};

}  // namespace

void require_regular_file(const std::string& path, std::string_view what) {
  PIXOOD_CHECK(!path.empty(), "{}: empty path", role(what));
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) fail_errno(path, what, errno);
  check_mode(path, what, st.st_mode);
}

std::vector<uint8_t> read_regular_file(const std::string& path, std::string_view what, uint64_t max_bytes) {
  PIXOOD_CHECK(!path.empty(), "{}: empty path", role(what));
  // O_NONBLOCK: opening a FIFO for reading would otherwise wait for a writer.
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) fail_errno(path, what, errno);
  const Fd closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) fail_errno(path, what, errno);
  check_mode(path, what, st.st_mode);
  const auto size = static_cast<uint64_t>(st.st_size);
  PIXOOD_CHECK(max_bytes == 0 || size <= max_bytes, "{} '{}' is {} bytes, more than the limit of {}", role(what), path,
               size, max_bytes);
  std::vector<uint8_t> bytes(static_cast<size_t>(size));
  size_t got = 0;
  while (got < bytes.size()) {
    const ssize_t n = ::read(fd, bytes.data() + got, bytes.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail_errno(path, what, errno);
    if (n == 0) break;  // shrank while being read
    got += static_cast<size_t>(n);
  }
  PIXOOD_CHECK(got == bytes.size(), "{} '{}' changed size while being read ({} of {} bytes)", role(what), path, got,
               bytes.size());
  return bytes;
}

std::optional<FileStamp> file_stamp(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return std::nullopt;
  const auto ns = [](const timespec& t) { return static_cast<int64_t>(t.tv_sec) * 1000000000 + t.tv_nsec; };
  return FileStamp{static_cast<uint64_t>(st.st_size), ns(st.st_mtim), ns(st.st_ctim)};
}

}  // namespace pixood
