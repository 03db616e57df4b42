// Video files through pixood (src/video): the decoder's frame count and times, the pipeline's maps equal to
// detecting each decoded frame as an image (bit for bit), --every, live dropping, corrupt and truncated files
// ending in an error after the good frames, and bad inputs. Videos are made here (64x48, 10 frames).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "io/npy.h"
#include "model/random_model.h"
#include "pixood/model.h"
#include "support/test_support.h"
#include "support/video_support.h"
#include "video/decoder.h"
#include "video/detect_video.h"
#include "video/overlay.h"
#include "io/visualize.h"
#include "video/source.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A tiny random model (2 blocks of width 32): the maps are meaningless, their equality is what is tested.
const Model& tiny_model() {
  static const Model m = [] {
    static test::TempDir tmp;
    RandomModelSpec s;
    s.arch = "dinov3_vits16";
    s.depth = 2;
    s.embed_dim = 32;
    s.heads = 2;
    s.mlp = 64;
    s.classes = 3;
    s.prototypes_per_class = 4;
    s.np_grid = 100;
    s.label = 64;
    const std::string path = (tmp / "m.pixood").string();
    write_model(path, make_random_model(s));
    return Model::open(path);
  }();
  return m;
}

Session tiny_session() {
  SessionOptions o;
  o.threads = 1;
  return tiny_model().session(o);
}

std::vector<std::string> csv_rows(const fs::path& p) {
  std::ifstream f(p);
  std::vector<std::string> rows;
  std::string line;
  std::getline(f, line);  // the header
  while (std::getline(f, line)) rows.push_back(line);
  return rows;
}

TEST(VideoSource, KindsByName) {
  using video::SourceKind;
  EXPECT_EQ(video::source_kind("drive.mp4"), SourceKind::File);
  EXPECT_EQ(video::source_kind("a/b/DRIVE.MKV"), SourceKind::File);
  EXPECT_EQ(video::source_kind("rtsp://cam.local:554/stream"), SourceKind::Url);
  EXPECT_EQ(video::source_kind("/dev/video0"), SourceKind::Device);
  EXPECT_EQ(video::source_kind("/dev/null"), SourceKind::Device);  // a character device
  EXPECT_EQ(video::source_kind("frame.png"), SourceKind::NotVideo);
  EXPECT_EQ(video::source_kind("images/"), SourceKind::NotVideo);
  EXPECT_EQ(video::source_kind("c:/x.png"), SourceKind::NotVideo);
}

TEST(VideoDecoder, FrameCountAndTimestamps) {
  test::TempDir tmp;
  for (const char* codec : {"mpeg4", "libx264"}) {
    const fs::path p = tmp / (std::string(codec) + ".mp4");
    test::write_synthetic_video(p, {.width = 64, .height = 48, .frames = 10, .fps = 10, .codec = codec});
    video::Decoder d(p.string());
    EXPECT_EQ(d.info().width, 64);
    EXPECT_EQ(d.info().height, 48);
    EXPECT_EQ(d.info().frames, 10) << codec;
    EXPECT_NEAR(d.info().fps, 10.0, 0.01) << codec;
    video::DecodedFrame f;
    int n = 0;
    while (d.next(f)) {
      EXPECT_EQ(f.index, n);
      EXPECT_NEAR(f.time, n * 0.1, 1e-3) << codec << " frame " << n;  // the encoder's millisecond clock
      EXPECT_EQ(f.rgb.size(), 64u * 48u * 3u);
      ++n;
    }
    EXPECT_EQ(n, 10) << codec;
  }
}

TEST(VideoDecoder, OddSizeIsPaddedToEven) {
  test::TempDir tmp;
  test::write_synthetic_video(tmp / "odd.mkv", {.width = 63, .height = 47, .frames = 3});
  const auto frames = test::reference_decode(tmp / "odd.mkv");
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].width, 64);
  EXPECT_EQ(frames[0].height, 48);
}

