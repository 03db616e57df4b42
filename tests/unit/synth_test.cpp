// The synthetic world: determinism (frames, files, thread counts), valid label ids, anomaly objects on the
// drivable surface, consistent LostAndFound / OSDaR-AR files, the JPEG writer, option errors.
#include "synth/synth.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>

#include "pixood/error.h"
#include "pixood/image.h"
#include "support/test_support.h"
#include "synth/jpeg_writer.h"
#include "core/threads.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

const std::set<int> kCityIds = {0, 1, 4, 5, 7, 8, 9, 11, 12, 13, 17, 19, 20, 21, 22, 23, 24, 26, 27, 28};
const std::set<int> kRailIds = {0, 1, 2, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 15, 17, 18, 255};

using test::error_of;

// Every regular file under `root`, relative path → bytes.
std::map<std::string, std::vector<unsigned char>> tree(const fs::path& root) {
  std::map<std::string, std::vector<unsigned char>> files;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    if (e.is_regular_file()) files[fs::relative(e.path(), root).string()] = test::read_file(e.path());
  }
  return files;
}

TEST(Synth, ParsesKindsAndSizes) {
  EXPECT_EQ(parse_synth_kind("city"), SynthKind::City);
  EXPECT_EQ(parse_synth_kind("rail"), SynthKind::Rail);
  EXPECT_THAT(error_of([] { parse_synth_kind("boat"); }), HasSubstr("unknown synth kind 'boat' (expected city or rail)"));
  EXPECT_EQ(synth_default_width(SynthKind::City), 640);
  EXPECT_EQ(synth_default_height(SynthKind::City), 320);
  EXPECT_EQ(synth_default_height(SynthKind::Rail), 360);
}

TEST(Synth, SameSeedSameFrame) {
  for (SynthKind kind : {SynthKind::City, SynthKind::Rail}) {
    for (bool anomalies : {false, true}) {
      const SynthFrame a = render_synth_frame(kind, 160, 90, 11, anomalies);
      const SynthFrame b = render_synth_frame(kind, 160, 90, 11, anomalies);
      const SynthFrame c = render_synth_frame(kind, 160, 90, 12, anomalies);
      EXPECT_EQ(a.rgb, b.rgb);
      EXPECT_EQ(a.labels, b.labels);
      EXPECT_EQ(a.anomaly, b.anomaly);
      EXPECT_EQ(a.object_label_ids, b.object_label_ids);
      EXPECT_NE(a.rgb, c.rgb);
      ASSERT_EQ(a.rgb.size(), 160u * 90u * 3u);
      ASSERT_EQ(a.labels.size(), 160u * 90u);
    }
  }
}

TEST(Synth, LabelsUseValidIdsAndCoverTheMainClasses) {
  for (SynthKind kind : {SynthKind::City, SynthKind::Rail}) {
    const std::set<int>& valid = kind == SynthKind::City ? kCityIds : kRailIds;
    std::map<int, int64_t> count;
    for (uint64_t seed = 0; seed < 8; ++seed) {
      const SynthFrame f = render_synth_frame(kind, 192, 108, seed, false);
      for (uint8_t l : f.labels) ++count[l];
      for (uint8_t a : f.anomaly) ASSERT_EQ(a, 0);
    }
    for (const auto& [id, n] : count) EXPECT_TRUE(valid.count(id)) << "unexpected id " << id;
    const std::vector<int> main = kind == SynthKind::City ? std::vector<int>{1, 7, 8, 11, 17, 21, 22, 23, 26}
                                                          : std::vector<int>{5, 8, 9, 10, 12, 15, 17};
    for (int id : main) EXPECT_GT(count[id], 0) << "id " << id << " never drawn";
  }
}

