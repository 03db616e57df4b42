// Evaluation datasets on generated layouts: LaF road vs full counts, the derived ROI, subsets, FS-LaF, SMIYC, OSDaR-AR.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>

#include <fmt/format.h>

#include "core/tensor.h"
#include "eval/dataset_protocol.h"
#include "eval/datasets.h"
#include "eval/datasets/laf.h"
#include "eval/datasets/ro21.h"
#include "eval/score_maps.h"
#include "io/npy.h"
#include "pixood/error.h"
#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood::eval {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

void gray_png(const fs::path& path, int w, int h, const std::vector<uint16_t>& v, int channels = 1) {
  fs::create_directories(path.parent_path());
  RawImage r;
  r.width = w;
  r.height = h;
  r.channels = channels;
  r.bit_depth = 8;
  for (uint16_t x : v)
    for (int c = 0; c < channels; ++c) r.samples.push_back(x);
  write_png(path.string(), r);
}

void touch(const fs::path& path) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << "x";
}

using test::expect_error;

// A 40x32 LaF frame: free space (1) in columns 5..34 of rows 16..28, one object patch, and for `wide` frames
// free space also in columns 35..38 of row 29. Everything else 0 (background, ego vehicle).
constexpr int kW = 40, kH = 32;
std::vector<uint16_t> laf_label(uint16_t object_id, int ox, bool wide) {
  std::vector<uint16_t> v(static_cast<size_t>(kW * kH), 0);
  auto at = [&](int x, int y) -> uint16_t& { return v[static_cast<size_t>(y * kW + x)]; };
  for (int y = 16; y <= 28; ++y)
    for (int x = 5; x <= 34; ++x) at(x, y) = 1;
  if (wide)
    for (int x = 35; x <= 38; ++x) at(x, 29) = 1;
  for (int y = 18; y < 21; ++y)
    for (int x = ox; x < ox + 4; ++x) at(x, y) = object_id;  // 12 px on the road
  return v;
}

fs::path make_laf(const test::TempDir& tmp) {
  const fs::path root = tmp / "laf";
  struct F {
    const char* scene;
    const char* fid;
    uint16_t object;
    bool wide;
  };
  const F frames[] = {{"01_Hanns_Klemm_Str_45", "01_Hanns_Klemm_Str_45_000000_000010", 2, false},
                      {"01_Hanns_Klemm_Str_45", "01_Hanns_Klemm_Str_45_000000_000020", 33, true},
                      {"04_Maurener_Weg_8", "04_Maurener_Weg_8_000001_000030", 201, false}};
  for (const F& f : frames) {
    touch(root / "leftImg8bit/test" / f.scene / (std::string(f.fid) + "_leftImg8bit.png"));
    gray_png(root / "gtCoarse/test" / f.scene / (std::string(f.fid) + "_gtCoarse_labelIds.png"), kW, kH,
             laf_label(f.object, 10, f.wide));
  }
  return root;
}

