// Read-only mmap of a file with errors that say why it cannot be read.
#include "io/mapped_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "core/check.h"

namespace pixood {

namespace {

// Closes the descriptor on every path out of open(); the mapping outlives it.
struct FdCloser {
  int fd;
  ~FdCloser() {
    if (fd >= 0) ::close(fd);
  }
};

[[noreturn]] void fail_errno(const std::string& path, const char* what, int err) {
  if (err == ENOENT) fail("cannot open '{}': no such file", path);
  if (err == EACCES) fail("cannot open '{}': permission denied", path);
  fail("cannot {} '{}': {}", what, path, std::strerror(err));
}

}  // namespace

std::shared_ptr<const MappedFile> MappedFile::open(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) fail_errno(path, "stat", errno);
  PIXOOD_CHECK(!S_ISDIR(st.st_mode), "cannot open '{}': it is a directory, not a file", path);
  PIXOOD_CHECK(S_ISREG(st.st_mode), "cannot open '{}': not a regular file", path);
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail_errno(path, "open", errno);
  FdCloser closer{fd};
  // Size again from the open descriptor: the path may have been replaced since stat().
  if (::fstat(fd, &st) != 0) fail_errno(path, "stat", errno);
  PIXOOD_CHECK(S_ISREG(st.st_mode), "cannot open '{}': not a regular file", path);
  PIXOOD_CHECK(st.st_size > 0, "cannot read '{}': the file is empty", path);
  const size_t size = static_cast<size_t>(st.st_size);
  void* p = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  if (p == MAP_FAILED) fail_errno(path, "map", errno);
  return std::shared_ptr<const MappedFile>(new MappedFile(path, static_cast<const std::byte*>(p), size));
}

MappedFile::~MappedFile() {
  if (data_) ::munmap(const_cast<std::byte*>(data_), size_);
}

}  // namespace pixood
