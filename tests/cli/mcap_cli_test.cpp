// `pixood detect --input LOG.mcap` end to end on the logs of the independent implementations
// (tests/fixtures/mcap): each message's map and overlay equal, bit for bit, `pixood detect` on the same picture as
// an image file (the fixture's PNG, or the JPEG the message carries); the output log holds them as 32FC1 Images and
// PNG CompressedImages with the input's stamps; --every, --start, --end, --live, --keep-going, --copy-topics; the
// topic listing (exit 2). The independent reader's view of the output log: tests/python_module/test_mcap.py.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "robotlog/cdr.h"
#include "robotlog/log_topics.h"
#include "robotlog/mcap_reader.h"
#include "support/test_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string log_path(const std::string& name) { return test::fixture("mcap/" + name).string(); }

const nlohmann::json& expected() {
  static const nlohmann::json j = nlohmann::json::parse(std::ifstream(log_path("drive.json")));
  return j;
}

std::vector<unsigned char> bytes_of(const fs::path& p) {
  EXPECT_TRUE(fs::exists(p)) << p;
  return test::read_file(p);
}

// Every message of `topic` in `log`: (log time, header stamp in ns, the CDR bytes).
struct Msg {
  uint64_t log_time, stamp;
  std::vector<std::byte> cdr;
};
std::vector<Msg> messages(const std::string& log, const std::string& topic) {
  robotlog::McapReader r(log);
  robotlog::McapSelection s;
  for (const auto& [id, c] : r.channels())
    if (c.topic == topic) s.channels.insert(id);
  r.select(s);
  std::vector<Msg> out;
  robotlog::McapMessage m;
  while (r.next(m)) {
    robotlog::CdrReader c(m.data, topic);
    const uint64_t sec = static_cast<uint32_t>(c.i32("sec"));
    const uint64_t stamp = sec * 1'000'000'000 + c.u32("nanosec");
    out.push_back({m.log_time, stamp, {m.data.begin(), m.data.end()}});
  }
  return out;
}

// The CDR bytes of sensor_msgs/Image's or CompressedImage's data field.
std::vector<std::byte> payload(const std::vector<std::byte>& cdr, bool compressed) {
  robotlog::CdrReader c(cdr, "m");
  c.i32("sec"), c.u32("nanosec"), c.string("frame_id");
  if (!compressed) {
    c.u32("height"), c.u32("width");
    EXPECT_EQ(c.string("encoding"), "32FC1");
    EXPECT_EQ(c.u8("is_bigendian"), 0);
    c.u32("step");
  } else {
    EXPECT_EQ(c.string("format"), "png");
  }
  const auto d = c.byte_sequence("data");
  return {d.begin(), d.end()};
}

// The .npy's float data (after its header).
std::vector<std::byte> npy_data(const fs::path& p) {
  const std::vector<unsigned char> b = bytes_of(p);
  const size_t header = 10 + (static_cast<size_t>(b[8]) | (static_cast<size_t>(b[9]) << 8));
  const auto* s = reinterpret_cast<const std::byte*>(b.data());
  return {s + header, s + b.size()};
}

