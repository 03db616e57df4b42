// The dataset registry and the typed eval options: a dataset added in one file (here, in this test) is listed,
// refused options name it, and run_eval evaluates it; list options parse through pixood::split_list with errors
// naming the option and the allowed values.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "core/check.h"
#include "core/tensor.h"
#include "eval/dataset_protocol.h"
#include "eval/datasets_internal.h"
#include "eval/run_eval.h"
#include "io/npy.h"
#include "pixood/numbers.h"
#include "support/test_support.h"

namespace pixood::eval {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using test::expect_error;

// A dataset as docs/eval.md "Adding a dataset" describes one: images/<fid>.png + gt/<fid>.png, labels 0 / 1 / void.
class PairsDataset final : public DatasetProtocol {
 public:
  std::string_view name() const override { return "test_pairs"; }
  std::vector<std::string> protocols() const override { return {"labels"}; }
  Track default_track() const override { return Track::Anomaly; }
  DatasetListing list(const std::string& root, const EvalDatasetOptions& o) const override {
    PIXOOD_CHECK(o.subset.empty(), "test_pairs: no subsets");
    require_dir(fs::path(root) / "images", "test_pairs (images/ + gt/)");
    DatasetListing l;
    l.subset = "all";
    l.layout = "images/<fid>.png + gt/<fid>.png";
    for (const fs::path& rel : list_files(fs::path(root) / "images", {".png"}, false)) {
      const std::string fid = rel.stem().string();
      l.frames.push_back({fid, fid, (fs::path(root) / "images" / rel).string(), (fs::path(root) / "gt" / rel).string()});
    }
    return l;
  }
  std::string describe_protocol(std::string_view, const EvalDataset&) const override { return "0 / 1, else void"; }
};

void gray_png(const fs::path& path, int w, int h, const std::vector<uint16_t>& v) {
  fs::create_directories(path.parent_path());
  RawImage r;
  r.width = w, r.height = h, r.channels = 1;
  r.samples = v;
  write_png(path.string(), r);
}

TEST(EvalRegistry, DatasetAddedInOneFileIsEvaluated) {
  static const bool registered = [] {
    register_dataset(std::make_unique<PairsDataset>());
    return true;
  }();
  ASSERT_TRUE(registered);
  const std::vector<std::string> names = dataset_names();
  EXPECT_EQ(std::vector<std::string>(names.begin(), names.begin() + 6),
            (std::vector<std::string>{"laf", "fs_laf", "ra21", "ro21", "osdar_ar", "folder"}));
  EXPECT_EQ(names.back(), "test_pairs");
  expect_error([] { register_dataset(std::make_unique<PairsDataset>()); }, "'test_pairs' is registered already");
  expect_error([] { find_dataset("kitti"); }, "unknown dataset 'kitti' (one of laf, fs_laf, ra21, ro21, osdar_ar, "
                                              "folder, test_pairs)");

  test::TempDir tmp;
  const fs::path root = tmp / "pairs";
  gray_png(root / "images/a.png", 4, 1, {0, 0, 0, 0});
  gray_png(root / "gt/a.png", 4, 1, {0, 1, 1, 255});
  gray_png(root / "images/b.png", 2, 1, {0, 0});
  gray_png(root / "gt/b.png", 2, 1, {0, 0});
  // Options the dataset does not read are refused by the library in its field names, naming who reads them.
  EvalDatasetOptions mapped;
  mapped.mask_map = MaskMap::parse("0:0,*:1");
  expect_error([&] { EvalDataset::open("test_pairs", root.string(), mapped); },
               "mask_map applies to osdar_ar and folder only");
  EvalDatasetOptions roi;
  roi.roi_path = "roi.png";
  expect_error([&] { check_dataset_inputs(find_dataset("test_pairs"), roi, {.roi = "--roi"}); },
               "--roi applies to laf only");

  const EvalDataset d = EvalDataset::open("test_pairs", root.string());
  ASSERT_EQ(d.frames().size(), 2u);
  EXPECT_EQ(d.ground_truth(0, d.protocols())[0].labels, (std::vector<uint8_t>{0, 1, 1, 255}));
  EXPECT_EQ(d.describe()["dataset"], "test_pairs");

  // A perfect map: AP 1, FPR95 0.
  fs::create_directories(tmp / "maps");
  const std::vector<float> a = {0.125f, 0.875f, 0.75f, 0.5f}, b = {0.25f, 0.0625f};
  write_npy((tmp / "maps/a.anomaly.npy").string(), Tensor::from_f32({1, 4}, a));
  write_npy((tmp / "maps/b.anomaly.npy").string(), Tensor::from_f32({1, 2}, b));
  EvalOptions o;
  o.dataset = "test_pairs", o.root = root.string(), o.scores = {(tmp / "maps").string()};
  o.out = (tmp / "report").string(), o.worst = 0, o.threads = 1;
  const EvalSummary r = run_eval(o);
  ASSERT_EQ(r.rows.size(), 1u);
  EXPECT_EQ(r.rows[0].ap, 1.0);
  EXPECT_EQ(r.rows[0].fpr95, 0.0);
  // Typed options are checked in their own names.
  EvalOptions bad = o;
  bad.protocols = {"road"};
  expect_error([&] { run_eval(bad); }, "protocol road: test_pairs has the protocol(s) labels");
  bad = o;
  bad.track = Track::Obstacle;
  expect_error([&] { run_eval(bad); }, "track needs segments");
  bad = o;
  bad.compat.clear();
  expect_error([&] { run_eval(bad); }, "compat: no metric computation asked for");
}

TEST(EvalRegistry, ListOptionsParseThroughOneSplitter) {
  EXPECT_EQ(split_list("road, full", "--protocol"), (std::vector<std::string>{"road", "full"}));
  EXPECT_EQ(split_list("traffic light,car", "classes"), (std::vector<std::string>{"traffic light", "car"}));
  expect_error([] { split_list("road,,full", "--protocol"); }, "--protocol: an empty item in the list 'road,,full'");
  expect_error([] { split_list("", "--sizes"); }, "--sizes: an empty list");
  EXPECT_EQ(parse_number_list<int>("640, 896", "--sizes", 1), (std::vector<int>{640, 896}));
  expect_error([] { parse_number_list<int>("640,0", "--sizes", 1); },
               "--sizes: 0 is below 1 (in the comma-separated list '640,0')");
  expect_error([] { parse_number_list<int>("640,big", "--sizes", 1); }, "--sizes: 'big' is not an integer");
  // Closed sets: the option and the allowed values.
  EXPECT_EQ(parse_list("exact,smiyc", "--compat", parse_compat), (std::vector<Compat>{Compat::Exact, Compat::Smiyc}));
  expect_error([] { parse_list("exact,sklearn", "--compat", parse_compat); },
               "--compat: 'sklearn' is not exact, smiyc or ood_metrics in the list 'exact,sklearn'");
  EXPECT_EQ(parse_list("lut,baseline", "--scoring", parse_scoring),
            (std::vector<Scoring>{Scoring::Lut, Scoring::Baseline}));
  expect_error([] { parse_list("lut,fast", "--scoring", parse_scoring); },
               "--scoring: unknown scoring variant 'fast' (expected baseline, exact or lut)");
  EXPECT_EQ(parse_track("obstacle"), Track::Obstacle);
  expect_error([] { parse_track("road"); }, "'road' is not anomaly or obstacle");
  // The class selection and the mask map use the same splitter.
  EXPECT_EQ(ClassSelection::parse("road, 5").text(), "road,5");
  expect_error([] { ClassSelection::parse("road,,5"); }, "classes: an empty item in the list 'road,,5'");
}

}  // namespace
}  // namespace pixood::eval