TEST(Synth, AnomaliesLieOnTheDrivableSurface) {
  for (SynthKind kind : {SynthKind::City, SynthKind::Rail}) {
    for (uint64_t seed = 0; seed < 6; ++seed) {
      const SynthFrame f = render_synth_frame(kind, 192, 108, 100 + seed, true);
      const size_t objects = f.object_label_ids.size();
      ASSERT_GE(objects, 1u);
      ASSERT_LE(objects, 3u);
      ASSERT_EQ(f.object_kinds.size(), objects);
      std::vector<int64_t> pixels(objects + 1);
      for (size_t p = 0; p < f.anomaly.size(); ++p) {
        const uint8_t k = f.anomaly[p];
        ASSERT_LE(k, objects);
        ++pixels[k];
        if (k > 0) {
          ASSERT_EQ(f.drivable[p], 1) << "object pixel " << p << " off the drivable surface";
        }
      }
      for (size_t k = 1; k <= objects; ++k) EXPECT_GT(pixels[k], 0) << "object " << k << " invisible";
      for (uint8_t id : f.object_label_ids) EXPECT_TRUE((id >= 2 && id <= 12) || id == 24) << int(id);
    }
  }
}

TEST(Synth, LostAndFoundMapsAreConsistent) {
  const SynthFrame f = render_synth_frame(SynthKind::City, 192, 96, 7, true);
  const std::vector<uint8_t> ids = laf_label_ids(f), train = laf_train_ids(f);
  int64_t free_space = 0, objects = 0;
  for (size_t p = 0; p < ids.size(); ++p) {
    if (f.labels[p] == 1) {
      ASSERT_EQ(ids[p], 0) << "ego vehicle must be background";
    }
    if (f.anomaly[p]) {
      ASSERT_EQ(ids[p], f.object_label_ids[f.anomaly[p] - 1u]);
    }
    if (ids[p] == 1) {
      ASSERT_EQ(f.labels[p], 7) << "free space must be road";
    }
    ASSERT_EQ(train[p], ids[p] == 0 ? 255 : (ids[p] == 1 ? 1 : 2));
    free_space += ids[p] == 1;
    objects += ids[p] >= 2;
  }
  EXPECT_GT(free_space, 0);
  EXPECT_GT(objects, 0);
  const std::vector<uint8_t> mask = obstacle_mask(f);
  for (size_t p = 0; p < mask.size(); ++p) ASSERT_EQ(mask[p], f.anomaly[p] ? 255 : 0);
}

SynthOptions options(SynthKind kind, const fs::path& out) {
  SynthOptions o;
  o.kind = kind;
  o.out = out.string();
  o.frames = 3, o.val_frames = 2, o.anomalies = true, o.anomaly_frames = 3, o.seed = 5;
  o.width = 128, o.height = 72;
  return o;
}

TEST(Synth, WritesIdenticalFilesWhateverTheThreadCount) {
  test::TempDir tmp;
  const int threads = max_thread_count();
  for (SynthKind kind : {SynthKind::City, SynthKind::Rail}) {
    set_thread_count(1);
    write_synthetic_world(options(kind, tmp / "one"));
    set_thread_count(3);
    int calls = 0, last = 0;
    write_synthetic_world(options(kind, tmp / "three"), [&](int done, int total) {
      ++calls;
      last = done;
      EXPECT_EQ(total, 8);
    });
    EXPECT_EQ(calls, 8);
    EXPECT_EQ(last, 8);
    const auto a = tree(tmp / "one"), b = tree(tmp / "three");
    EXPECT_EQ(a.size(), b.size());
    for (const auto& [name, bytes] : a) {
      ASSERT_TRUE(b.count(name)) << name;
      EXPECT_TRUE(bytes == b.at(name)) << name << " differs";
    }
  }
  set_thread_count(threads);
}