// Frame k's map from the pipeline == Session::detect on frame k decoded independently, bit for bit; the frame the
// pipeline hands over is that same decoded frame.
TEST(VideoDetect, MapsEqualDetectingEachDecodedFrame) {
  test::TempDir tmp;
  for (const char* codec : {"mpeg4", "libx264"}) {
    const fs::path p = tmp / (std::string(codec) + ".mp4");
    test::write_synthetic_video(p, {.frames = 10, .codec = codec});
    const std::vector<test::ReferenceFrame> ref = test::reference_decode(p);
    ASSERT_EQ(ref.size(), 10u);
    Session s = tiny_session();
    Session check = tiny_session();
    video::VideoDetectOptions o;
    o.input = p.string();
    o.output = (tmp / codec).string();
    o.save_maps = true;
    std::vector<int64_t> seen;
    const video::VideoDetectResult r = video::detect_video(s, o, [&](const video::VideoFrameResult& f) {
      seen.push_back(f.index);
      const test::ReferenceFrame& want = ref.at(static_cast<size_t>(f.index));
      EXPECT_TRUE(std::equal(f.rgb.begin(), f.rgb.end(), want.rgb.begin(), want.rgb.end())) << f.index;
    });
    EXPECT_EQ(r.decoded, 10);
    EXPECT_EQ(r.detected, 10);
    EXPECT_EQ(r.dropped, 0);
    EXPECT_EQ(seen, (std::vector<int64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
    for (size_t k = 0; k < ref.size(); ++k) {
      const Detection d = check.detect(ImageView::rgb8(ref[k].rgb.data(), ref[k].width, ref[k].height));
      const fs::path map = tmp / codec / video::frame_map_name(static_cast<int64_t>(k), ref[k].time);
      ASSERT_TRUE(fs::exists(map)) << map;
      const std::vector<float> got = read_npy(map.string()).to_f32_vector();
      ASSERT_EQ(got.size(), d.anomaly.size());
      EXPECT_EQ(std::memcmp(got.data(), d.anomaly.data(), got.size() * sizeof(float)), 0) << codec << " frame " << k;
    }
    EXPECT_EQ(csv_rows(tmp / codec / "frames.csv").size(), 10u);
    EXPECT_TRUE(fs::exists(tmp / codec / "video.json"));
  }
}

TEST(VideoDetect, EveryNthFrameAndOverlayVideo) {
  test::TempDir tmp;
  test::write_synthetic_video(tmp / "v.mp4", {.frames = 10});
  Session s = tiny_session();
  video::VideoDetectOptions o;
  o.input = (tmp / "v.mp4").string();
  o.video_out = (tmp / "overlay.mp4").string();
  o.every = 3;
  std::vector<int64_t> seen;
  std::vector<double> times;
  const auto r = video::detect_video(s, o, [&](const video::VideoFrameResult& f) {
    seen.push_back(f.index);
    times.push_back(f.time);
  });
  EXPECT_EQ(seen, (std::vector<int64_t>{0, 3, 6, 9}));
  EXPECT_NEAR(times.at(1), 0.3, 1e-3);
  EXPECT_EQ(r.skipped, 6);
  const auto overlay = test::reference_decode(tmp / "overlay.mp4");
  ASSERT_EQ(overlay.size(), 4u);  // one overlay frame per detected frame, at the source's times
  EXPECT_NEAR(overlay[3].time, 0.9, 1e-3);
  EXPECT_EQ(overlay[0].width, 480);   // the image overlay's picture: at least 480 px wide ...
  EXPECT_GT(overlay[0].height, 48);   // ... with its footer below the frame
}

// The overlay video's frames are the image overlays of the same frames (one routine, io/visualize.h): exactly,
// before encoding (overlay_frame vs anomaly_overlay of the frame as load_rgb reads it); after encoding, within
// the codec's loss, and the part outside the scoring region is dimmed, not painted solid.
TEST(VideoDetect, OverlayVideoIsTheImageOverlay) {
  test::TempDir tmp;
  test::write_synthetic_video(tmp / "v.mp4", {.frames = 3, .codec = "libx264"});
  SessionOptions so;
  so.threads = 1;
  so.class_map = true;
  so.classes = ClassSelection::list({"0"});  // a scoring region smaller than the frame
  Session s = tiny_model().session(so);
  video::VideoDetectOptions o;
  o.input = (tmp / "v.mp4").string();
  o.video_out = (tmp / "overlay.mkv").string();
  o.caption.threshold = 0.2f;
  o.caption.scoring_classes = {"class0"};
  o.num_classes = static_cast<int>(tiny_model().info().classes.size());
  std::vector<std::vector<uint8_t>> expected;
  int ow = 0, oh = 0;
  video::detect_video(s, o, [&](const video::VideoFrameResult& f) {
    std::vector<uint8_t> bytes;
    video::overlay_frame(f.rgb, f.width, f.height, *f.detection, o.num_classes, o.caption, bytes, &ow, &oh);
    // The image path: the frame as a PNG read back by load_rgb, the region as detect writes it.
    RawImage raw;
    raw.width = f.width, raw.height = f.height, raw.channels = 3;
    raw.samples.assign(f.rgb.begin(), f.rgb.end());
    const Image img = to_rgb(raw);
    const std::vector<uint8_t> region = scoring_region(f.width, f.height, f.detection->class_map,
                                                       f.detection->classes, o.num_classes);
    const RawImage pic = anomaly_overlay(img, f.detection->anomaly, region, o.caption);
    ASSERT_EQ(pic.width, ow);
    ASSERT_EQ(pic.height, oh);
    ASSERT_EQ(pic.samples.size(), bytes.size());
    EXPECT_TRUE(std::equal(bytes.begin(), bytes.end(), pic.samples.begin())) << "frame " << f.index;
    expected.push_back(bytes);
  });
  const auto video = test::reference_decode(tmp / "overlay.mkv");
  ASSERT_EQ(video.size(), expected.size());
  for (size_t k = 0; k < video.size(); ++k) {
    ASSERT_EQ(video[k].width, ow);
    ASSERT_EQ(video[k].height, oh);
    double diff = 0;
    for (size_t i = 0; i < expected[k].size(); ++i) diff += std::abs(int(video[k].rgb[i]) - int(expected[k][i]));
    EXPECT_LT(diff / static_cast<double>(expected[k].size()), 4.0) << "frame " << k;  // lossy H.264 / MPEG-4
  }
  // No pixel of the frame part is a solid paint colour (yellow / red at full strength) outside the region: dimmed.
  size_t solid = 0;
  for (size_t i = 0; i < static_cast<size_t>(64 * 48); ++i) {
    const uint8_t* p = &expected[0][3 * i];
    solid += p[0] > 240 && p[1] > 200 && p[2] < 60;
  }
  EXPECT_EQ(solid, 0u);
}

// The index at the front, the tail cut off: the first frames decode, then the file ends before its declared count.
TEST(VideoDetect, TruncatedFileEndsInAnErrorAfterTheGoodFrames) {
  test::TempDir tmp;
  test::write_synthetic_video(tmp / "full.mp4", {.frames = 10, .faststart = true});
  std::vector<unsigned char> bytes = test::read_file(tmp / "full.mp4");
  bytes.resize(bytes.size() * 9 / 10);
  test::write_file(tmp / "cut.mp4", bytes);
  Session s = tiny_session();
  video::VideoDetectOptions o;
  o.input = (tmp / "cut.mp4").string();
  o.output = (tmp / "out").string();
  o.video_out = (tmp / "overlay.mkv").string();
  o.save_maps = true;
  const std::string msg = test::error_of([&] { video::detect_video(s, o); });
  EXPECT_THAT(msg, HasSubstr((tmp / "cut.mp4").string()));
  EXPECT_THAT(msg, HasSubstr("good frame(s)"));
  const size_t good = csv_rows(tmp / "out" / "frames.csv").size();
  EXPECT_GE(good, 2u) << msg;
  EXPECT_LT(good, 10u);
  EXPECT_THAT(msg, HasSubstr(std::to_string(good) + " frame(s) before it were detected and written"));
  size_t maps = 0;
  for (const auto& e : fs::directory_iterator(tmp / "out")) maps += e.path().string().ends_with(".anomaly.npy");
  EXPECT_EQ(maps, good);
  EXPECT_EQ(test::reference_decode(tmp / "overlay.mkv").size(), good);  // the overlay video was finished
}

TEST(VideoDetect, CorruptDataEndsInAnErrorAfterTheGoodFrames) {
  test::TempDir tmp;
  test::write_synthetic_video(tmp / "full.mp4", {.frames = 10, .faststart = true});
  std::vector<unsigned char> bytes = test::read_file(tmp / "full.mp4");
  for (size_t i = bytes.size() * 6 / 10; i < bytes.size() * 8 / 10; ++i) bytes[i] = static_cast<unsigned char>(i * 97);
  test::write_file(tmp / "bad.mp4", bytes);
  Session s = tiny_session();
  video::VideoDetectOptions o;
  o.input = (tmp / "bad.mp4").string();
  o.output = (tmp / "out").string();
  const std::string msg = test::error_of([&] { video::detect_video(s, o); });
  EXPECT_THAT(msg, HasSubstr("corrupt"));
  const size_t good = csv_rows(tmp / "out" / "frames.csv").size();
  EXPECT_GE(good, 2u) << msg;
  EXPECT_LT(good, 10u);
}

// A detector slower than the source: frames are dropped to keep up, and every decoded frame is accounted for.
TEST(VideoDetect, LiveDropsFramesToKeepUpAndCountsThem) {
  test::TempDir tmp;
  test::write_synthetic_video(tmp / "v.mp4", {.frames = 20, .fps = 20});  // one second
  Session s = tiny_session();
  video::VideoDetectOptions o;
  o.input = (tmp / "v.mp4").string();
  o.live = true;
  std::vector<int64_t> seen;
  const auto start = std::chrono::steady_clock::now();
  const auto r = video::detect_video(s, o, [&](const video::VideoFrameResult& f) {
    seen.push_back(f.index);
    std::this_thread::sleep_for(std::chrono::milliseconds(150));  // a deliberately slow consumer
  });
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  EXPECT_EQ(r.decoded, 20);
  EXPECT_EQ(r.detected + r.dropped, 20);
  EXPECT_GE(r.dropped, 8);  // ~7 frames fit in one second at 150 ms each
  EXPECT_EQ(static_cast<int64_t>(seen.size()), r.detected);
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  EXPECT_EQ(seen.back(), 19);  // the newest frame is never the one dropped
  EXPECT_LT(seconds, 3.0);     // kept up with the one-second source (slack for a busy machine)

  // Without --live nothing is dropped and the file is read as fast as the detector goes.
  o.live = false;
  const auto all = video::detect_video(s, o);
  EXPECT_EQ(all.detected, 20);
  EXPECT_EQ(all.dropped, 0);
}

TEST(VideoDetect, BadInputs) {
  test::TempDir tmp;
  Session s = tiny_session();
  video::VideoDetectOptions o;
  o.input = (tmp / "none.mp4").string();
  test::expect_error([&] { video::detect_video(s, o); }, "none.mp4' does not exist");
  // A FIFO named like a video would block FFmpeg's open forever: refused before it is opened.
  ASSERT_EQ(::mkfifo((tmp / "pipe.mp4").c_str(), 0600), 0);
  o.input = (tmp / "pipe.mp4").string();
  test::expect_error([&] { video::detect_video(s, o); }, "pipe.mp4' is a FIFO (named pipe), not a regular file");
  std::ofstream(tmp / "notes.mp4") << "not a video\n";
  o.input = (tmp / "notes.mp4").string();
  test::expect_error([&] { video::detect_video(s, o); }, "notes.mp4: not a video this build can read");
  o.input = "/dev/null";
  test::expect_error([&] { video::detect_video(s, o); }, "/dev/null: cannot open the camera (video4linux2)");
  o.input = "rtsp://127.0.0.1:1/none";
  test::expect_error([&] { video::detect_video(s, o); }, "rtsp://127.0.0.1:1/none: cannot open the stream");
  test::write_synthetic_video(tmp / "v.mp4", {.frames = 2});
  o.input = (tmp / "v.mp4").string();
  o.every = 0;
  test::expect_error([&] { video::detect_video(s, o); }, "--every: 0 is not a positive number");
  o.every = 1;
  o.video_out = (tmp / "o.xyz").string();
  test::expect_error([&] { video::detect_video(s, o); }, "no video container for this file name");
}

}  // namespace
}  // namespace pixood