TEST(EvalDatasets, LafRoadVsFullPixelCounts) {
  test::TempDir tmp;
  EvalDataset d = EvalDataset::open("laf", make_laf(tmp).string());
  ASSERT_EQ(d.frames().size(), 3u);
  EXPECT_EQ(d.frames()[0].name, "01_Hanns_Klemm_Str_45_000000_000010_leftImg8bit");
  EXPECT_EQ(d.frames()[0].id, "01_Hanns_Klemm_Str_45/01_Hanns_Klemm_Str_45_000000_000010_leftImg8bit");
  EXPECT_EQ(d.protocols(), (std::vector<std::string>{"road", "full"}));
  ASSERT_TRUE(d.needs_derived_roi(d.protocols()));
  expect_error([&] { d.ground_truth(0, d.protocols()); }, "without a ROI");

  // Derived ROI: the band is rows 28..31. Columns 5..34 reach row 28 (void 29..31), columns 35..38 reach row 29
  // in the wide frame (void 30..31); columns 0..4 and 39 take their nearest column's cut.
  const RoiMask roi = d.derive_roi();
  EXPECT_EQ(roi.source, "derived");
  EXPECT_EQ(count_pixels(roi.inside).negatives, 35u * 3 + 5 * 2);
  EXPECT_EQ(roi.inside[static_cast<size_t>(28 * kW + 0)], 1);
  EXPECT_EQ(roi.inside[static_cast<size_t>(29 * kW + 0)], 0);
  EXPECT_EQ(roi.inside[static_cast<size_t>(29 * kW + 39)], 1);
  EXPECT_EQ(roi.inside[static_cast<size_t>(30 * kW + 39)], 0);
  d.set_roi(roi);

  const uint64_t road = 30 * 13, total = kW * kH, outside = 115;
  struct Expect {
    PixelCounts road, full;
  };
  // Frame 0: a hazard (id 2); frame 1: a non-hazard object (id 33, still an obstacle) and the wide road row;
  // frame 2: id 201, outside 2..200: void on the road protocol, an in-ROI negative on the full one.
  const Expect expect[] = {{{road - 12, 12, total - road}, {total - outside - 12, 12, outside}},
                           {{road - 12 + 4, 12, total - road - 4}, {total - outside - 12, 12, outside}},
                           {{road - 12, 0, total - road + 12}, {total - outside, 0, outside}}};
  for (size_t i = 0; i < 3; ++i) {
    const std::vector<GroundTruth> gt = d.ground_truth(i, d.protocols());
    ASSERT_EQ(gt.size(), 2u);
    EXPECT_EQ(gt[0].width, kW);
    const PixelCounts r = count_pixels(gt[0].labels), f = count_pixels(gt[1].labels);
    EXPECT_EQ(r.negatives, expect[i].road.negatives) << i;
    EXPECT_EQ(r.positives, expect[i].road.positives) << i;
    EXPECT_EQ(r.void_pixels, expect[i].road.void_pixels) << i;
    EXPECT_EQ(f.negatives, expect[i].full.negatives) << i;
    EXPECT_EQ(f.positives, expect[i].full.positives) << i;
    EXPECT_EQ(f.void_pixels, expect[i].full.void_pixels) << i;
  }
  // One decode can serve one protocol alone too.
  EXPECT_EQ(count_pixels(d.ground_truth(0, std::vector<std::string>{"full"})[0].labels).void_pixels, outside);
  expect_error([&] { d.ground_truth(0, std::vector<std::string>{"labels"}); }, "protocol labels: laf has the protocol(s) road, full");
}

TEST(EvalDatasets, LafRoiFile) {
  test::TempDir tmp;
  const fs::path root = make_laf(tmp);
  std::vector<uint16_t> roi(static_cast<size_t>(kW * kH), 255);
  for (int x = 0; x < kW; ++x) roi[static_cast<size_t>(31 * kW + x)] = 0;  // only the last row excluded
  gray_png(tmp / "roi.png", kW, kH, roi);
  EvalDatasetOptions o;
  o.roi_path = (tmp / "roi.png").string();
  EvalDataset d = EvalDataset::open("laf", root.string(), o);
  EXPECT_FALSE(d.needs_derived_roi(d.protocols()));
  const PixelCounts f = count_pixels(d.ground_truth(0, std::vector<std::string>{"full"})[0].labels);
  EXPECT_EQ(f.void_pixels, static_cast<uint64_t>(kW));
  EXPECT_EQ(f.positives, 12u);
  gray_png(tmp / "small.png", 8, 8, std::vector<uint16_t>(64, 255));
  o.roi_path = (tmp / "small.png").string();
  EvalDataset bad = EvalDataset::open("laf", root.string(), o);
  expect_error([&] { bad.ground_truth(0, std::vector<std::string>{"full"}); }, "full-frame ROI");
}

