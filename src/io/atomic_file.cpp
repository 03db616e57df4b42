// Temp file + rename, so a reader never sees a half-written file and a failed write leaves the old one.
#include "io/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "core/check.h"

namespace pixood {

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  std::vector<char> templ(path_.begin(), path_.end());
  const char suffix[] = ".tmp.XXXXXX";
  templ.insert(templ.end(), suffix, suffix + sizeof(suffix));  // includes the terminating NUL
  fd_ = ::mkstemp(templ.data());
  PIXOOD_CHECK(fd_ >= 0, "cannot write '{}': {}", path_, std::strerror(errno));
  temp_path_ = templ.data();
  ::fchmod(fd_, 0644);  // mkstemp makes 0600; written files should be readable like any other output
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_ && !temp_path_.empty()) ::unlink(temp_path_.c_str());
}

void AtomicFile::write(std::span<const std::byte> bytes) {
  PIXOOD_CHECK(fd_ >= 0 && !committed_, "cannot write '{}': already closed", path_);
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    PIXOOD_CHECK(n > 0, "cannot write '{}': {}", path_, std::strerror(errno));
    done += static_cast<size_t>(n);
  }
}

void AtomicFile::commit() {
  PIXOOD_CHECK(fd_ >= 0 && !committed_, "cannot write '{}': already closed", path_);
  const int rc = ::close(fd_);
  fd_ = -1;
  PIXOOD_CHECK(rc == 0, "cannot write '{}': {}", path_, std::strerror(errno));
  PIXOOD_CHECK(::rename(temp_path_.c_str(), path_.c_str()) == 0, "cannot write '{}': {}", path_,
               std::strerror(errno));
  committed_ = true;
}

void write_file_atomic(const std::string& path, std::span<const std::byte> bytes) {
  AtomicFile f(path);
  f.write(bytes);
  f.commit();
}

}  // namespace pixood