TEST(Synth, CityLayoutFiles) {
  test::TempDir tmp;
  const SynthSummary s = write_synthetic_world(options(SynthKind::City, tmp.path()));
  EXPECT_EQ(s.train, 3);
  EXPECT_EQ(s.val, 2);
  EXPECT_EQ(s.anomaly, 3);
  EXPECT_EQ(s.anomaly_root, (tmp / "anomalies").string());
  for (const char* f : {"leftImg8bit/train/synth/synth_000002_000019_leftImg8bit.png",
                        "gtFine/train/synth/synth_000002_000019_gtFine_labelIds.png",
                        "leftImg8bit/val/synth/synth_000001_000019_leftImg8bit.png", "README.md", "synth.json"}) {
    EXPECT_TRUE(fs::exists(tmp / f)) << f;
  }
  const fs::path laf = tmp / "anomalies";
  for (int i = 0; i < 3; ++i) {
    const std::string id = "01_Synth_Street_000000_00000" + std::to_string(i);
    const RawImage img = read_image((laf / "leftImg8bit/test/01_Synth_Street" / (id + "_leftImg8bit.png")).string());
    const RawImage ids = read_image((laf / "gtCoarse/test/01_Synth_Street" / (id + "_gtCoarse_labelIds.png")).string());
    const RawImage train = read_image((laf / "gtCoarse/test/01_Synth_Street" / (id + "_gtCoarse_labelTrainIds.png")).string());
    ASSERT_EQ(img.width, 128);
    ASSERT_EQ(ids.channels, 1);
    ASSERT_EQ(ids.samples.size(), train.samples.size());
    int64_t objects = 0;
    for (size_t p = 0; p < ids.samples.size(); ++p) {
      const int v = ids.samples[p], t = train.samples[p];
      ASSERT_TRUE(v <= 12 || v == 24) << v;
      ASSERT_EQ(t, v == 0 ? 255 : (v == 1 ? 1 : 2));
      objects += v >= 2;
    }
    EXPECT_GT(objects, 0) << id;
    // The ego vehicle's band: the bottom row is background.
    for (int x = 0; x < ids.width; ++x) ASSERT_EQ(ids.at(ids.height - 1, x, 0), 0);
  }
}

TEST(Synth, RailLayoutFiles) {
  test::TempDir tmp;
  write_synthetic_world(options(SynthKind::Rail, tmp.path()));
  EXPECT_EQ(test::read_file(tmp / "splits/train.txt"), (std::vector<unsigned char>{'r', 's', '0', '0', '0', '0', '0', '\n',
                                                                                  'r', 's', '0', '0', '0', '0', '1', '\n',
                                                                                  'r', 's', '0', '0', '0', '0', '2', '\n'}));
  const auto val = test::read_file(tmp / "splits/val.txt");
  EXPECT_EQ(std::string(val.begin(), val.end()), "rs00003\nrs00004\n");
  const RawImage jpg = read_image((tmp / "jpgs/rs19_val/rs00004.jpg").string());
  EXPECT_EQ(jpg.width, 128);
  EXPECT_EQ(jpg.channels, 3);
  const auto config = test::read_file(tmp / "rs19-config.json");
  EXPECT_THAT(std::string(config.begin(), config.end()), HasSubstr("\"rail-embedded\""));
  for (int i = 0; i < 3; ++i) {
    const std::string name = "00000" + std::to_string(i) + ".png";
    const RawImage img = read_image((tmp / "anomalies/images/01_synth_track" / name).string());
    const RawImage mask = read_image((tmp / "anomalies/masks/01_synth_track" / name).string());
    ASSERT_EQ(img.width, mask.width);
    ASSERT_EQ(mask.channels, 1);
    int64_t obstacle = 0;
    for (uint16_t v : mask.samples) {
      ASSERT_TRUE(v == 0 || v == 255) << v;
      obstacle += v == 255;
    }
    EXPECT_GT(obstacle, 0) << name;
  }
  const auto readme = test::read_file(tmp / "README.md");
  EXPECT_THAT(std::string(readme.begin(), readme.end()), HasSubstr("255 obstacle"));
}