TEST(EvalDatasets, LafSubsetsByFrameListsAndPrefixes) {
  test::TempDir tmp;
  const fs::path root = tmp / "laf";
  std::vector<std::string> fids;
  auto add = [&](const std::string& scene, int seq, int n) {
    for (int k = 0; k < n; ++k) fids.push_back(fmt::format("{}_{:06d}_{:06d}", scene, seq, k));
  };
  add("01_Hanns_Klemm_Str_45", 5, 10);
  add("01_Hanns_Klemm_Str_45", 6, 7);   // bicycles
  add("01_Hanns_Klemm_Str_45", 7, 4);   // bicycles
  add("02_Hanns_Klemm_Str_44", 0, 1100);
  add("10_Schlossberg_9", 4, 3);        // bicycles
  add("15_Rechbergstr_Deckenpfronn", 0, 79);  // children
  ASSERT_EQ(fids.size(), 1203u);
  for (const std::string& fid : fids) {
    const std::string scene = fid.substr(0, fid.size() - 14);
    touch(root / "leftImg8bit/test" / scene / (fid + "_leftImg8bit.png"));
    gray_png(root / "gtCoarse/test" / scene / (fid + "_gtCoarse_labelIds.png"), 2, 1, {0, 1});
  }
  std::vector<std::string> sorted = fids;
  std::sort(sorted.begin(), sorted.end());
  auto names = [](const EvalDataset& d) {
    std::vector<std::string> out;
    for (const EvalFrame& f : d.frames()) out.push_back(f.name.substr(0, f.name.size() - 12));
    return out;
  };
  EvalDatasetOptions o;
  EXPECT_EQ(EvalDataset::open("laf", root.string(), o).frames().size(), 1203u);
  o.subset = "testValid";
  const std::vector<std::string> valid = names(EvalDataset::open("laf", root.string(), o));
  EXPECT_EQ(valid.size(), 1186u);
  for (int i : kLafTestInvalidIndices)
    EXPECT_EQ(std::count(valid.begin(), valid.end(), sorted[static_cast<size_t>(i)]), 0) << i;
  EXPECT_EQ(std::count(valid.begin(), valid.end(), sorted[16]), 1);
  EXPECT_EQ(std::count(valid.begin(), valid.end(), sorted[18]), 1);
  o.subset = "testNoKnown";
  const std::vector<std::string> noknown = names(EvalDataset::open("laf", root.string(), o));
  // Sorted: 0..9 seq 5, 10..16 seq 6, 17..20 seq 7, 21..1120 scene 02, then Schlossberg and Rechbergstr. The
  // prefixes drop 7 + 4 + 3 + 79 frames, of which sorted index 17 (seq 7) is already gone.
  EXPECT_EQ(noknown.size(), 1186u - (7 + 4 + 3 + 79 - 1));
  for (const std::string& n : noknown) {
    EXPECT_NE(n.rfind("15_Rechbergstr_Deckenpfronn", 0), 0u) << n;
    EXPECT_NE(n.rfind("01_Hanns_Klemm_Str_45_000006", 0), 0u) << n;
  }
  EXPECT_EQ(std::count(noknown.begin(), noknown.end(), "01_Hanns_Klemm_Str_45_000005_000000"), 1);
  o.subset = "testInvalid";
  expect_error([&] { EvalDataset::open("laf", root.string(), o); }, "unknown subset 'testInvalid'");
  // The index lists only apply to the full split.
  fs::remove_all(root / "leftImg8bit/test/15_Rechbergstr_Deckenpfronn");
  o.subset = "testValid";
  expect_error([&] { EvalDataset::open("laf", root.string(), o); }, "1203 LostAndFound test frames");
}