TEST(McapCli, MapsAndOverlaysEqualDetectOnTheSamePictureAsAnImage) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  const fs::path out = tmp / "out", log = tmp / "out.mcap";
  const auto r = test::run_cli({"detect", "--model", model, "--input", log_path("drive.mcap"), "--topic",
                                "/camera/front/image_raw", "--topic", "/camera/rear/image_raw", "--topic",
                                "/camera/front/image_raw/compressed", "--out", out.string(), "--out-mcap",
                                log.string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("12 message(s) of"));
  EXPECT_THAT(r.out, HasSubstr("read through its index"));
  EXPECT_THAT(r.out, HasSubstr("output log: " + log.string() + " (24 message(s) written, 0 copied)"));
  // The same pictures as image files, through the folder path.
  const fs::path images = tmp / "images";
  fs::create_directories(images);
  for (const auto& e : fs::directory_iterator(test::fixture("mcap/frames")))
    if (!e.path().filename().string().starts_with("enc_")) fs::copy_file(e.path(), images / e.path().filename());
  const auto f = test::run_cli({"detect", "--model", model, "--input", images.string(), "--output",
                                (tmp / "folder").string()});
  ASSERT_EQ(f.exit_code, 0) << f.out;
  struct Topic {
    std::string topic, folder, frame, ext;
  };
  for (const Topic& t : std::vector<Topic>{{"/camera/front/image_raw", "camera/front/image_raw", "front_", ".png"},
                                           {"/camera/rear/image_raw", "camera/rear/image_raw", "rear_", ".png"},
                                           {"/camera/front/image_raw/compressed", "camera/front/image_raw/compressed",
                                            "front_compressed_", ".jpg"}}) {
    const nlohmann::json& want = expected()["drive"][t.topic];
    const std::vector<Msg> anomaly = messages(log.string(), t.topic + "/anomaly");
    const std::vector<Msg> overlay = messages(log.string(), t.topic + "/overlay");
    ASSERT_EQ(anomaly.size(), want["messages"].get<size_t>()) << t.topic;
    ASSERT_EQ(overlay.size(), anomaly.size()) << t.topic;
    for (size_t k = 0; k < anomaly.size(); ++k) {
      const uint64_t lt = want["log_times"][k];
      const std::string stem = robotlog::format_log_time(lt);
      const fs::path image = tmp / "folder" / (t.frame + std::to_string(k));
      const std::string what = t.topic + " message " + std::to_string(k);
      // The folder outputs of the log run are the image run's, byte for byte.
      EXPECT_TRUE(bytes_of(out / t.folder / (stem + ".anomaly.npy")) == bytes_of(image.string() + ".anomaly.npy"))
          << what << ": the map differs from the image run's";
      EXPECT_TRUE(bytes_of(out / t.folder / (stem + ".overlay.png")) == bytes_of(image.string() + ".overlay.png"))
          << what << ": the overlay differs from the image run's";
      // The output log: the input's log time and header stamp; the map's floats and the overlay's PNG bytes.
      EXPECT_EQ(anomaly[k].log_time, lt) << what;
      EXPECT_EQ(anomaly[k].stamp, want["stamps"][k].get<uint64_t>()) << what;
      EXPECT_EQ(overlay[k].stamp, want["stamps"][k].get<uint64_t>()) << what;
      EXPECT_TRUE(payload(anomaly[k].cdr, false) == npy_data(image.string() + ".anomaly.npy")) << what;
      const std::vector<unsigned char> png = bytes_of(image.string() + ".overlay.png");
      const std::vector<std::byte> got = payload(overlay[k].cdr, true);
      EXPECT_TRUE(got.size() == png.size() && std::memcmp(got.data(), png.data(), png.size()) == 0) << what;
    }
  }
  const auto csv = bytes_of(out / "frames.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 13);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(out / "mcap.json"));
  EXPECT_EQ(j["detected"], 12);
  EXPECT_TRUE(j["error"].is_null());
}

TEST(McapCli, WithoutTopicTheImageTopicsAreListed) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  const auto r = test::run_cli({"detect", "--model", model, "--input", log_path("drive.mcap")});
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("its image topics are:\n"));
  EXPECT_THAT(r.out, HasSubstr("/camera/front/image_raw/compressed  sensor_msgs/msg/CompressedImage  3 message(s)"));
  EXPECT_THAT(r.out, ::testing::Not(HasSubstr("/imu")));
}

TEST(McapCli, BagFolderIsReadAsItsLogFile) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  fs::create_directories(tmp / "bag");
  std::ofstream(tmp / "bag" / "metadata.yaml") << "rosbag2_bagfile_information:\n";
  fs::copy_file(log_path("drive.mcap"), tmp / "bag" / "bag_0.mcap");
  const auto r = test::run_cli({"detect", "--model", model, "--input", (tmp / "bag").string(), "--topic",
                                "/camera/rear/image_raw", "--out", (tmp / "o").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("3 message(s) of " + (tmp / "bag" / "bag_0.mcap").string()));
  fs::copy_file(log_path("drive.mcap"), tmp / "bag" / "bag_1.mcap");
  test::expect_error(test::run_cli({"detect", "--model", model, "--input", (tmp / "bag").string(), "--topic",
                                    "/camera/rear/image_raw"}),
                     (tmp / "bag").string() + " is a rosbag2 bag split into 2 MCAP files; detect each with --input "
                     "FILE:\n  " + (tmp / "bag" / "bag_0.mcap").string());
}

