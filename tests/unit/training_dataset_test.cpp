// Training dataset readers: hand-made Cityscapes / RailSem19 / folder layouts and the ones `synth` writes, read
// back with their label mappings; every error case asserts its message.
#include "data/training_dataset.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "pixood/error.h"
#include "support/test_support.h"
#include "synth/jpeg_writer.h"
#include "synth/synth.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

void write_rgb(const fs::path& path, int w, int h, int seed = 0) {
  fs::create_directories(path.parent_path());
  std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>((i * 7 + static_cast<size_t>(seed) * 13) % 251);
  write_png_rgb8(path.string(), w, h, rgb);
}

void write_gray(const fs::path& path, int w, int h, const std::vector<uint16_t>& values, int depth = 8) {
  fs::create_directories(path.parent_path());
  RawImage raw;
  raw.width = w, raw.height = h, raw.channels = 1, raw.bit_depth = depth;
  raw.samples = values;
  write_png(path.string(), raw);
}

void write_text(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

using test::error_of;

// A Cityscapes tree with two cities; labelIds chosen to cover mapped, unmapped and out-of-table values.
void make_cityscapes(const fs::path& root) {
  for (const char* name : {"bonn_000001_000019", "aachen_000000_000019", "aachen_000002_000019"}) {
    const std::string city = std::string(name).substr(0, std::string(name).find('_'));
    write_rgb(root / "leftImg8bit/train" / city / (std::string(name) + "_leftImg8bit.png"), 4, 3);
    write_gray(root / "gtFine/train" / city / (std::string(name) + "_gtFine_labelIds.png"), 4, 3,
               {7, 8, 11, 1, 26, 33, 0, 23, 24, 255, 34, 31});
  }
}

TEST(TrainingDataset, ParsesKinds) {
  EXPECT_EQ(parse_dataset_kind("cityscapes"), DatasetKind::Cityscapes);
  EXPECT_EQ(parse_dataset_kind("railsem19"), DatasetKind::RailSem19);
  EXPECT_EQ(parse_dataset_kind("folder"), DatasetKind::Folder);
  EXPECT_THAT(error_of([] { parse_dataset_kind("kitti"); }), HasSubstr("expected cityscapes, railsem19 or folder"));
}

TEST(TrainingDataset, CityscapesTrainIdTable) {
  const std::vector<std::pair<int, int>> table = {{0, 255},  {1, 255},  {6, 255}, {7, 0},   {8, 1},   {9, 255},
                                                  {10, 255}, {11, 2},   {12, 3},  {13, 4},  {16, 255}, {17, 5},
                                                  {18, 255}, {19, 6},   {20, 7},  {21, 8},  {22, 9},  {23, 10},
                                                  {24, 11},  {25, 12},  {26, 13}, {27, 14}, {28, 15}, {29, 255},
                                                  {30, 255}, {31, 16},  {32, 17}, {33, 18}, {34, 255}, {-1, 255}};
  for (auto [id, train] : table) EXPECT_EQ(cityscapes_train_id(id), train) << "labelId " << id;
}

TEST(TrainingDataset, CityscapesByHand) {
  test::TempDir tmp;
  make_cityscapes(tmp.path());
  auto ds = TrainingDataset::open(DatasetKind::Cityscapes, tmp.path().string());
  ASSERT_EQ(ds->size(), 3u);
  EXPECT_EQ(ds->frame(0).name, "aachen_000000_000019");
  EXPECT_EQ(ds->frame(2).name, "bonn_000001_000019");
  ASSERT_EQ(ds->num_classes(), 19);
  EXPECT_EQ(ds->class_names().front(), "road");
  EXPECT_EQ(ds->class_names().back(), "bicycle");
  const LabeledSample s = ds->load(1);
  EXPECT_EQ(s.image.width, 4);
  EXPECT_EQ(s.image.height, 3);
  EXPECT_THAT(s.labels, ElementsAre(0, 1, 2, 255, 13, 18, 255, 10, 11, 255, 255, 16));
  int w = 0, h = 0;
  EXPECT_EQ(ds->load_labels(2, &w, &h), s.labels);
  EXPECT_EQ(w, 4);
  EXPECT_EQ(h, 3);
}

TEST(TrainingDataset, SplitFileSelectsAndOrders) {
  test::TempDir tmp;
  make_cityscapes(tmp.path());
  write_text(tmp / "list.txt",
             "# chosen frames\nbonn/bonn_000001_000019_leftImg8bit.png\n\n  aachen_000000_000019  # first city\n");
  TrainingDatasetOptions o;
  o.split_file = (tmp / "list.txt").string();
  auto ds = TrainingDataset::open(DatasetKind::Cityscapes, tmp.path().string(), o);
  ASSERT_EQ(ds->size(), 2u);
  EXPECT_EQ(ds->frame(0).name, "bonn_000001_000019");
  EXPECT_EQ(ds->frame(1).name, "aachen_000000_000019");
}

TEST(TrainingDataset, CityscapesErrors) {
  test::TempDir tmp;
  const std::string root = tmp.path().string();
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root + "/nowhere"); }),
              HasSubstr("missing dataset root '" + root + "/nowhere'"));
  make_cityscapes(tmp.path());
  TrainingDatasetOptions val;
  val.split = "val";
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, val); }),
              HasSubstr("missing split folder '" + root + "/leftImg8bit/val'"));
  fs::create_directories(tmp / "leftImg8bit/val/x");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, val); }),
              HasSubstr("missing split folder '" + root + "/gtFine/val'"));
  fs::create_directories(tmp / "gtFine/val/x");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, val); }),
              HasSubstr("no frames in '" + root + "/leftImg8bit/val'"));
  write_rgb(tmp / "leftImg8bit/val/x/x_000000_000019_leftImg8bit.png", 4, 3);
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, val); }),
              HasSubstr("has no label (expected '" + root + "/gtFine/val/x/x_000000_000019_gtFine_labelIds.png')"));
  write_gray(tmp / "gtFine/val/x/x_000000_000019_gtFine_labelIds.png", 3, 3, std::vector<uint16_t>(9, 7));
  auto ds = TrainingDataset::open(DatasetKind::Cityscapes, root, val);
  EXPECT_THAT(error_of([&] { ds->load(0); }), HasSubstr("x_000000_000019_gtFine_labelIds.png' is 3x3 but its image"));
  write_rgb(tmp / "gtFine/val/x/x_000000_000019_gtFine_labelIds.png", 4, 3);
  EXPECT_THAT(error_of([&] { ds->load(0); }), HasSubstr("has 3 channels (expected a single-channel id map)"));

  TrainingDatasetOptions o;
  o.split_file = (tmp / "split.txt").string();
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, o); }),
              HasSubstr("split file '" + o.split_file + "' does not exist"));
  write_text(tmp / "split.txt", "aachen_000000_000019\nbonn_000009_000019\n");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, o); }),
              HasSubstr("split file '" + o.split_file + "' line 2: unknown frame 'bonn_000009_000019'"));
  write_text(tmp / "split.txt", "aachen_000000_000019\naachen_000000_000019\n");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, o); }), HasSubstr("listed twice"));
  write_text(tmp / "split.txt", "# nothing\n");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Cityscapes, root, o); }),
              HasSubstr("(split file '" + o.split_file + "')"));
}