TEST(EvalDatasets, LafIdsAndLayoutErrors) {
  const std::optional<LafId> id = parse_laf_id("04_Maurener_Weg_8_000001_000030");
  ASSERT_TRUE(id.has_value());
  EXPECT_EQ(id->scene_id, 4);
  EXPECT_EQ(id->scene_name, "Maurener_Weg_8");
  EXPECT_EQ(id->sequence, 1);
  EXPECT_EQ(id->frame, 30);
  EXPECT_EQ(id->scene_folder(), "04_Maurener_Weg_8");
  EXPECT_FALSE(parse_laf_id("Maurener_Weg_8_000001_000030").has_value());
  EXPECT_FALSE(parse_laf_id("04_Weg_00001_000030").has_value());

  test::TempDir tmp;
  expect_error([&] { EvalDataset::open("laf", (tmp / "nope").string()); }, "is not a folder");
  expect_error([&] { EvalDataset::open("laf", tmp.path().string()); }, "leftImg8bit/test");
  touch(tmp / "leftImg8bit/test/04_Maurener_Weg_8/04_Maurener_Weg_8_000001_000030_leftImg8bit.png");
  fs::create_directories(tmp / "gtCoarse/test");
  expect_error([&] { EvalDataset::open("laf", tmp.path().string()); }, "has no label");
  expect_error([&] { EvalDataset::open("cityscapes", tmp.path().string()); },
               "unknown dataset 'cityscapes' (one of laf, fs_laf, ra21, ro21, osdar_ar, folder)");
  EXPECT_EQ(find_dataset("osdar_ar").name(), "osdar_ar");
}

TEST(EvalDatasets, FishyscapesBothNamings) {
  test::TempDir tmp;
  const std::string lafid = "04_Maurener_Weg_8_000001_000030";
  const std::vector<uint16_t> values = {0, 1, 255, 7, 0, 1};
  // RbA: RGB label files, channel 0 read.
  gray_png(tmp / "rba/fishyscapes_lostandfound" / ("0003_" + lafid + "_labels.png"), 3, 2, values, 3);
  touch(tmp / "rba/laf_images" / (lafid + "_leftImg8bit.png"));
  // SMIYC: labels/val/<lafid>_fishy-labels.png, images from a LaF root.
  gray_png(tmp / "smiyc/labels/val" / (lafid + "_fishy-labels.png"), 3, 2, values);
  touch(tmp / "laf/leftImg8bit/test/04_Maurener_Weg_8" / (lafid + "_leftImg8bit.png"));
  EvalDatasetOptions smiyc;
  smiyc.laf_root = (tmp / "laf").string();
  const EvalDataset a = EvalDataset::open("fs_laf", (tmp / "rba").string());
  const EvalDataset b = EvalDataset::open("fs_laf", (tmp / "smiyc").string(), smiyc);
  for (const EvalDataset* d : {&a, &b}) {
    ASSERT_EQ(d->frames().size(), 1u);
    EXPECT_EQ(d->frames()[0].name, lafid + "_leftImg8bit");
    EXPECT_FALSE(d->frames()[0].image_path.empty());
    EXPECT_EQ(d->protocols(), std::vector<std::string>{"labels"});
    const GroundTruth g = d->ground_truth(0, d->protocols())[0];
    EXPECT_EQ(g.labels, (std::vector<uint8_t>{0, 1, 255, 255, 0, 1}));
  }
  EXPECT_EQ(b.subset(), "val");
  const EvalDataset no_images = EvalDataset::open("fs_laf", (tmp / "smiyc").string());
  EXPECT_TRUE(no_images.frames()[0].image_path.empty());
  expect_error([&] { EvalDataset::open("fs_laf", tmp.path().string()); }, "neither fishyscapes_lostandfound");
}

