// fit_model end to end on a tiny synthetic world (3 coloured, textured classes; a random 2-block backbone of width
// 64): the model loads in the Detector and finds an unknown blob, the cache resumes, the bytes are deterministic,
// bad input is refused with messages that name the problem.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "fit/fit_model.h"
#include "io/safetensors.h"
#include "model/pixood_file.h"
#include "model/random_weights.h"
#include "pixood/detector.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

constexpr int kW = 128, kH = 96;
const std::vector<std::string> kClasses = {"road", "grass", "sky"};
constexpr float kColours[3][3] = {{0.45f, 0.45f, 0.45f}, {0.2f, 0.6f, 0.2f}, {0.4f, 0.6f, 0.95f}};

class MemoryDataset : public TrainingDataset {
 public:
  MemoryDataset(std::vector<std::string> classes, std::vector<LabeledSample> samples, const std::string& prefix)
      : classes_(std::move(classes)), samples_(std::move(samples)) {
    for (size_t i = 0; i < samples_.size(); ++i) frames_.push_back({prefix + std::to_string(i), "", ""});
  }
  const std::vector<std::string>& class_names() const override { return classes_; }
  LabeledSample load(size_t i) const override {
    ++loads;
    return samples_.at(i);
  }
  std::vector<uint8_t> load_labels(size_t i, int* width, int* height) const override {
    if (width) *width = samples_.at(i).image.width;
    if (height) *height = samples_.at(i).image.height;
    return samples_.at(i).labels;
  }
  mutable int loads = 0;

 private:
  std::vector<std::string> classes_;
  std::vector<LabeledSample> samples_;
};

void paint(LabeledSample& s, int x0, int y0, int x1, int y1, const float* rgb, uint8_t label, Rng& rng) {
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) {
      const size_t i = static_cast<size_t>(y * kW + x);
      const float texture = 0.08f * static_cast<float>(((x / 2 + y / 2) % 2) * 2 - 1);
      for (int c = 0; c < 3; ++c) {
        const float v = rgb[c] + texture + 0.04f * static_cast<float>(rng.normal());
        s.image.planes[static_cast<size_t>(c) * kW * kH + i] = std::clamp(v, 0.0f, 1.0f);
      }
      s.labels[i] = label;
    }
  }
}

// Three vertical bands (one per class, random order, widths multiples of 16 px), a 1-px ignored seam between them.
LabeledSample scene(uint64_t seed, int classes_present = 3) {
  Rng rng(seed);
  LabeledSample s;
  s.image.width = kW;
  s.image.height = kH;
  s.image.planes.assign(3 * kW * kH, 0.0f);
  s.labels.assign(kW * kH, 255);
  std::vector<int> order = {0, 1, 2};
  for (int i = 2; i > 0; --i) std::swap(order[static_cast<size_t>(i)], order[rng.next() % static_cast<uint64_t>(i + 1)]);
  const int a = 32 + 16 * static_cast<int>(rng.next() % 2), b = a + 32 + 16 * static_cast<int>(rng.next() % 2);
  const int edges[4] = {0, a, b, kW};
  for (int k = 0; k < 3; ++k) {
    const int c = order[static_cast<size_t>(k)] % classes_present;
    paint(s, edges[k], 0, edges[k + 1], kH, kColours[c], static_cast<uint8_t>(c), rng);
  }
  for (int k = 1; k < 3; ++k)
    for (int y = 0; y < kH; ++y) s.labels[static_cast<size_t>(y * kW + edges[k])] = 255;
  return s;
}

MemoryDataset world(size_t frames, uint64_t seed, const std::string& prefix, int classes_present = 3) {
  std::vector<LabeledSample> v;
  for (size_t i = 0; i < frames; ++i) v.push_back(scene(seed + i, classes_present));
  return MemoryDataset(kClasses, std::move(v), prefix);
}

class FitModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ArchConfig a = find_arch("dinov2_vits14");
    a.embed_dim = 64;
    a.heads = 1;
    a.depth = 2;
    a.ffn_hidden = 128;
    backbone_ = (tmp_ / "backbone.safetensors").string();
    write_random_checkpoint(backbone_, a, CheckpointLayout::Original, 11);  // records the head count
  }

  FitOptions options(const std::string& name) const {
    FitOptions o;
    o.backbone = backbone_;
    o.out = (tmp_ / name).string();
    o.cache_dir = (tmp_ / "cache").string();
    o.label = 112;  // 128x96 -> 112x84 (8x6 patches)
    o.eval_classes = "all";
    o.decoder.epochs = 4;
    o.decoder.batch = 2;
    o.decoder.lr = 1e-3;
    o.prototypes.prototypes = 8;
    o.prototypes.epochs = 8;
    o.np_grid = 300;
    o.threads = 2;
    o.seed = 5;
    return o;
  }

  test::TempDir tmp_;
  std::string backbone_;
};

