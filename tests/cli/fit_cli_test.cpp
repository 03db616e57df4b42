// `pixood fit` from the command line on a tiny image/label folder dataset: a fit whose model `pixood detect` runs,
// the cache reused by a rerun, --help, and bad input refused with exit code 1 and a message naming the problem.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "io/npy.h"
#include "io/safetensors.h"
#include "model/random_weights.h"
#include "pixood/detector.h"
#include "pixood/image.h"
#include "support/test_support.h"
#include "support/varied.h"

namespace pixood {
namespace {

using test::expect_error;

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

constexpr int kW = 128, kH = 96;

test::CliResult fit(const std::vector<std::string>& extra) {
  std::vector<std::string> args = {"fit"};
  args.insert(args.end(), extra.begin(), extra.end());
  return test::run_cli(args);
}


// images/<name>.png and labels/<name>.png: three vertical bands (grey road, green grass, blue sky) in a per-frame
// order, textured and noisy.
void write_frame(const fs::path& root, const std::string& name, uint64_t seed, int label_h = kH) {
  Rng rng(seed);
  const uint8_t colours[3][3] = {{115, 115, 115}, {51, 153, 51}, {102, 153, 242}};
  std::vector<int> order = {0, 1, 2};
  std::rotate(order.begin(), order.begin() + static_cast<int64_t>(seed % 3), order.end());
  std::vector<uint8_t> rgb(static_cast<size_t>(kW * kH * 3));
  RawImage label;
  label.width = kW;
  label.height = label_h;
  label.channels = 1;
  label.samples.assign(static_cast<size_t>(kW * label_h), 255);
  for (int y = 0; y < kH; ++y) {
    for (int x = 0; x < kW; ++x) {
      const int c = order[static_cast<size_t>(std::min(x / 48, 2))];
      const int texture = ((x / 2 + y / 2) % 2) * 40 - 20;
      for (int ch = 0; ch < 3; ++ch) {
        const double v = colours[c][ch] + texture + 10 * rng.normal();
        rgb[static_cast<size_t>((y * kW + x) * 3 + ch)] = static_cast<uint8_t>(std::clamp(v, 0.0, 255.0));
      }
      if (y < label_h) label.samples[static_cast<size_t>(y * kW + x)] = static_cast<uint16_t>(c);
    }
  }
  write_png_rgb8((root / "images" / (name + ".png")).string(), kW, kH, rgb);
  write_png((root / "labels" / (name + ".png")).string(), label);
}

class FitCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ArchConfig a = find_arch("dinov2_vits14");
    a.embed_dim = 64;
    a.heads = 1;
    a.depth = 2;
    a.ffn_hidden = 128;
    backbone_ = (tmp_ / "backbone.safetensors").string();
    write_random_checkpoint(backbone_, a, CheckpointLayout::Original, 4);  // records the head count
    root_ = tmp_ / "data";
    fs::create_directories(root_ / "images");
    fs::create_directories(root_ / "labels");
    std::ofstream train(root_ / "train.txt"), val(root_ / "val.txt");
    for (int i = 0; i < 8; ++i) {
      const std::string name = std::string("f").append(std::to_string(i));
      write_frame(root_, name, static_cast<uint64_t>(i));
      (i < 6 ? train : val) << name << "\n";
    }
    classes(R"({"classes": ["road", "grass", "sky"]})");
  }
  void classes(const std::string& json) { std::ofstream(tmp_ / "classes.json") << json; }

  std::vector<std::string> args(const std::string& out) const {
    return {"--backbone", backbone_, "--dataset", "folder", "--root", root_.string(), "--classes-file",
            (tmp_ / "classes.json").string(), "--split-file", (root_ / "train.txt").string(), "--size", "112",
            "--epochs", "3", "--batch", "2", "--lr", "1e-3", "--prototypes", "8", "--knn-epochs", "4",
            "--np-grid", "300", "--threads", "2", "--eval-classes", "all", "--out", (tmp_ / out).string()};
  }

  void expect_the_model_segments_and_scores(const fs::path& model, const fs::path& cli_map);

  test::TempDir tmp_;
  std::string backbone_;
  fs::path root_;
};