TEST(EvalDatasets, SmiycTracks) {
  test::TempDir tmp;
  const std::vector<uint16_t> values = {0, 1, 255, 2};
  for (const char* fid : {"animals01_cow", "validation0001", "zebra_held_out"}) touch(tmp / "ra/images" / (std::string(fid) + ".jpg"));
  gray_png(tmp / "ra/labels_masks/animals01_cow_labels_semantic.png", 2, 2, values);
  gray_png(tmp / "ra/labels_masks/validation0001_labels_semantic.png", 2, 2, values);
  const EvalDataset ra = EvalDataset::open("ra21", (tmp / "ra").string());
  ASSERT_EQ(ra.frames().size(), 2u);
  EXPECT_EQ(ra.unlabeled_images(), 1);
  EXPECT_EQ(ra.frames()[0].name, "animals01_cow");
  EXPECT_EQ(ra.ground_truth(1, ra.protocols())[0].labels, (std::vector<uint8_t>{0, 1, 255, 255}));

  for (const char* fid : {"gravel_axestump_2", "driveway_bag_1", "validation_1", "validation_21", "lab_x"}) {
    touch(tmp / "ro/images" / (std::string(fid) + ".webp"));
    gray_png(tmp / "ro/labels_masks" / (std::string(fid) + "_labels_semantic.png"), 2, 2, values);
  }
  auto count = [&](const std::string& subset) {
    EvalDatasetOptions o;
    o.subset = subset;
    return EvalDataset::open("ro21", (tmp / "ro").string(), o).frames().size();
  };
  EXPECT_EQ(count(""), 4u);  // "lab" is not a RoadObstacle21 scene
  EXPECT_EQ(count("test"), 1u);
  EXPECT_EQ(count("night"), 1u);
  EXPECT_EQ(count("validation"), 1u);  // validation_21 is excluded
  EXPECT_EQ(count("noNight"), 3u);
  EXPECT_THROW(count("bogus"), Error);
  EXPECT_TRUE(ro21_keeps("snowstorm", "snowstorm2_00_02_32.753"));
  EXPECT_FALSE(ro21_keeps("test", "snowstorm2_00_02_32.753"));
  expect_error([&] { EvalDataset::open("ro21", (tmp / "ra/images").string()); }, "images/ + labels_masks/");
}

TEST(EvalDatasets, OsdarArMasksAndMapping) {
  test::TempDir tmp;
  const fs::path root = tmp / "osdar";
  const std::vector<uint16_t> mask = {0, 255, 128, 0, 255, 0};
  gray_png(root / "images/3_fire_site_3.4/012_1631.png", 3, 2, mask);
  gray_png(root / "masks/3_fire_site_3.4/012_1631.png", 3, 2, mask);
  gray_png(root / "images/12_vegetation/001_1.png", 3, 2, mask);
  gray_png(root / "masks/12_vegetation/001_1.png", 3, 2, {0, 0, 0, 0, 0, 7});
  const EvalDataset d = EvalDataset::open("osdar_ar", root.string());
  ASSERT_EQ(d.frames().size(), 2u);
  EXPECT_EQ(d.frames()[0].id, "12_vegetation/001_1");
  EXPECT_EQ(d.frames()[1].name, "012_1631");
  EXPECT_EQ(d.protocols(), std::vector<std::string>{"full"});
  EXPECT_EQ(d.ground_truth(1, d.protocols())[0].labels, (std::vector<uint8_t>{0, 1, 1, 0, 1, 0}));  // 0:0,*:1
  EvalDatasetOptions o;
  o.mask_map = MaskMap::parse("0:0,255:1,128:255");
  const EvalDataset m = EvalDataset::open("osdar_ar", root.string(), o);
  EXPECT_EQ(m.mask_map()->text(), "0:0,128:255,255:1");
  EXPECT_EQ(m.ground_truth(1, m.protocols())[0].labels, (std::vector<uint8_t>{0, 1, 255, 0, 1, 0}));
  expect_error([&] { m.ground_truth(0, m.protocols()); }, "mask value 7 (pixel 5) is not in the mask map");
  for (const char* bad : {"0:0,255", "0:2", "x:1", "0:0,0:1", "70000:1", "*:1,*:0", "0:0,,1:1", ""})
    expect_error([&] { MaskMap::parse(bad); }, fmt::format("bad mask map '{}'", bad));
  EXPECT_EQ(MaskMap::parse(" 0:0 , 255:1").text(), "0:0,255:1");  // items trimmed, as every list option
  gray_png(root / "masks/12_vegetation/001_1.png", 3, 2, {0, 0, 0, 0, 0, 1}, 3);
  gray_png(root / "images/12_vegetation/002_1.png", 3, 2, mask);
  expect_error([&] { EvalDataset::open("osdar_ar", root.string()); }, "has no mask");
  fs::remove(root / "images/12_vegetation/002_1.png");
  RawImage colour = read_image((root / "masks/12_vegetation/001_1.png").string());
  colour.samples[1] = 9;
  write_png((root / "masks/12_vegetation/001_1.png").string(), colour);
  const EvalDataset c = EvalDataset::open("osdar_ar", root.string());
  expect_error([&] { c.ground_truth(0, c.protocols()); }, "colour mask");
  EvalDatasetOptions laf_only;
  laf_only.roi_path = "x.png";
  expect_error([&] { EvalDataset::open("osdar_ar", root.string(), laf_only); }, "roi applies to laf only");
}

