// io/regular_file: FIFOs, devices, sockets and folders are refused by name, never opened for a blocking read; the
// image reader (load_rgb) goes through it.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <future>
#include <string>

#include "io/regular_file.h"
#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

// The error of `f` on a FIFO, bounded in time: if `f` blocks (the bug), a writer is opened to release it and the
// test fails instead of hanging.
template <class F>
std::string error_on_fifo(const std::string& fifo, F f) {
  auto done = std::async(std::launch::async, [&] { return test::error_of(f); });
  if (done.wait_for(std::chrono::seconds(10)) == std::future_status::timeout) {
    ADD_FAILURE() << "blocked on the FIFO " << fifo;
    const int w = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
    if (w >= 0) ::close(w);
  }
  return done.get();
}

TEST(RegularFile, FifoIsRefusedWithoutBlocking) {
  test::TempDir dir;
  const std::string fifo = (dir / "frame.png").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_THAT(error_on_fifo(fifo, [&] { require_regular_file(fifo, "--input"); }),
              HasSubstr("--input '" + fifo + "' is a FIFO (named pipe), not a regular file"));
  EXPECT_THAT(error_on_fifo(fifo, [&] { read_regular_file(fifo, "mask"); }), HasSubstr("mask '" + fifo + "' is a FIFO"));
  EXPECT_THAT(error_on_fifo(fifo, [&] { load_rgb(fifo); }), HasSubstr("image '" + fifo + "' is a FIFO"));
  EXPECT_THAT(error_on_fifo(fifo, [&] { read_image(fifo); }), HasSubstr("is a FIFO"));
}

TEST(RegularFile, FoldersDevicesSocketsAndMissingFiles) {
  test::TempDir dir;
  test::expect_error([&] { load_rgb(dir.path().string()); }, "is a folder, not a file");
  test::expect_error([&] { read_regular_file("/dev/null"); }, "file '/dev/null' is a character device");
  test::expect_error([&] { require_regular_file((dir / "none.png").string(), "image"); }, "does not exist");
  test::expect_error([&] { read_regular_file(""); }, "file: empty path");
  const std::string sock = (dir / "s.png").string();
  const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  sock.copy(addr.sun_path, sizeof(addr.sun_path) - 1);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  test::expect_error([&] { require_regular_file(sock); }, "is a socket");
  ::close(fd);
  const std::string loop = (dir / "loop.png").string();
  ASSERT_EQ(::symlink(loop.c_str(), loop.c_str()), 0);
  test::expect_error([&] { read_regular_file(loop, "image"); }, "a symlink loop");
}

TEST(RegularFile, ReadsTheWholeFileAndBoundsItsSize) {
  test::TempDir dir;
  const std::vector<unsigned char> bytes = {1, 2, 3, 4, 5};
  test::write_file(dir / "f.bin", bytes);
  EXPECT_EQ(read_regular_file((dir / "f.bin").string()), std::vector<uint8_t>(bytes.begin(), bytes.end()));
  test::expect_error([&] { read_regular_file((dir / "f.bin").string(), "map", 4); },
                     "map '" + (dir / "f.bin").string() + "' is 5 bytes, more than the limit of 4");
  require_regular_file((dir / "f.bin").string());  // no throw
}

}  // namespace
}  // namespace pixood