// The fitted model's maps on the validation frame f6 (never trained on): the class map is the label's bands on
// most pixels, the anomaly map varies and is the CLI's, and a foreign square pasted into the frame scores higher
// than the bands around it.
void FitCliTest::expect_the_model_segments_and_scores(const fs::path& model, const fs::path& cli_map) {
  const RawImage raw = read_image((root_ / "images" / "f6.png").string());
  const RawImage label = read_image((root_ / "labels" / "f6.png").string());
  Image img;
  img.width = raw.width;
  img.height = raw.height;
  img.planes.resize(static_cast<size_t>(3 * kW * kH));
  for (int c = 0; c < 3; ++c)
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x)
        img.planes[static_cast<size_t>((c * kH + y) * kW + x)] = static_cast<float>(raw.at(y, x, c)) / 255.0f;
  DetectorOptions o;
  o.class_map = true;
  o.classes = ClassSelection::all();
  Detector det = Detector::open(model.string(), o);
  const Detection d = det.detect(img);
  ASSERT_TRUE(test::varied(d.anomaly, {0.05, 50, 0.5}));
  ASSERT_TRUE(test::varied_labels(d.class_map, 3, 0.2));
  size_t right = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) right += d.class_map[static_cast<size_t>(y * kW + x)] == label.at(y, x, 0) ? 1 : 0;
  const double accuracy = static_cast<double>(right) / (kW * kH);
  EXPECT_GE(accuracy, 0.85);  // 0.958 when written
  EXPECT_EQ(read_npy(cli_map.string()).to_f32_vector(), d.anomaly);
  Image pasted = img;
  for (int y = 30; y < 62; ++y)
    for (int x = 20; x < 52; ++x)
      for (int c = 0; c < 3; ++c)
        pasted.planes[static_cast<size_t>((c * kH + y) * kW + x)] = c == 1 ? 0.1f : 0.9f;
  const Detection a = det.detect(pasted);
  double inside = 0, outside = 0;
  size_t n_in = 0, n_out = 0;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const float v = a.anomaly[static_cast<size_t>(y * kW + x)];
      const bool in = y >= 34 && y < 58 && x >= 24 && x < 48;  // the square less a margin
      const bool far = y < 24 || y >= 68 || x < 12 || x >= 60;
      if (in) inside += v, ++n_in;
      if (far) outside += v, ++n_out;
    }
  EXPECT_GT(inside / static_cast<double>(n_in), outside / static_cast<double>(n_out) + 0.1);  // 0.96 vs 0.71
}

TEST_F(FitCliTest, FitsAFolderDatasetWhoseModelDetects) {
  std::vector<std::string> a = args("m.pixood");
  a.push_back("--val-split-file");
  a.push_back((root_ / "val.txt").string());
  const auto r = fit(a);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("training frames: 6 (3 classes), validation frames: 2"));
  EXPECT_THAT(r.out, HasSubstr("decoder mIoU (val)"));
  EXPECT_THAT(r.out, HasSubstr("features: 6 frame(s) extracted, 0 reused"));
  EXPECT_TRUE(fs::exists(tmp_ / "m.report.json"));
  EXPECT_TRUE(fs::exists(tmp_ / "m.report.md"));
  EXPECT_TRUE(fs::exists(tmp_ / "m.pixood.cache"));

  const auto d = test::run_cli({"detect", "--model", (tmp_ / "m.pixood").string(), "--input",
                                (root_ / "images" / "f6.png").string(), "--output", (tmp_ / "det").string()});
  ASSERT_EQ(d.exit_code, 0) << d.out;
  expect_the_model_segments_and_scores(tmp_ / "m.pixood", tmp_ / "det" / "f6.anomaly.npy");

  // A rerun into another model reuses every cached frame and writes the same bytes.
  std::vector<std::string> b = args("again.pixood");
  b.push_back("--val-split-file");
  b.push_back((root_ / "val.txt").string());
  b.push_back("--cache");
  b.push_back((tmp_ / "m.pixood.cache").string());
  const auto again = fit(b);
  ASSERT_EQ(again.exit_code, 0) << again.out;
  EXPECT_THAT(again.out, HasSubstr("features: 0 frame(s) extracted, 6 reused"));
  EXPECT_EQ(test::read_file(tmp_ / "m.pixood"), test::read_file(tmp_ / "again.pixood"));
}

TEST_F(FitCliTest, ValidationIsNeverOnTheTrainingFrames) {
  std::vector<std::string> a = args("m.pixood");
  a.erase(a.begin() + 8, a.begin() + 10);  // no --split-file: every frame of the flat folder trains
  std::vector<std::string> b = a;
  b.insert(b.end(), {"--val-split", "val"});
  expect_error(fit(b), "a flat");
  b = a;
  b.insert(b.end(), {"--val-split-file", (root_ / "val.txt").string()});
  expect_error(fit(b), "shares 2 of its 2 frame(s) with the training split");
  // Split folders: images/<split>/ + labels/<split>/.
  const fs::path split = tmp_ / "split";
  for (const char* d : {"images/train", "images/val", "labels/train", "labels/val"}) fs::create_directories(split / d);
  for (int i = 0; i < 8; ++i) {
    const std::string name = std::string("f").append(std::to_string(i));
    const char* to = i < 6 ? "train" : "val";
    fs::copy_file(root_ / "images" / (name + ".png"), split / "images" / to / (name + ".png"));
    fs::copy_file(root_ / "labels" / (name + ".png"), split / "labels" / to / (name + ".png"));
  }
  a[5] = split.string();
  a.insert(a.end(), {"--val-split", "val"});
  const auto r = fit(a);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("training frames: 6 (3 classes), validation frames: 2"));
  EXPECT_THAT(r.out, HasSubstr("decoder mIoU (val)"));
}