TEST(EvalDatasets, GenericFolderWithSuffix) {
  test::TempDir tmp;
  const fs::path root = tmp / "f";
  gray_png(root / "images/a.png", 2, 2, {0, 0, 0, 0});
  gray_png(root / "masks/a_gt.png", 2, 2, {0, 1, 255, 3});
  EvalDatasetOptions o;
  o.mask_suffix = "_gt";
  const EvalDataset d = EvalDataset::open("folder", root.string(), o);
  ASSERT_EQ(d.frames().size(), 1u);
  EXPECT_EQ(d.protocols(), std::vector<std::string>{"labels"});
  EXPECT_EQ(d.ground_truth(0, d.protocols())[0].labels, (std::vector<uint8_t>{0, 1, 255, 255}));
  expect_error([&] { EvalDataset::open("folder", root.string()); }, "has no mask");
  const nlohmann::json j = d.describe();
  EXPECT_EQ(j["dataset"], "folder");
  EXPECT_EQ(j["mask_map"], "0:0,1:1,*:255");
  EXPECT_EQ(j["frames"], 1);
}

TEST(EvalDatasets, ScoreMapsMatchedByName) {
  test::TempDir tmp;
  const std::vector<EvalFrame> frames = {{"s1/x_leftImg8bit", "x_leftImg8bit", "", ""},
                                         {"s1/y", "y", "", ""},
                                         {"s2/y", "y", "", ""}};
  fs::create_directories(tmp / "maps/s2");
  write_npy((tmp / "maps/x_leftImg8bit.anomaly.npy").string(), Tensor::from_f32({2, 3}, std::vector<float>(6, 0.5f)));
  write_npy((tmp / "maps/s2/y.anomaly.npy").string(), Tensor::from_f32({2, 3}, std::vector<float>(6, 0.25f)));
  const ScoreMaps maps((tmp / "maps").string(), frames);
  EXPECT_EQ(maps.read(frames[0], 3, 2), std::vector<float>(6, 0.5f));  // flat
  EXPECT_EQ(maps.read(frames[2], 3, 2), std::vector<float>(6, 0.25f));  // nested
  expect_error([&] { maps.read(frames[1], 3, 2); }, "frame s1/y: no score map");
  write_npy((tmp / "maps/y.anomaly.npy").string(), Tensor::from_f32({2, 3}, std::vector<float>(6, 0.0f)));
  expect_error([&] { maps.read(frames[1], 3, 2); }, "several frames named y");
  expect_error([&] { maps.read(frames[0], 2, 3); }, "frame s1/x_leftImg8bit: score map");
  Tensor ints = Tensor::zeros(DType::I32, {2, 3});
  write_npy((tmp / "maps/x_leftImg8bit.anomaly.npy").string(), ints);
  expect_error([&] { maps.read(frames[0], 3, 2); }, "holds I32");
  Tensor half = Tensor::zeros(DType::F16, {2, 3});
  half.mutable_data_as<uint16_t>()[1] = 0x3c00;  // 1.0
  write_npy((tmp / "maps/x_leftImg8bit.anomaly.npy").string(), half);
  EXPECT_EQ(maps.read(frames[0], 3, 2)[1], 1.0f);
  EXPECT_THROW(ScoreMaps((tmp / "none").string(), frames), Error);
}

}  // namespace
}  // namespace pixood::eval