void make_railsem19(const fs::path& root, int frames) {
  for (int i = 0; i < frames; ++i) {
    const std::string id = "rs0000" + std::to_string(i);
    std::vector<uint8_t> rgb(8 * 4 * 3, static_cast<uint8_t>(40 * i));
    fs::create_directories(root / "jpgs/rs19_val");
    synth::write_jpeg_rgb8((root / "jpgs/rs19_val" / (id + ".jpg")).string(), 8, 4, rgb, 92);
    std::vector<uint16_t> ids(32);
    for (size_t p = 0; p < ids.size(); ++p) ids[p] = static_cast<uint16_t>(p < 19 ? p : 255);
    write_gray(root / "uint8/rs19_val" / (id + ".png"), 8, 4, ids);
  }
}

TEST(TrainingDataset, RailSem19ByHand) {
  test::TempDir tmp;
  make_railsem19(tmp.path(), 3);
  auto ds = TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string());
  ASSERT_EQ(ds->size(), 3u);
  EXPECT_EQ(ds->frame(1).name, "rs00001");
  EXPECT_EQ(ds->class_names(), railsem19_class_names());
  EXPECT_EQ(ds->class_names()[17], "rail-raised");
  const LabeledSample s = ds->load(2);
  EXPECT_EQ(s.image.width, 8);
  for (size_t p = 0; p < s.labels.size(); ++p) EXPECT_EQ(s.labels[p], p < 19 ? p : 255);

  // Names from rs19-config.json; then ids past its list are errors.
  write_text(tmp / "rs19-config.json", R"({"labels": [{"name": "a"}, {"name": "b"}, {"name": "c"}]})");
  ds = TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string());
  EXPECT_THAT(ds->class_names(), ElementsAre("a", "b", "c"));
  EXPECT_THAT(error_of([&] { ds->load(0); }),
              HasSubstr("rs00000.png' holds raw id 3 at x=3 y=0, which is neither a class (0..2)"));
  write_text(tmp / "rs19-config.json", R"({"labels": [{"colour": 1}]})");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string()); }),
              HasSubstr("rs19-config.json': label 0 has no \"name\" string"));
  write_text(tmp / "rs19-config.json", "{");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string()); }),
              HasSubstr("bad config '" + (tmp / "rs19-config.json").string() + "'"));
  fs::remove(tmp / "rs19-config.json");

  // A splits/ folder selects frames by split name.
  write_text(tmp / "splits/train.txt", "rs00002\nrs00000\n");
  ds = TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string());
  ASSERT_EQ(ds->size(), 2u);
  EXPECT_EQ(ds->frame(0).name, "rs00002");
  TrainingDatasetOptions val;
  val.split = "val";
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string(), val); }),
              HasSubstr("missing split file '" + (tmp / "splits/val.txt").string() + "'"));
  fs::remove(tmp / "uint8/rs19_val/rs00001.png");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string()); }),
              HasSubstr("rs00001.jpg' has no label"));
  fs::remove_all(tmp / "uint8");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string()); }),
              HasSubstr("missing label folder '" + (tmp / "uint8/rs19_val").string() + "'"));
}

