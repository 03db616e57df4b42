// ZipArchive over real torch.save archives: listing, reading, and errors that name the archive and entry.
#include "io/zip_archive.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "io_expect.h"

namespace pixood {
namespace {

using test::error_of;
using test::io_fixture;
using ::testing::Contains;
using ::testing::HasSubstr;

TEST(ZipArchive, ListsAndReadsFromFileAndMemory) {
  const auto bytes = test::file_bytes(io_fixture("deflated.pth"));
  for (const ZipArchive& zip : {ZipArchive::open_file(io_fixture("deflated.pth")), ZipArchive::open_memory(bytes, "mem")}) {
    EXPECT_THAT(zip.entry_names(), Contains("archive/data.pkl"));
    EXPECT_TRUE(zip.contains("archive/data/0"));
    EXPECT_FALSE(zip.contains("archive/data/9"));
    EXPECT_EQ(zip.entry_size("archive/data/0"), 24u);
    const auto order = zip.read("archive/byteorder");
    EXPECT_EQ(std::string(reinterpret_cast<const char*>(order.data()), order.size()), "little");
    std::vector<std::byte> out(24);
    zip.read_into("archive/data/0", out);
    float first;
    std::memcpy(&first, out.data(), 4);
    EXPECT_EQ(first, test::io_expected().at("small_sd").at("w").at("values")[0].get<float>());
  }
}

TEST(ZipArchive, ErrorsNameArchiveAndEntry) {
  const ZipArchive zip = ZipArchive::open_file(io_fixture("state_dict.pth"));
  EXPECT_THAT(error_of([&] { zip.read("archive/nope"); }), HasSubstr("state_dict.pth' has no entry 'archive/nope'"));
  EXPECT_THAT(error_of([&] { zip.read("state_dict/data.pkl", 10); }), HasSubstr("more than the 10 allowed"));
  std::vector<std::byte> small(3);
  EXPECT_THAT(error_of([&] { zip.read_into("state_dict/byteorder", small); }), HasSubstr("not the 3 expected"));
  const ZipArchive bad = ZipArchive::open_file(io_fixture("bad_crc.pth"));
  EXPECT_THAT(error_of([&] { bad.read("archive/data/0"); }), HasSubstr("CRC"));
}

TEST(ZipArchive, RefusesWhatIsNotAZip) {
  EXPECT_THAT(error_of([] { ZipArchive::open_file(io_fixture("f4.npy")); }), HasSubstr("cannot open zip archive"));
  EXPECT_THAT(error_of([] { ZipArchive::open_file(io_fixture("missing.zip")); }), HasSubstr("missing.zip"));
  const auto bytes = test::to_bytes("PK\x03\x04 not really");
  EXPECT_THAT(error_of([&] { ZipArchive::open_memory(bytes, "fake.zip"); }), HasSubstr("fake.zip"));
}

}  // namespace
}  // namespace pixood
