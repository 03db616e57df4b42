// Files pixood reads must be regular files: a FIFO, a device or a socket would block a reader forever (or feed it
// without end), and a folder is never an input file. One check, used wherever a user-named file is opened.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace pixood {

// Throws pixood::Error unless `path` (symlinks followed) is a regular file: "<what> '<path>' does not exist",
// "... is a folder, not a file", "... is a FIFO (named pipe), not a regular file" (device, socket likewise).
// `what` names the role ("image", "--input", "mask"); empty: "file". Never opens the path, so it never blocks.
void require_regular_file(const std::string& path, std::string_view what = {});

// The whole regular file: opened without blocking (O_NONBLOCK), checked with fstat on the open descriptor (so a
// path swapped for a FIFO after a check is still refused), then read. Errors as require_regular_file, plus
// unreadable files; `max_bytes` bounds the size (an Error beyond it; 0 = no bound).
std::vector<uint8_t> read_regular_file(const std::string& path, std::string_view what = {}, uint64_t max_bytes = 0);

// A file's identity for resuming work: size and modification and status-change times (nanoseconds since the Unix
// epoch). Rewriting a file changes its mtime; replacing it (mv, cp -p) changes its ctime, which no one can set
// back. nullopt when `path` is not a regular file (missing, a folder, a FIFO, ...).
struct FileStamp {
  uint64_t bytes = 0;
  int64_t mtime_ns = 0, ctime_ns = 0;
  bool operator==(const FileStamp&) const = default;
};
std::optional<FileStamp> file_stamp(const std::string& path);

}  // namespace pixood