TEST(TrainingDataset, RailSem19RejectsUnknownIds) {
  test::TempDir tmp;
  make_railsem19(tmp.path(), 1);
  write_gray(tmp / "uint8/rs19_val/rs00000.png", 8, 4, std::vector<uint16_t>(32, 19));
  auto ds = TrainingDataset::open(DatasetKind::RailSem19, tmp.path().string());
  EXPECT_THAT(error_of([&] { ds->load(0); }), HasSubstr("holds raw id 19 at x=0 y=0, which is neither a class (0..18)"));
}

void make_folder(const fs::path& root) {
  write_rgb(root / "images/b.png", 3, 2, 1);
  write_rgb(root / "images/a.png", 3, 2, 2);
  write_text(root / "images/notes.txt", "ignored");
  write_gray(root / "labels/a.png", 3, 2, {7, 8, 0, 255, 7, 8});
  write_gray(root / "labels/b.png", 3, 2, {8, 8, 8, 7, 7, 7});
}

TEST(TrainingDataset, FolderWithMapAndIgnore) {
  test::TempDir tmp;
  make_folder(tmp.path());
  write_text(tmp / "classes.json", R"({"classes": ["road", "walk"], "ignore": [0, 255], "map": {"7": 0, "8": 1}})");
  TrainingDatasetOptions o;
  o.classes_file = (tmp / "classes.json").string();
  auto ds = TrainingDataset::open(DatasetKind::Folder, tmp.path().string(), o);
  ASSERT_EQ(ds->size(), 2u);
  EXPECT_EQ(ds->frame(0).name, "a");
  EXPECT_THAT(ds->class_names(), ElementsAre("road", "walk"));
  EXPECT_THAT(ds->load(0).labels, ElementsAre(0, 1, 255, 255, 0, 1));
  EXPECT_THAT(ds->load(1).labels, ElementsAre(1, 1, 1, 0, 0, 0));
}

