// robotlog/mcap_reader: the logs written by the independent implementations (tests/fixtures/mcap, from PyPI mcap,
// mcap-ros2-support and rosbags: scripts/make_mcap_fixtures.py) read back exactly — topics, counts, log-time order,
// header stamps, publish times, sequences (drive.json, the script's record of what it wrote) and every pixel (the
// PNG / JPEG of the same frame, decoded by io's image reader) — through the index and through a scan, and each
// damaged log refused with the file, the record and the offset in its message.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "core/warn.h"
#include "robotlog/log_topics.h"
#include "robotlog/mcap_reader.h"
#include "robotlog/ros_image.h"
#include "support/test_support.h"

namespace pixood::robotlog {
namespace {

using ::testing::HasSubstr;

std::string log_path(const std::string& name) { return test::fixture("mcap/" + name).string(); }

const nlohmann::json& expected() {
  static const nlohmann::json j = [] {
    std::ifstream f(log_path("drive.json"));
    return nlohmann::json::parse(f);
  }();
  return j;
}

struct Read {
  std::string topic;
  uint64_t log_time, publish_time;
  uint32_t sequence;
  RosImage image;
};

// Every message of the image topics, decoded, in delivery order.
std::vector<Read> read_images(McapReader& r, const McapSelection& base = {}) {
  McapSelection s = base;
  std::map<uint16_t, RosImageKind> kinds;
  for (const ImageTopic& t : image_topics(r))
    for (uint16_t c : t.channels) {
      s.channels.insert(c);
      kinds[c] = t.kind;
    }
  r.select(s);
  std::vector<Read> out;
  McapMessage m;
  while (r.next(m)) {
    const std::string& topic = r.channels().at(m.channel_id).topic;
    out.push_back({topic, m.log_time, m.publish_time, m.sequence, decode_ros_image(kinds.at(m.channel_id), m.data, topic)});
  }
  return out;
}

// The reference picture of a fixture frame (PNG or JPEG), as io reads it.
RawImage frame(const std::string& name) { return read_image(log_path("frames/" + name)); }

void expect_same_pixels(const RawImage& got, const RawImage& want, const std::string& what) {
  ASSERT_EQ(got.width, want.width) << what;
  ASSERT_EQ(got.height, want.height) << what;
  ASSERT_EQ(got.channels, want.channels) << what;
  ASSERT_EQ(got.bit_depth, want.bit_depth) << what;
  EXPECT_TRUE(got.samples == want.samples) << what << ": the decoded pixels differ from the reference image";
}

// A log's topics as drive.json records them, against what the reader delivered.
void expect_as_written(const std::vector<Read>& got, const nlohmann::json& topics) {
  std::map<std::string, std::vector<const Read*>> by_topic;
  uint64_t last = 0;
  for (const Read& r : got) {
    EXPECT_GE(r.log_time, last) << "messages must come in log time order";
    last = r.log_time;
    by_topic[r.topic].push_back(&r);
  }
  for (const auto& [topic, want] : topics.items()) {
    if (want["type"] != std::string(kImageType) && want["type"] != std::string(kCompressedImageType)) continue;
    const auto& have = by_topic[topic];
    ASSERT_EQ(have.size(), want["messages"].get<size_t>()) << topic;
    for (size_t i = 0; i < have.size(); ++i) {
      EXPECT_EQ(have[i]->log_time, want["log_times"][i].get<uint64_t>()) << topic << " " << i;
      EXPECT_EQ(have[i]->publish_time, want["publish_times"][i].get<uint64_t>()) << topic << " " << i;
      EXPECT_EQ(have[i]->sequence, want["sequences"][i].get<uint32_t>()) << topic << " " << i;
      const RosHeader& h = have[i]->image.header;
      EXPECT_EQ(uint64_t(h.sec) * 1'000'000'000 + h.nanosec, want["stamps"][i].get<uint64_t>()) << topic << " " << i;
    }
  }
}

void expect_drive_pixels(const std::vector<Read>& got) {
  std::map<std::string, int> k;
  for (const Read& r : got) {
    const int i = k[r.topic]++;
    if (r.topic == "/camera/front/image_raw") {
      expect_same_pixels(r.image.image, frame(fmt::format("front_{}.png", i)), r.topic);
      EXPECT_EQ(r.image.header.frame_id, "front");
    } else if (r.topic == "/camera/rear/image_raw") {
      expect_same_pixels(r.image.image, frame(fmt::format("rear_{}.png", i)), r.topic + " (bgr8)");
    } else if (r.topic == "/camera/front/image_raw/compressed") {
      expect_same_pixels(r.image.image, frame(fmt::format("front_compressed_{}.jpg", i)), r.topic);
      EXPECT_EQ(r.image.encoding, "rgb8; jpeg compressed bgr8");
    }
  }
}

TEST(McapReader, IndexedZstdLogFromMcapRos2SupportReadsAsWritten) {
  McapReader r(log_path("drive.mcap"));
  EXPECT_TRUE(r.indexed());
  EXPECT_EQ(r.profile(), "ros2");
  std::map<std::string, uint64_t> counts;
  for (const auto& [id, c] : r.channels()) counts[c.topic] = c.messages;
  for (const auto& [topic, want] : expected()["drive"].items()) EXPECT_EQ(counts[topic], want["messages"]) << topic;
  EXPECT_EQ(r.message_start_time(), expected()["t0"].get<uint64_t>());
  const std::vector<Read> got = read_images(r);
  EXPECT_EQ(got.size(), 12u);
  expect_as_written(got, expected()["drive"]);
  expect_drive_pixels(got);
}

TEST(McapReader, Lz4AndBigEndianCdrFromRosbags) {
  McapReader r(log_path("drive_lz4.mcap"));
  EXPECT_TRUE(r.indexed());
  const std::vector<Read> got = read_images(r);
  expect_as_written(got, expected()["cameras"]);
  expect_drive_pixels(got);
}

TEST(McapReader, UncompressedChunksWithoutSummaryAreScanned) {
  McapReader r(log_path("drive_plain.mcap"));
  EXPECT_FALSE(r.indexed());
  const std::vector<Read> got = read_images(r);
  expect_as_written(got, expected()["cameras"]);
  expect_drive_pixels(got);
}

TEST(McapReader, EveryEncodingDecodesAsItsPng) {
  McapReader r(log_path("encodings.mcap"));
  EXPECT_FALSE(r.indexed()) << "an unchunked log has no chunk index";
  McapSelection s;
  std::map<uint16_t, std::string> names;
  for (const auto& [id, c] : r.channels())
    if (c.topic.starts_with("/enc/")) {
      s.channels.insert(id);
      names[id] = c.topic.substr(5);
    }
  r.select(s);
  McapMessage m;
  int n = 0;
  while (r.next(m)) {
    const std::string& name = names.at(m.channel_id);
    const RosImageKind kind = name == "png" ? RosImageKind::Compressed : RosImageKind::Image;
    const RosImage img = decode_ros_image(kind, m.data, name);
    expect_same_pixels(img.image, frame("enc_" + name + ".png"), name);
    ++n;
  }
  EXPECT_EQ(n, 8);
}

TEST(McapReader, DepthAndUnknownEncodingsAreRefusedByName) {
  McapReader r(log_path("encodings.mcap"));
  McapSelection s;
  for (const auto& [id, c] : r.channels())
    if (c.topic == "/depth/image_raw") s.channels.insert(id);
  r.select(s);
  McapMessage m;
  ASSERT_TRUE(r.next(m));
  test::expect_error([&] { decode_ros_image(RosImageKind::Image, m.data, "/depth/image_raw"); },
                     "/depth/image_raw: encoding '16UC1' is a measurement image (depth or other sensor values), not a "
                     "camera picture; pixood detects on rgb8, bgr8, rgba8, bgra8, mono8, mono16");
  const std::vector<uint8_t> px(12, 1);
  const auto yuv = encode_ros_image({}, "yuv422", 2, 2, 6, false, std::as_bytes(std::span(px)));
  test::expect_error([&] { decode_ros_image(RosImageKind::Image, yuv, "m"); },
                     "m: image encoding 'yuv422' is not supported (pixood reads rgb8, bgr8");
  const auto short_step = encode_ros_image({}, "rgb8", 2, 2, 5, false, std::as_bytes(std::span(px).first(10)));
  test::expect_error([&] { decode_ros_image(RosImageKind::Image, short_step, "m"); },
                     "m: step 5 is less than a rgb8 row of 2 pixels (6 bytes)");
  const auto depth = encode_ros_compressed({}, "16UC1; compressedDepth png", std::as_bytes(std::span(px)));
  test::expect_error([&] { decode_ros_image(RosImageKind::Compressed, depth, "c"); },
                     "c: format '16UC1; compressedDepth png' is a compressed depth image");
}

TEST(McapReader, WindowAndEveryNthMessagePerTopic) {
  McapReader r(log_path("drive.mcap"));
  const uint64_t t0 = expected()["t0"];
  McapSelection s;
  s.start = t0 + 100'000'000;  // 100 ms .. 400 ms: front 1..4, compressed at 250, rear at 280
  s.end = t0 + 400'000'000;
  s.every = 2;
  const std::vector<Read> got = read_images(r, s);
  std::vector<std::pair<std::string, uint64_t>> have;
  for (const Read& x : got) have.emplace_back(x.topic, (x.log_time - t0) / 1'000'000);
  const std::vector<std::pair<std::string, uint64_t>> want = {
      {"/camera/front/image_raw", 100}, {"/camera/front/image_raw/compressed", 250},
      {"/camera/rear/image_raw", 280}, {"/camera/front/image_raw", 300}};
  EXPECT_EQ(have, want);
}

TEST(McapReader, DamagedLogsNameTheFileRecordAndOffset) {
  const auto bad = [](const std::string& name) { return log_path("bad/" + name); };
  const auto count_then_error = [&](const std::string& name, bool keep_going, size_t* delivered) {
    McapReader r(bad(name), {keep_going});
    McapSelection s;
    for (const auto& [id, c] : r.channels()) s.channels.insert(id);
    r.select(s);
    McapMessage m;
    *delivered = 0;
    return test::error_of([&] {
      while (r.next(m)) ++*delivered;
    });
  };
  size_t n = 0;
  // A cut file: the messages before the cut, then the offset of the record the cut went through.
  EXPECT_THAT(count_then_error("truncated.mcap", false, &n),
              HasSubstr("bad/truncated.mcap: Chunk record at offset 1265: declares 384 content bytes, but only 31 "
                        "remain in the file (truncated, or a corrupt length)"));
  EXPECT_EQ(n, 2u);
  EXPECT_THAT(count_then_error("truncated.mcap", true, &n), HasSubstr("only 31 remain"))
      << "keep_going cannot skip past the end of the file";
  EXPECT_THAT(count_then_error("crc.mcap", false, &n),
              HasSubstr("bad/crc.mcap: Chunk record at offset 1383: CRC mismatch of its uncompressed records"));
  EXPECT_EQ(n, 1u);
  EXPECT_THAT(count_then_error("compression.mcap", false, &n),
              HasSubstr("Chunk record at offset 842: compression 'brot' is not one MCAP defines (none, zstd, lz4)"));
  EXPECT_THAT(count_then_error("past_eof.mcap", false, &n),
              HasSubstr("bad/past_eof.mcap: Message record at offset 1766: declares 1099511627776 content bytes, "
                        "but only 1518 remain in the file"));
  EXPECT_EQ(n, 2u);
  // keep_going skips the bad chunk, delivers the rest and lists it.
  McapReader r(bad("crc.mcap"), {true});
  McapSelection s;
  for (const auto& [id, c] : r.channels()) s.channels.insert(id);
  r.select(s);
  McapMessage m;
  std::vector<uint64_t> times;
  while (r.next(m)) times.push_back(m.log_time);
  EXPECT_EQ(times.size(), 2u);
  ASSERT_EQ(r.damage().size(), 1u);
  EXPECT_EQ(r.damage()[0].offset, 1383u);
  EXPECT_THAT(r.damage()[0].message, HasSubstr("CRC mismatch"));
  // Not an MCAP file at all.
  test::TempDir tmp;
  test::write_file(tmp / "x.mcap", std::vector<unsigned char>{'h', 'e', 'l', 'l', 'o', '\n'});
  test::expect_error([&] { McapReader x((tmp / "x.mcap").string()); },
                     "x.mcap: not an MCAP file (it does not start with the MCAP magic bytes");
}

TEST(McapReader, TopicsAreResolvedOrRefusedWithTheListing) {
  McapReader r(log_path("drive.mcap"));
  const std::vector<ImageTopic> t = resolve_topics(r, {"/camera/rear/image_raw", "/camera/front/image_raw/compressed"});
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].kind, RosImageKind::Image);
  EXPECT_EQ(t[1].kind, RosImageKind::Compressed);
  EXPECT_EQ(t[1].messages, 3u);
  const std::string missing = test::error_of([&] { resolve_topics(r, {"/camera/left"}); });
  EXPECT_THAT(missing, HasSubstr("drive.mcap: no topic '/camera/left'; the image topics of this log are:\n"));
  EXPECT_THAT(missing, HasSubstr("/camera/rear/image_raw              sensor_msgs/msg/Image            3 message(s)"));
  test::expect_error([&] { resolve_topics(r, {"/imu"}); }, "topic '/imu' holds sensor_msgs/msg/Imu messages, not images");
  McapReader p(log_path("bad/schema_encoding.mcap"));
  test::expect_error([&] { resolve_topics(p, {"/cam"}); },
                     "topic '/cam' has schema encoding 'protobuf' and message encoding 'protobuf'; pixood reads ROS 2 "
                     "messages (schema encoding ros2msg or ros2idl, message encoding cdr)");
}

TEST(McapReader, TimeBoundsAreOffsetsOrRosTimes) {
  const uint64_t start = 1'700'000'000'000'000'000;
  EXPECT_EQ(parse_time_bound("", start, 7, "--start"), 7u);
  EXPECT_EQ(parse_time_bound("12.5", start, 0, "--start"), start + 12'500'000'000);
  EXPECT_EQ(parse_time_bound(".000000001", start, 0, "--start"), start + 1);
  EXPECT_EQ(parse_time_bound("1700000012.000000007", start, 0, "--end"), 1'700'000'012'000'000'007u);
  EXPECT_EQ(parse_time_bound("0", 5, 0, "--start"), 5u);
  for (const char* bad : {"-1", "1e3", "abc", ".", "1.2.3", "1.0000000001", " 1"})
    test::expect_error([&] { parse_time_bound(bad, start, 0, "--start"); },
                       fmt::format("--start: '{}' is not a time (seconds from the log's first message", bad));
  test::expect_error([&] { parse_time_bound("99999999999", start, 0, "--end"); },
                     "--end: '99999999999' lies past the largest log time");
  EXPECT_EQ(format_log_time(1'700'000'000'000'000'042), "1700000000.000000042");
}

}  // namespace
}  // namespace pixood::robotlog
