// MappedFile: contents, lifetime, and the reasons a file cannot be mapped.
#include "io/mapped_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#include <filesystem>

#include "io_expect.h"

namespace pixood {
namespace {

using test::error_of;
using ::testing::HasSubstr;

TEST(MappedFile, MapsTheWholeFile) {
  test::TempDir dir;
  const unsigned char data[] = {1, 2, 3, 250};
  test::write_file(dir / "f.bin", data);
  auto f = MappedFile::open((dir / "f.bin").string());
  ASSERT_EQ(f->size(), 4u);
  EXPECT_EQ(static_cast<unsigned char>(f->bytes()[3]), 250);
  EXPECT_EQ(f->path(), (dir / "f.bin").string());
  // The mapping survives the file's removal while the object lives.
  std::filesystem::remove(dir / "f.bin");
  EXPECT_EQ(static_cast<unsigned char>(f->bytes()[0]), 1);
}

TEST(MappedFile, ErrorsSayWhy) {
  test::TempDir dir;
  EXPECT_THAT(error_of([&] { MappedFile::open((dir / "nope").string()); }), HasSubstr("nope': no such file"));
  EXPECT_THAT(error_of([&] { MappedFile::open(dir.path().string()); }), HasSubstr("it is a directory, not a file"));
  test::write_file(dir / "empty", {});
  EXPECT_THAT(error_of([&] { MappedFile::open((dir / "empty").string()); }), HasSubstr("the file is empty"));
  ASSERT_EQ(::mkfifo((dir / "fifo").c_str(), 0600), 0);
  EXPECT_THAT(error_of([&] { MappedFile::open((dir / "fifo").string()); }), HasSubstr("not a regular file"));
}

TEST(MappedFile, UnreadableFile) {
  test::TempDir dir;
  const unsigned char data[] = {7};
  test::write_file(dir / "secret", data);
  ASSERT_EQ(::chmod((dir / "secret").c_str(), 0), 0);
  if (::geteuid() == 0) {
    // root reads regardless of mode bits: the open succeeds and sees the byte.
    EXPECT_EQ(static_cast<unsigned char>(MappedFile::open((dir / "secret").string())->bytes()[0]), 7);
  } else {
    EXPECT_THAT(error_of([&] { MappedFile::open((dir / "secret").string()); }), HasSubstr("permission denied"));
  }
}

}  // namespace
}  // namespace pixood