// Area under the ROC curve of `score` for the pixels where `positive` is set (ties count half).
double auroc(const std::vector<float>& score, const std::vector<uint8_t>& positive) {
  std::vector<size_t> idx(score.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return score[a] < score[b]; });
  double rank_sum = 0, pos = 0;
  for (size_t i = 0; i < idx.size();) {
    size_t j = i;
    while (j < idx.size() && score[idx[j]] == score[idx[i]]) ++j;
    const double mid = (static_cast<double>(i) + static_cast<double>(j) + 1) / 2;  // 1-based average rank
    for (size_t k = i; k < j; ++k)
      if (positive[idx[k]]) {
        rank_sum += mid;
        pos += 1;
      }
    i = j;
  }
  const double neg = static_cast<double>(score.size()) - pos;
  return (rank_sum - pos * (pos + 1) / 2) / (pos * neg);
}

TEST_F(FitModelTest, FitsATinyWorldWhoseModelFindsAnUnknownBlob) {
  const MemoryDataset train = world(6, 100, "train"), val = world(2, 200, "val");
  const FitSummary s = fit_model(train, &val, options("m.pixood"));
  ASSERT_TRUE(fs::exists(s.model_path));
  ASSERT_TRUE(fs::exists(s.report_json));
  ASSERT_TRUE(fs::exists(s.report_md));
  const nlohmann::json& r = s.report;
  ASSERT_EQ(r["classes"].size(), 3u);
  for (const auto& c : r["classes"]) {
    EXPECT_GT(c["train_patches"].get<int>(), 20) << c;
    EXPECT_GE(c["valid_prototypes"].get<int>(), 1);
    EXPECT_LE(c["valid_prototypes"].get<int>(), 8);
  }
  EXPECT_EQ(r["evaluation_split"], "val");
  EXPECT_GT(r["decoder"]["miou"].get<double>(), 0.5);
  EXPECT_GT(r["neyman_pearson"]["mean_accuracy"].get<double>(), 0.5);
  EXPECT_EQ(r["decoder"]["epoch_loss"].size(), 4u);
  EXPECT_LT(r["decoder"]["epoch_loss"][3].get<double>(), r["decoder"]["epoch_loss"][0].get<double>());
  EXPECT_EQ(r["cache"]["train"]["computed"], 6);
  EXPECT_THAT(r["threshold"]["source"].get<std::string>(), HasSubstr("validation pixels"));
  std::ifstream md(s.report_md);
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("mIoU"));
  EXPECT_THAT(text, HasSubstr("| 2 | sky |"));

  const PixoodFile m = read_model(s.model_path);
  EXPECT_EQ(m.backbone.path, "backbone.safetensors");
  EXPECT_EQ(m.classes, kClasses);
  EXPECT_EQ(m.label, 112);
  EXPECT_EQ(m.table_max_error, 1e-5);
  EXPECT_GT(m.threshold, 0.0f);
  EXPECT_LT(m.threshold, 1.0f);

  DetectorOptions dopt;
  dopt.classes = ClassSelection::all();
  Detector det = Detector::open(s.model_path, dopt);
  EXPECT_EQ(det.info().classes, kClasses);
  // An unseen magenta blob on a known scene.
  LabeledSample probe = scene(999);
  Rng rng(1);
  const float magenta[3] = {0.95f, 0.1f, 0.8f};
  paint(probe, 56, 28, 84, 56, magenta, 254, rng);
  std::vector<uint8_t> blob(probe.labels.size());
  for (size_t i = 0; i < blob.size(); ++i) blob[i] = probe.labels[i] == 254;
  const Detection d = det.detect(probe.image);
  ASSERT_EQ(d.anomaly.size(), blob.size());
  const double area = auroc(d.anomaly, blob);
  EXPECT_GT(area, 0.8) << "the anomaly map does not single out the blob";
}

TEST_F(FitModelTest, ResumesFromTheCacheAndIsDeterministic) {
  const MemoryDataset train = world(5, 300, "t"), val = world(1, 400, "v");
  const FitSummary a = fit_model(train, &val, options("a.pixood"));
  EXPECT_EQ(train.loads, 5);
  // An interrupted run: one entry never written, a temporary file left behind.
  const fs::path folder = fs::path(a.report["cache"]["folder"].get<std::string>()) / "train";
  ASSERT_TRUE(fs::remove(folder / "f000003.safetensors"));
  std::ofstream(folder / "f000004.safetensors.tmp.abc123") << "partial";
  const FitSummary b = fit_model(train, &val, options("b.pixood"));
  EXPECT_EQ(train.loads, 6);  // only the missing frame was decoded again
  EXPECT_EQ(b.report["cache"]["train"]["reused"], 4);
  EXPECT_EQ(b.report["cache"]["train"]["computed"], 1);
  EXPECT_EQ(b.report["cache"]["val"]["reused"], 1);
  EXPECT_EQ(test::read_file(a.model_path), test::read_file(b.model_path));

  // A fresh cache gives the same bytes; another seed does not.
  FitOptions o = options("c.pixood");
  o.cache_dir = (tmp_ / "cache2").string();
  const FitSummary c = fit_model(train, &val, o);
  EXPECT_EQ(c.report["cache"]["train"]["computed"], 5);
  EXPECT_EQ(test::read_file(a.model_path), test::read_file(c.model_path));
  o = options("d.pixood");
  o.seed = 6;
  const FitSummary d = fit_model(train, &val, o);
  EXPECT_NE(test::read_file(a.model_path), test::read_file(d.model_path));
}