TEST_F(FitCliTest, WarnsWhenTheDefaultEvalClassesCannotBeRight) {
  std::vector<std::string> a = args("m.pixood");
  const auto it = std::find(a.begin(), a.end(), "--eval-classes");
  a.erase(it, it + 2);  // the default, for class names that are neither Cityscapes' nor RailSem19's
  const auto r = fit(a);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("warning: no default evaluation classes"));
  std::ifstream report(tmp_ / "m.report.md");
  const std::string md((std::istreambuf_iterator<char>(report)), std::istreambuf_iterator<char>());
  EXPECT_THAT(md, HasSubstr("## Warnings"));
}

TEST_F(FitCliTest, HelpListsTheOptions) {
  const auto r = fit({"--help"});
  EXPECT_EQ(r.exit_code, 0) << r.out;
  for (const char* o : {"--backbone", "--dataset", "--root", "--out", "--size", "--taps", "--split", "--split-file",
                        "--val-split", "--val-split-file", "--classes-file", "--epochs", "--batch", "--lr",
                        "--prototypes", "--knn-type", "--eval-classes", "--cache", "--seed", "--threads",
                        "--embed-backbone", "--drop-empty-classes"})
    EXPECT_THAT(r.out, HasSubstr(o));
}

TEST_F(FitCliTest, NamesAClassWithoutPatchesAndDropsItOnRequest) {
  classes(R"({"classes": ["road", "grass", "sky", "lava"]})");
  expect_error(fit(args("m.pixood")), "class 3 'lava' has no training patches");
  std::vector<std::string> a = args("m.pixood");
  a.push_back("--drop-empty-classes");
  const auto r = fit(a);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("dropped 1 class(es) without training patches (fewer than 3): lava"));
}

// A class with too few patches for its N-P covariance is found before any training, not at the N-P step.
TEST_F(FitCliTest, ChecksTheMinimumPatchesPerClassBeforeTraining) {
  std::vector<std::string> a = args("m.pixood");
  a.insert(a.end(), {"--min-class-patches", "100000000"});
  const auto r = fit(a);
  expect_error(r, "class 0 'road' has only");
  EXPECT_THAT(r.out, HasSubstr("each class needs at least 100000000 (--min-class-patches)"));
  EXPECT_THAT(r.out, Not(HasSubstr("decoder")));
  a.push_back("--drop-empty-classes");
  expect_error(fit(a), "no class has 100000000 or more training patches");
  std::vector<std::string> two = args("m.pixood");
  two.insert(two.end(), {"--min-class-patches", "2"});
  EXPECT_EQ(fit(two).exit_code, 2);  // below the least that can work
}

TEST_F(FitCliTest, RefusesBadInput) {
  // Options.
  const auto missing = fit({"--dataset", "folder", "--root", root_.string(), "--out", (tmp_ / "m.pixood").string()});
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_THAT(missing.out, HasSubstr("--backbone"));
  std::vector<std::string> a = args("m.pixood");
  a[3] = "coco";
  const auto kind = fit(a);
  EXPECT_NE(kind.exit_code, 0);
  EXPECT_THAT(kind.out, HasSubstr("--dataset"));
  a = args("m.pixood");
  a.push_back("--knn-type");
  a.push_back("kmeans");
  EXPECT_NE(fit(a).exit_code, 0);

  // An unwritable output folder (its parent is a file), an unwritable cache.
  std::ofstream(tmp_ / "plain") << "x";
  a = args("m.pixood");
  a.back() = (tmp_ / "plain" / "m.pixood").string();
  expect_error(fit(a), "' is not a folder");  // checked before any work
  a = args("m.pixood");
  a.push_back("--cache");
  a.push_back((tmp_ / "plain" / "cache").string());
  expect_error(fit(a), "--cache '");

  // A label of another size than its image (the reader's check).
  write_frame(root_, "f2", 2, kH - 6);
  const auto sizes = fit(args("m.pixood"));
  expect_error(sizes, (root_ / "labels" / "f2.png").string());
  EXPECT_THAT(sizes.out, HasSubstr("is 128x90 but its image"));

  // An empty dataset.
  const fs::path empty = tmp_ / "empty";
  fs::create_directories(empty / "images");
  fs::create_directories(empty / "labels");
  a = args("m.pixood");
  a[5] = empty.string();
  a.erase(a.begin() + 8, a.begin() + 10);  // no split file
  expect_error(fit(a), "no frames");
}

}  // namespace
}  // namespace pixood
