// robotlog/mcap_writer and robotlog/cdr: pixood's own logs read back by its reader (the independent reader, PyPI
// mcap, reads them in tests/python_module/test_mcap.py): every compression, several chunks, out-of-order log times,
// the summary trusted only when its CRC holds; CDR alignment and both byte orders against hand-made bytes.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <cstring>

#include "core/warn.h"
#include "robotlog/cdr.h"
#include "robotlog/chunk_codec.h"
#include "robotlog/mcap_reader.h"
#include "robotlog/mcap_writer.h"
#include "robotlog/ros_image.h"
#include "support/test_support.h"

namespace pixood::robotlog {
namespace {

using ::testing::HasSubstr;

std::vector<std::byte> payload(size_t n, uint8_t seed) {
  std::vector<std::byte> b(n);
  for (size_t i = 0; i < n; ++i) b[i] = static_cast<std::byte>((i * 31 + seed * 7) & 0xff);
  return b;
}

// 40 messages on two channels, log times out of order, chunks of at most 1 KiB: written, then read in order.
void round_trip(const std::string& compression) {
  test::TempDir tmp;
  const std::string path = (tmp / "w.mcap").string();
  {
    McapWriter w(path, {"ros2", compression, 0, 1024});
    const auto schema = ros_schema_text(RosImageKind::Image);
    const uint16_t s = w.add_schema("sensor_msgs/msg/Image", "ros2msg", std::as_bytes(std::span(schema)));
    EXPECT_EQ(w.add_schema("sensor_msgs/msg/Image", "ros2msg", std::as_bytes(std::span(schema))), s);
    const uint16_t a = w.add_channel("/a", s, "cdr", {{"offered_qos_profiles", ""}});
    const uint16_t b = w.add_channel("/b", s, "cdr");
    for (uint32_t i = 0; i < 40; ++i) {
      const uint64_t t = 1000 + ((i * 17) % 40) * 10;  // a permutation of 1000, 1010, ..., 1390
      w.write(i % 2 == 0 ? a : b, i, t, t + 1, payload(100 + i, static_cast<uint8_t>(i)));
    }
    EXPECT_EQ(w.messages(), 40u);
    w.finish();
  }
  McapReader r(path);
  EXPECT_TRUE(r.indexed()) << compression;
  EXPECT_EQ(r.profile(), "ros2");
  ASSERT_EQ(r.channels().size(), 2u);
  EXPECT_EQ(r.channels().at(1).topic, "/a");
  EXPECT_EQ(r.channels().at(1).metadata.at("offered_qos_profiles"), "");
  EXPECT_EQ(r.channels().at(1).messages, 20u);
  EXPECT_EQ(r.channels().at(2).schema->name, "sensor_msgs/msg/Image");
  EXPECT_EQ(r.message_start_time(), 1000u);
  EXPECT_EQ(r.message_end_time(), 1390u);
  r.select({{1, 2}});
  McapMessage m;
  uint64_t expect_t = 1000;
  while (r.next(m)) {
    EXPECT_EQ(m.log_time, expect_t) << compression;
    EXPECT_EQ(m.publish_time, m.log_time + 1);
    const uint32_t i = m.sequence;
    EXPECT_EQ(m.channel_id, i % 2 == 0 ? 1 : 2);
    const auto want = payload(100 + i, static_cast<uint8_t>(i));
    EXPECT_TRUE(std::equal(m.data.begin(), m.data.end(), want.begin(), want.end())) << "message " << i;
    expect_t += 10;
  }
  EXPECT_EQ(expect_t, 1400u);
}

TEST(McapWriter, RoundTripsZstdLz4AndUncompressed) {
  round_trip("zstd");
  round_trip("lz4");
  round_trip("");
}

TEST(McapWriter, BrokenSummaryIsNotTrustedAndTheScanFindsTheSame) {
  test::TempDir tmp;
  const std::string path = (tmp / "w.mcap").string();
  {
    McapWriter w(path, {"ros2", "zstd", 0, 256});
    const uint16_t c = w.add_channel("/x", 0, "cdr");
    for (uint32_t i = 0; i < 10; ++i) w.write(c, i, 100 - i, 100 - i, payload(64, static_cast<uint8_t>(i)));
    w.finish();
  }
  std::vector<unsigned char> bytes = test::read_file(path);
  bytes[bytes.size() - 20] ^= 0x40;  // the footer's summary_offset_start, which its CRC covers
  test::write_file(tmp / "bad.mcap", bytes);
  std::vector<std::string> warnings;
  const WarningSink old = set_warning_sink([&](const std::string& w) { warnings.push_back(w); });
  McapReader r((tmp / "bad.mcap").string());
  set_warning_sink(old);
  EXPECT_FALSE(r.indexed());
  ASSERT_EQ(warnings.size(), 1u);
  EXPECT_THAT(warnings[0], HasSubstr("the summary's CRC does not match"));
  EXPECT_THAT(warnings[0], HasSubstr("reading the file from the start"));
  r.select({{1}});
  McapMessage m;
  uint64_t t = 91;
  while (r.next(m)) EXPECT_EQ(m.log_time, t++);
  EXPECT_EQ(t, 101u);
}

TEST(McapWriter, UnfinishedLogLeavesNoFile) {
  test::TempDir tmp;
  {
    McapWriter w((tmp / "w.mcap").string());
    w.write(w.add_channel("/x", 0, "cdr"), 0, 1, 1, payload(8, 0));
  }
  EXPECT_FALSE(std::filesystem::exists(tmp / "w.mcap"));
}

TEST(ChunkCodec, SizesOtherThanDeclaredCorruptAndTruncatedDataAreRefused) {
  const std::vector<std::byte> data = payload(300000, 3);  // several zstd/lz4 blocks, more than the first buffer
  for (const std::string c : {"zstd", "lz4"}) {
    const std::vector<std::byte> packed = compress_chunk(c, data);
    EXPECT_TRUE(decompress_chunk(c, packed, data.size(), "w") == data) << c;
    test::expect_error([&] { decompress_chunk(c, packed, data.size() + 1, "w"); },
                       fmt::format("w: {} data decompresses to 300000 bytes; the chunk declares 300001", c));
    test::expect_error([&] { decompress_chunk(c, packed, data.size() - 1, "w"); },
                       fmt::format("w: {} data decompresses to more than the 299999 bytes the chunk declares", c));
    // A chunk that claims far more than its data holds costs only what the data decompresses to.
    test::expect_error([&] { decompress_chunk(c, packed, uint64_t{1} << 40, "w"); }, "decompresses to 300000 bytes");
    const std::span<const std::byte> cut(packed.data(), packed.size() / 2);
    test::expect_error([&] { decompress_chunk(c, cut, data.size(), "w"); }, fmt::format("w: {} data", c));
    std::vector<std::byte> bad = packed;
    for (size_t i = 0; i < 8; ++i) bad[i] = std::byte{0x5a};
    test::expect_error([&] { decompress_chunk(c, bad, data.size(), "w"); }, fmt::format("w: corrupt {} data", c));
  }
  test::expect_error([&] { decompress_chunk("brotli", data, data.size(), "w"); },
                     "w: compression 'brotli' is not one MCAP defines (none, zstd, lz4)");
}

TEST(Cdr, AlignmentCountsFromTheEndOfTheHeaderInBothByteOrders) {
  for (const bool little : {true, false}) {
    CdrWriter w(little);
    w.u8(7);
    w.u32(0x01020304);  // 3 padding bytes after the u8
    w.string("ab");      // length 3 (with the NUL)
    w.u32(5);            // 1 padding byte after "ab\0"
    const std::vector<std::byte> b = w.take();
    const std::vector<uint8_t> le = {0, 1, 0, 0, 7, 0, 0, 0, 4, 3, 2, 1, 3, 0, 0, 0, 'a', 'b', 0, 0, 5, 0, 0, 0};
    const std::vector<uint8_t> be = {0, 0, 0, 0, 7, 0, 0, 0, 1, 2, 3, 4, 0, 0, 0, 3, 'a', 'b', 0, 0, 0, 0, 0, 5};
    const std::vector<uint8_t>& want = little ? le : be;
    ASSERT_EQ(b.size(), want.size());
    EXPECT_EQ(std::memcmp(b.data(), want.data(), b.size()), 0) << (little ? "LE" : "BE");
    CdrReader r(b, "m");
    EXPECT_EQ(r.little_endian(), little);
    EXPECT_EQ(r.u8("a"), 7);
    EXPECT_EQ(r.u32("b"), 0x01020304u);
    EXPECT_EQ(r.string("c"), "ab");
    EXPECT_EQ(r.u32("d"), 5u);
    EXPECT_EQ(r.remaining(), 0u);
  }
}

TEST(Cdr, BadMessagesAreRefusedByField) {
  const std::vector<uint8_t> xcdr2 = {0, 7, 0, 0, 1, 0, 0, 0};
  test::expect_error([&] { CdrReader(std::as_bytes(std::span(xcdr2)), "m"); },
                     "m: CDR encapsulation 0x0007 (CDR2 (XCDR2)) is not read; ROS 2 messages are XCDR1");
  const std::vector<uint8_t> tiny = {0, 1};
  test::expect_error([&] { CdrReader(std::as_bytes(std::span(tiny)), "m"); }, "the 4-byte encapsulation header is missing");
  const std::vector<uint8_t> long_string = {0, 1, 0, 0, 200, 0, 0, 0, 'a'};
  test::expect_error(
      [&] {
        CdrReader r(std::as_bytes(std::span(long_string)), "m");
        r.string("frame_id");
      },
      "m: field 'frame_id' declares a string of 200 byte(s) at byte 8, but only 1 remain");
  const std::vector<uint8_t> cut = {0, 1, 0, 0, 1, 0};
  test::expect_error(
      [&] {
        CdrReader r(std::as_bytes(std::span(cut)), "m");
        r.u32("height");
      },
      "m: the message ends inside field 'height'");
}

TEST(RosImage, MapAndCompressedRoundTrip) {
  const RosHeader h{12, 345, "cam"};
  const std::vector<float> map = {0.f, 0.25f, 0.5f, 1.f, 0.125f, 0.75f};
  const std::vector<std::byte> bytes = encode_ros_map(h, 3, 2, map);
  CdrReader r(bytes, "map");
  EXPECT_EQ(r.i32("sec"), 12);
  EXPECT_EQ(r.u32("nanosec"), 345u);
  EXPECT_EQ(r.string("frame_id"), "cam");
  EXPECT_EQ(r.u32("height"), 2u);
  EXPECT_EQ(r.u32("width"), 3u);
  EXPECT_EQ(r.string("encoding"), "32FC1");
  EXPECT_EQ(r.u8("is_bigendian"), 0);
  EXPECT_EQ(r.u32("step"), 12u);
  const auto data = r.byte_sequence("data");
  ASSERT_EQ(data.size(), 24u);
  EXPECT_EQ(std::memcmp(data.data(), map.data(), 24), 0);
  const std::vector<uint8_t> rgb = {10, 20, 30, 40, 50, 60};
  const std::vector<uint8_t> png = encode_png({2, 1, 3, 8, {10, 20, 30, 40, 50, 60}});
  const std::vector<std::byte> msg = encode_ros_compressed(h, "png", std::as_bytes(std::span(png)));
  const RosImage c = decode_ros_image(RosImageKind::Compressed, msg, "c");
  EXPECT_EQ(c.header.frame_id, "cam");
  EXPECT_EQ(c.encoding, "png");
  EXPECT_EQ(c.image.samples, std::vector<uint16_t>(rgb.begin(), rgb.end()));
}

}  // namespace
}  // namespace pixood::robotlog