TEST(TrainingDataset, FolderIdentityAnd16Bit) {
  test::TempDir tmp;
  write_rgb(tmp / "images/x.png", 2, 2);
  write_gray(tmp / "labels/x.png", 2, 2, {0, 2, 1000, 1}, 16);
  write_text(tmp / "c.json", R"({"classes": ["a", "b", "c"], "ignore": [1000]})");
  TrainingDatasetOptions o;
  o.classes_file = (tmp / "c.json").string();
  auto ds = TrainingDataset::open(DatasetKind::Folder, tmp.path().string(), o);
  EXPECT_THAT(ds->load(0).labels, ElementsAre(0, 2, 255, 1));
  write_gray(tmp / "labels/x.png", 2, 2, {0, 3, 1, 1});
  EXPECT_THAT(error_of([&] { ds->load(0); }), HasSubstr("labels/x.png' holds raw id 3 at x=1 y=0"));
}

TEST(TrainingDataset, FolderErrors) {
  test::TempDir tmp;
  const std::string root = tmp.path().string();
  TrainingDatasetOptions o;
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Folder, root, o); }),
              HasSubstr("missing image folder '" + root + "/images'"));
  make_folder(tmp.path());
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Folder, root, o); }), HasSubstr("a classes file is required"));
  o.classes_file = (tmp / "c.json").string();
  const auto bad = [&](const std::string& json, const std::string& needle) {
    write_text(tmp / "c.json", json);
    EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Folder, root, o); }),
                AllOf(HasSubstr(o.classes_file), HasSubstr(needle)))
        << json;
  };
  bad("[1, 2", "bad classes file");
  bad("[]", "is not a JSON object");
  bad(R"({"names": ["a"]})", "unknown key 'names'");
  bad(R"({"classes": []})", "needs a non-empty \"classes\" array");
  bad(R"({"classes": ["a", 3]})", "class 1 is not a string");
  bad(R"({"classes": ["a"], "ignore": 255})", "\"ignore\" is not an array");
  bad(R"({"classes": ["a"], "ignore": [70000]})", "ignore value 70000 is outside 0..65535");
  bad(R"({"classes": ["a", "b"], "ignore": [1]})", "ignore value 1 is also class 1 ('b')");
  bad(R"({"classes": ["a"], "map": [1]})", "\"map\" is not an object");
  bad(R"({"classes": ["a"], "map": {"x7": 0}})", "map key 'x7' is not a raw value");
  bad(R"({"classes": ["a"], "map": {"7": 4}})", "map[\"7\"] = 4 is neither a class (0..0) nor 255");
  bad(R"({"classes": ["a"], "map": {"7": "road"}})", "map[\"7\"] is not an integer");
  bad(R"({"classes": ["a"], "map": {"255": 0}})", "raw value 255 is both mapped and ignored");
  bad(R"({"classes": ["a"], "map": {"7": 0, "07": 0}})", "raw value 7 is mapped twice");
  EXPECT_THAT(error_of([&] {
                TrainingDatasetOptions missing;
                missing.classes_file = root + "/none.json";
                TrainingDataset::open(DatasetKind::Folder, root, missing);
              }),
              HasSubstr("classes file '" + root + "/none.json' does not exist"));
  write_text(tmp / "c.json", R"({"classes": ["a", "b"], "map": {"7": 0}})");
  auto ds = TrainingDataset::open(DatasetKind::Folder, root, o);
  EXPECT_THAT(error_of([&] { ds->load(0); }), HasSubstr("holds raw id 8 at x=1 y=0, which is neither a class (0..1)"));
  fs::remove(tmp / "labels/b.png");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Folder, root, o); }),
              HasSubstr("image '" + root + "/images/b.png' has no label (expected '" + root + "/labels/b.png')"));
  fs::remove(tmp / "images/a.png");
  fs::remove(tmp / "images/b.png");
  EXPECT_THAT(error_of([&] { TrainingDataset::open(DatasetKind::Folder, root, o); }),
              HasSubstr("no frames in '" + root + "/images'"));
}

