// Format detection by content: every fixture kind, image magics, and files whose names lie.
#include "io/file_format.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "io_expect.h"

namespace pixood {
namespace {

using test::error_of;
using test::io_fixture;
using ::testing::HasSubstr;

FileFormat detect(std::string_view s) { return detect_format(test::to_bytes(s)); }

TEST(FileFormat, DetectsFixtures) {
  EXPECT_EQ(detect_file_format(io_fixture("python_written.safetensors")), FileFormat::Safetensors);
  EXPECT_EQ(detect_file_format(io_fixture("state_dict.pth")), FileFormat::PyTorchZip);
  EXPECT_EQ(detect_file_format(io_fixture("teacher_proto4.pth")), FileFormat::PyTorchZip);
  EXPECT_EQ(detect_file_format(io_fixture("deflated.pth")), FileFormat::PyTorchZip);
  EXPECT_EQ(detect_file_format(io_fixture("legacy.pth")), FileFormat::PyTorchLegacy);
  EXPECT_EQ(detect_file_format(io_fixture("f4.npy")), FileFormat::Npy);
  EXPECT_EQ(detect_file_format(io_fixture("v3.npy")), FileFormat::Npy);
  EXPECT_EQ(detect_file_format(io_fixture("plain.zip")), FileFormat::Unknown);
  EXPECT_EQ(detect_file_format(io_fixture("expected.json")), FileFormat::Unknown);
}

TEST(FileFormat, DetectsImageMagics) {
  EXPECT_EQ(detect("\x89PNG\r\n\x1a\n\0\0\0\rIHDR"), FileFormat::Png);
  EXPECT_EQ(detect("\xff\xd8\xff\xe0\0\x10JFIF"), FileFormat::Jpeg);
  EXPECT_EQ(detect("\x89PNG\r\n"), FileFormat::Unknown);
  EXPECT_EQ(detect("\xff\xd8"), FileFormat::Unknown);
}

TEST(FileFormat, SafetensorsNeedsAConsistentHeader) {
  EXPECT_EQ(detect(std::string("\x08\0\0\0\0\0\0\0{}      ", 16)), FileFormat::Safetensors);
  EXPECT_EQ(detect(std::string("\x09\0\0\0\0\0\0\0{}      ", 16)), FileFormat::Unknown);  // length past the end
  EXPECT_EQ(detect(std::string("\x08\0\0\0\0\0\0\0[]      ", 16)), FileFormat::Unknown);
  EXPECT_EQ(detect(std::string("\x08\0\0\0\0\0\0\0{\"a\":   ", 16)), FileFormat::Unknown);
}

TEST(FileFormat, ContentWinsOverTheName) {
  test::TempDir dir;
  const auto copy = [&](const char* from, const char* to) {
    std::filesystem::copy_file(io_fixture(from), dir / to);
    return (dir / to).string();
  };
  EXPECT_EQ(detect_file_format(copy("python_written.safetensors", "weights.pth")), FileFormat::Safetensors);
  EXPECT_EQ(detect_file_format(copy("state_dict.pth", "model.safetensors")), FileFormat::PyTorchZip);
  EXPECT_EQ(detect_file_format(copy("f4.npy", "image.png")), FileFormat::Npy);
}

TEST(FileFormat, EmptyAndShortInputsAreUnknown) {
  EXPECT_EQ(detect_format({}), FileFormat::Unknown);
  EXPECT_EQ(detect("PK\x03\x04"), FileFormat::Unknown);
  EXPECT_EQ(detect("\x80\x02\x8a\x0a"), FileFormat::Unknown);
  EXPECT_EQ(detect("\x93NUMP"), FileFormat::Unknown);
}

TEST(FileFormat, UnreadableFilesAreErrors) {
  test::TempDir dir;
  EXPECT_THAT(error_of([&] { detect_file_format((dir / "missing").string()); }), HasSubstr("no such file"));
  EXPECT_THAT(error_of([&] { detect_file_format(dir.path().string()); }), HasSubstr("is a directory"));
  test::write_file(dir / "empty", {});
  EXPECT_THAT(error_of([&] { detect_file_format((dir / "empty").string()); }), HasSubstr("is empty"));
}

TEST(FileFormat, Names) {
  EXPECT_EQ(format_name(FileFormat::Safetensors), "safetensors");
  EXPECT_EQ(format_name(FileFormat::PyTorchLegacy), "legacy PyTorch checkpoint");
  EXPECT_EQ(format_name(FileFormat::Unknown), "unknown");
}

}  // namespace
}  // namespace pixood