TEST(Synth, RerunReplacesAnEarlierRun) {
  test::TempDir tmp;
  SynthOptions o = options(SynthKind::City, tmp.path());
  write_synthetic_world(o);
  o.frames = 1, o.val_frames = 0, o.anomalies = false;
  write_synthetic_world(o);
  EXPECT_FALSE(fs::exists(tmp / "anomalies"));
  EXPECT_FALSE(fs::exists(tmp / "leftImg8bit/val"));
  EXPECT_FALSE(fs::exists(tmp / "leftImg8bit/train/synth/synth_000001_000019_leftImg8bit.png"));
  EXPECT_TRUE(fs::exists(tmp / "leftImg8bit/train/synth/synth_000000_000019_leftImg8bit.png"));
}

TEST(Synth, OptionErrors) {
  test::TempDir tmp;
  SynthOptions o = options(SynthKind::City, tmp / "out");
  o.frames = 0;
  EXPECT_THAT(error_of([&] { write_synthetic_world(o); }), HasSubstr("--frames must be at least 1"));
  o = options(SynthKind::City, tmp / "out");
  o.anomaly_frames = 0;
  EXPECT_THAT(error_of([&] { write_synthetic_world(o); }), HasSubstr("--anomaly-frames must be at least 1"));
  o = options(SynthKind::City, tmp / "out");
  o.val_frames = -2;
  EXPECT_THAT(error_of([&] { write_synthetic_world(o); }), HasSubstr("--val-frames must be 0 or more"));
  o = options(SynthKind::City, tmp / "out");
  o.width = 16;
  EXPECT_THAT(error_of([&] { write_synthetic_world(o); }), HasSubstr("--width 16 is outside 32..8192"));
  test::write_file(tmp / "file", std::vector<unsigned char>{'x'});
  o = options(SynthKind::City, tmp / "file" / "sub");
  EXPECT_THAT(error_of([&] { write_synthetic_world(o); }), HasSubstr("cannot create output folder '" + o.out + "'"));
  o = options(SynthKind::City, tmp / "file");
  EXPECT_THAT(error_of([&] { write_synthetic_world(o); }), HasSubstr("exists and is not a folder"));
  fs::create_directories(tmp / "foreign");
  test::write_file(tmp / "foreign" / "mine.txt", std::vector<unsigned char>{'x'});
  o = options(SynthKind::City, tmp / "foreign");
  EXPECT_THAT(error_of([&] { write_synthetic_world(o); }), HasSubstr("is not empty and holds no earlier `pixood synth` output"));
  EXPECT_TRUE(fs::exists(tmp / "foreign" / "mine.txt"));
}

TEST(Synth, JpegWriterRoundTrip) {
  const int w = 48, h = 32;
  std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const size_t p = static_cast<size_t>(y * w + x) * 3;
      rgb[p] = static_cast<uint8_t>(x * 5), rgb[p + 1] = static_cast<uint8_t>(y * 7), rgb[p + 2] = 128;
    }
  }
  const std::vector<uint8_t> bytes = synth::encode_jpeg_rgb8(w, h, rgb, 92);
  const RawImage back = decode_image(bytes, "round trip");
  ASSERT_EQ(back.width, w);
  ASSERT_EQ(back.channels, 3);
  double err = 0;
  for (size_t i = 0; i < rgb.size(); ++i) err += std::abs(int(back.samples[i]) - int(rgb[i]));
  EXPECT_LT(err / static_cast<double>(rgb.size()), 3.0);
  EXPECT_THAT(error_of([&] { synth::encode_jpeg_rgb8(w, h, rgb, 0); }), HasSubstr("quality 0 outside 1..100"));
  EXPECT_THAT(error_of([&] { synth::encode_jpeg_rgb8(w, h + 1, rgb, 90); }), HasSubstr("bytes for a 48x33 RGB image"));
}

}  // namespace
}  // namespace pixood