TEST(TrainingDataset, ReadsSynthCity) {
  test::TempDir tmp;
  SynthOptions o;
  o.kind = SynthKind::City;
  o.out = tmp.path().string();
  o.frames = 2, o.val_frames = 1, o.width = 96, o.height = 48, o.seed = 3;
  write_synthetic_world(o);
  auto train = TrainingDataset::open(DatasetKind::Cityscapes, o.out);
  TrainingDatasetOptions val;
  val.split = "val";
  auto v = TrainingDataset::open(DatasetKind::Cityscapes, o.out, val);
  ASSERT_EQ(train->size(), 2u);
  ASSERT_EQ(v->size(), 1u);
  EXPECT_EQ(train->frame(1).name, "synth_000001_000019");
  std::set<int> seen;
  for (size_t i = 0; i < train->size(); ++i) {
    const LabeledSample s = train->load(i);
    EXPECT_EQ(s.image.width, 96);
    EXPECT_EQ(s.image.height, 48);
    for (uint8_t l : s.labels) {
      ASSERT_TRUE(l < 19 || l == 255) << int(l);
      seen.insert(l);
    }
  }
  for (int c : {0, 10, 255}) EXPECT_TRUE(seen.count(c)) << "train id " << c;  // road, sky, ego vehicle
}

TEST(TrainingDataset, ReadsSynthRail) {
  test::TempDir tmp;
  SynthOptions o;
  o.kind = SynthKind::Rail;
  o.out = tmp.path().string();
  o.frames = 2, o.val_frames = 1, o.width = 96, o.height = 54, o.seed = 4;
  write_synthetic_world(o);
  auto train = TrainingDataset::open(DatasetKind::RailSem19, o.out);
  TrainingDatasetOptions val;
  val.split = "val";
  auto v = TrainingDataset::open(DatasetKind::RailSem19, o.out, val);
  ASSERT_EQ(train->size(), 2u);
  ASSERT_EQ(v->size(), 1u);
  EXPECT_EQ(v->frame(0).name, "rs00002");
  EXPECT_EQ(train->class_names(), railsem19_class_names());
  std::set<int> seen;
  for (size_t i = 0; i < train->size(); ++i) {
    const LabeledSample s = train->load(i);
    EXPECT_EQ(s.image.width, 96);
    for (uint8_t l : s.labels) seen.insert(l);
  }
  for (int c : {10, 12, 15, 17}) EXPECT_TRUE(seen.count(c)) << "id " << c;  // sky, rail-track, trackbed, rails
  for (int c : seen) EXPECT_TRUE(c < 19 || c == 255) << c;
  // Without splits/ every frame trains: a validation split of them is refused, not the same frames again.
  fs::remove_all(fs::path(o.out) / "splits");
  EXPECT_EQ(TrainingDataset::open(DatasetKind::RailSem19, o.out)->size(), 3u);
  test::expect_error([&] { TrainingDataset::open(DatasetKind::RailSem19, o.out, val); }, "no splits/ folder");
}

TEST(TrainingDataset, FolderSplitsAreFoldersAndAFlatFolderHasNoValidationSplit) {
  test::TempDir tmp;
  make_folder(tmp.path());
  write_text(tmp / "classes.json", R"({"classes": ["road", "walk"], "ignore": [0, 255], "map": {"7": 0, "8": 1}})");
  TrainingDatasetOptions o;
  o.classes_file = (tmp / "classes.json").string();
  EXPECT_GT(TrainingDataset::open(DatasetKind::Folder, tmp.path().string(), o)->size(), 0u);
  o.split = "val";
  test::expect_error([&] { TrainingDataset::open(DatasetKind::Folder, tmp.path().string(), o); }, "no split 'val'");
}

}  // namespace
}  // namespace pixood