TEST(McapCli, EveryWindowAndCopiedTopics) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  const fs::path log = tmp / "o.mcap";
  // 0.1 s .. ROS time t0 + 0.45 s: front at 100..400 ms (every 2nd: 100, 300).
  const auto r = test::run_cli({"detect", "--model", model, "--input", log_path("drive.mcap"), "--topic",
                                "/camera/front/image_raw", "--start", "0.1", "--end", "1700000000.45", "--every", "2",
                                "--out-mcap", log.string(), "--copy-topics"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("2 message(s) of"));
  EXPECT_THAT(r.out, HasSubstr("between log times 1700000000.100000000 and 1700000000.450000000"));
  EXPECT_FALSE(fs::exists(tmp / "detect-out")) << "--out-mcap alone writes no folder";
  const uint64_t t0 = expected()["t0"];
  std::vector<uint64_t> ms;
  for (const Msg& m : messages(log.string(), "/camera/front/image_raw/anomaly")) ms.push_back((m.log_time - t0) / 1000000);
  EXPECT_EQ(ms, (std::vector<uint64_t>{100, 300}));
  // The copy: every input message of the window (imu every 50 ms: 100..450 → 8), in log time order.
  robotlog::McapReader out(log.string());
  std::map<std::string, uint64_t> counts;
  for (const auto& [id, c] : out.channels()) counts[c.topic] = c.messages;
  EXPECT_EQ(counts["/imu"], 8u);
  EXPECT_EQ(counts["/camera/front/image_raw"], 4u);
  EXPECT_EQ(counts["/camera/rear/image_raw"], 1u);
  EXPECT_EQ(counts["/camera/front/image_raw/anomaly"], 2u);
  EXPECT_EQ(out.channels().at(1).schema->name, "sensor_msgs/msg/Image");
  // Copying a log that already holds pixood's outputs would write them twice: refused.
  const auto again = test::run_cli({"detect", "--model", model, "--input", log.string(), "--topic",
                                    "/camera/front/image_raw", "--out-mcap", (tmp / "o2.mcap").string(),
                                    "--copy-topics"});
  test::expect_error(again, "--copy-topics: " + log.string() + " already has a topic /camera/front/image_raw/anomaly");
  // A window without messages.
  test::expect_error(test::run_cli({"detect", "--model", model, "--input", log_path("drive.mcap"), "--topic",
                                    "/camera/rear/image_raw", "--start", "0.6", "--out", (tmp / "x").string()}),
                     "no message of /camera/rear/image_raw between log times 1700000000.600000000 and "
                     "1700000000.600000000 (the log spans 1700000000.000000000 .. 1700000000.600000000)");
}

TEST(McapCli, LiveKeepsTheLogsClock) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  const auto t = std::chrono::steady_clock::now();
  const auto r = test::run_cli({"detect", "--model", model, "--input", log_path("drive.mcap"), "--topic",
                                "/camera/front/image_raw", "--live", "--out", (tmp / "o").string()});
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(tmp / "o" / "mcap.json"));
  EXPECT_EQ(j["detected"].get<int>() + j["dropped"].get<int>(), 6) << "every message detected or counted as dropped";
  EXPECT_GE(s, 0.5) << "the six messages span 0.5 s of log time";
}

TEST(McapCli, DamageEndsAfterTheGoodMessagesOrIsSkippedWithKeepGoing) {
  test::TempDir tmp;
  const std::string model = test::make_tiny_cli_model(tmp);
  const fs::path log = tmp / "t.mcap";
  const auto cut = test::run_cli({"detect", "--model", model, "--input", log_path("bad/truncated.mcap"), "--topic",
                                  "/cam", "--out-mcap", log.string()});
  test::expect_error(cut, "truncated.mcap: Chunk record at offset 1265: declares 384 content bytes, but only 31 remain "
                          "in the file (truncated, or a corrupt length); the 2 message(s) before it were detected "
                          "and written into " + log.string());
  EXPECT_EQ(messages(log.string(), "/cam/anomaly").size(), 2u) << "the output log is finished with the good messages";
  const auto kept = test::run_cli({"detect", "--model", model, "--input", log_path("bad/crc.mcap"), "--topic", "/cam",
                                   "--keep-going", "--out", (tmp / "k").string()});
  test::expect_error(kept, "1 damaged chunk(s) or message(s) skipped; the outputs hold every other message");
  EXPECT_THAT(kept.out, HasSubstr("crc.mcap: Chunk record at offset 1383: CRC mismatch"));
  EXPECT_THAT(kept.out, HasSubstr("2 message(s) of"));
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(tmp / "k" / "mcap.json"));
  EXPECT_EQ(j["detected"], 2);
  EXPECT_EQ(j["skipped"].size(), 1u);
}

}  // namespace
}  // namespace pixood