TEST_F(FitModelTest, EmbeddedBackboneAndNoValidationSplit) {
  const MemoryDataset train = world(4, 500, "e");
  FitOptions o = options("emb.pixood");
  o.embed_backbone = true;
  o.prototypes.type = KnnType::SoftKMeans;
  const FitSummary s = fit_model(train, nullptr, o);
  const PixoodFile m = read_model(s.model_path);
  EXPECT_TRUE(m.backbone.path.empty());
  EXPECT_FALSE(m.backbone.embedded.empty());
  EXPECT_EQ(m.threshold, 0.5f);
  EXPECT_EQ(s.report["evaluation_split"], "train");
  EXPECT_EQ(s.report["prototypes"]["type"], "softkmeans");
  EXPECT_THAT(s.report["threshold"]["source"].get<std::string>(), HasSubstr("no validation split"));
  Detector det = Detector::open(s.model_path);
  EXPECT_EQ(det.detect(scene(7).image).anomaly.size(), static_cast<size_t>(kW * kH));
}

TEST_F(FitModelTest, DropsClassesWithoutPatchesOnRequest) {
  const MemoryDataset two = world(3, 600, "two", 2);
  FitOptions o = options("drop.pixood");
  o.drop_empty_classes = true;
  o.eval_classes = "sky,grass";
  const FitSummary s = fit_model(two, nullptr, o);
  const PixoodFile m = read_model(s.model_path);
  EXPECT_EQ(m.classes, (std::vector<std::string>{"road", "grass"}));
  EXPECT_EQ(m.eval_classes, (std::vector<int>{1}));  // sky left the model
  EXPECT_EQ(m.prototypes.size(), 2u);
  EXPECT_EQ(s.report["dropped_classes"], nlohmann::json::array({"sky"}));
  EXPECT_EQ(s.report["classes"].size(), 2u);
}

void expect_fit_error(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    FAIL() << "expected an error containing: " << needle;
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(needle));
  }
}

TEST(FitDefaults, EvalClassesFollowTheDataset) {
  // RailSem19: the track (tram-track, rail-track, trackbed, rail-raised, rail-embedded), not road + sidewalk.
  std::string warning;
  EXPECT_EQ(default_eval_classes(railsem19_class_names(), &warning), (std::vector<int>{3, 12, 15, 17, 18}));
  EXPECT_TRUE(warning.empty());
  EXPECT_EQ(default_eval_classes(cityscapes_class_names(), &warning), (std::vector<int>{0, 1}));
  EXPECT_TRUE(warning.empty());
  EXPECT_EQ(default_eval_classes({"grass", "soil", "water"}, &warning), (std::vector<int>{0, 1}));
  EXPECT_THAT(warning, ::testing::HasSubstr("--eval-classes"));
}

TEST_F(FitModelTest, RefusesBadInput) {
  const MemoryDataset empty(kClasses, {}, "x");
  expect_fit_error([&] { fit_model(empty, nullptr, options("e.pixood")); }, "training dataset is empty");

  // Only two classes ever appear: the third has no patch.
  const MemoryDataset two = world(3, 600, "two", 2);
  expect_fit_error([&] { fit_model(two, nullptr, options("e.pixood")); }, "class 2 'sky' has no training patches");

  std::vector<LabeledSample> bad = {scene(1)};
  bad[0].labels.resize(bad[0].labels.size() - kW);
  const MemoryDataset sizes(kClasses, bad, "odd");
  expect_fit_error([&] { fit_model(sizes, nullptr, options("e.pixood")); },
                   "frame 'odd0': the label map has 12160 pixels, the 128x96 image 12288");

  const MemoryDataset ok = world(2, 700, "ok");
  std::ofstream(tmp_ / "plainfile") << "x";
  FitOptions o = options("e.pixood");
  o.out = (tmp_ / "plainfile" / "m.pixood").string();
  expect_fit_error([&] { fit_model(ok, nullptr, o); }, "cannot write the model");
  o = options("e.pixood");
  o.cache_dir = (tmp_ / "plainfile" / "cache").string();
  expect_fit_error([&] { fit_model(ok, nullptr, o); }, "cannot create the feature cache folder");
  o = options("e.pixood");
  o.eval_classes = "road,lava";
  expect_fit_error([&] { fit_model(ok, nullptr, o); }, "option eval_classes");
  o = options("e.pixood");
  o.taps = {0, 5};
  expect_fit_error([&] { fit_model(ok, nullptr, o); }, "option taps: block 5 is out of range");
  const MemoryDataset other({"a", "b", "c"}, {scene(2)}, "o");
  expect_fit_error([&] { fit_model(ok, &other, options("e.pixood")); }, "validation dataset's classes differ");
}

}  // namespace
}  // namespace pixood
