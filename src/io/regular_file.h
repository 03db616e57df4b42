// Files pixood reads must be regular files: a FIFO, a device or a socket would block a reader forever (or feed it
// without end), and a folder is never an input file. One check, used wherever a user-named file is opened.
#pragma once
#include <cstdint>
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

}  // namespace pixood
