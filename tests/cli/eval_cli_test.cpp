// `pixood eval` end to end: saved maps with known AP, a model sweep (2 sizes x 3 scorings), resuming, bad input.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include <fmt/format.h>

#include "core/tensor.h"
#include "eval/plot.h"
#include "eval/run_eval.h"
#include "eval/shards.h"
#include "io/npy.h"
#include "model/random_model.h"
#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using test::expect_error;

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;

void gray_png(const fs::path& path, int w, int h, const std::vector<uint16_t>& v) {
  fs::create_directories(path.parent_path());
  RawImage r;
  r.width = w;
  r.height = h;
  r.channels = 1;
  r.samples = v;
  write_png(path.string(), r);
}

void rgb_png(const fs::path& path, int w, int h, int seed, int bright_x = -1) {
  fs::create_directories(path.parent_path());
  std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const bool hot = bright_x >= 0 && x >= bright_x && x < bright_x + 12 && y >= 20 && y < 30;
        rgb[static_cast<size_t>((y * w + x) * 3 + c)] =
            hot ? 250 : static_cast<uint8_t>((x * 3 + y * 5 + c * 40 + seed * 17) % 120 + (y > h / 2 ? 60 : 0));
      }
  write_png_rgb8(path.string(), w, h, rgb);
}

void save_map(const fs::path& path, int w, int h, const std::vector<float>& v) {
  fs::create_directories(path.parent_path());
  write_npy(path.string(), Tensor::from_f32({h, w}, v));
}

nlohmann::json read_json(const fs::path& path) {
  std::ifstream f(path);
  return nlohmann::json::parse(f);
}

size_t lines(const fs::path& path) {
  std::ifstream f(path);
  size_t n = 0;
  for (std::string s; std::getline(f, s);) ++n;
  return n;
}


// A folder dataset of two frames whose pooled AP, AUROC and FPR95 are known (see eval_report_test): AP 34/45.
fs::path make_known_folder(const test::TempDir& tmp, const fs::path& scores) {
  const fs::path root = tmp / "known";
  rgb_png(root / "images/a.png", 5, 1, 1);
  rgb_png(root / "images/b.png", 3, 1, 2);
  gray_png(root / "masks/a.png", 5, 1, {1, 0, 1, 0, 255});
  gray_png(root / "masks/b.png", 3, 1, {0, 1, 0});
  save_map(scores / "a.anomaly.npy", 5, 1, {0.875f, 0.8125f, 0.75f, 0.125f, 0.5f});
  save_map(scores / "b.anomaly.npy", 3, 1, {0.625f, 0.25f, 0.0625f});
  return root;
}

TEST(EvalCli, ScoresWithKnownFigures) {
  test::TempDir tmp;
  const fs::path root = make_known_folder(tmp, tmp / "method_x");
  const auto r = test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores",
                                (tmp / "method_x").string(), "--compat", "exact,ood_metrics,smiyc", "--worst", "1",
                                "--out", (tmp / "rep").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = read_json(tmp / "rep/report.json");
  ASSERT_EQ(j["runs"].size(), 1u);
  const nlohmann::json& run = j["runs"][0];
  EXPECT_EQ(run["name"], "method_x");
  EXPECT_EQ(run["protocol"], "labels");
  EXPECT_DOUBLE_EQ(run["ap"].get<double>(), 34.0 / 45.0);
  EXPECT_DOUBLE_EQ(run["auroc"].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(run["fpr95"].get<double>(), 0.5);
  EXPECT_EQ(run["pixels"]["positives"], 3);
  EXPECT_EQ(run["pixels"]["negatives"], 4);
  EXPECT_EQ(run["pixels"]["void"], 1);
  EXPECT_TRUE(run["metrics"].contains("smiyc"));
  EXPECT_EQ(j["settings"]["compat"], (nlohmann::json{"exact", "ood_metrics", "smiyc"}));
  EXPECT_EQ(j["dataset"]["mask_map"], "0:0,1:1,*:255");
  EXPECT_EQ(lines(tmp / "rep/frames.csv"), 3u);
  ASSERT_EQ(run["worst_frames"].size(), 1u);
  EXPECT_EQ(run["worst_frames"][0]["frame"], "b");
  EXPECT_TRUE(fs::is_regular_file(tmp / "rep" / run["worst_frames"][0]["overlay"].get<std::string>()));
  std::ifstream md(tmp / "rep/report.md");
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("| method_x | 75.56 | 50.00 |"));
  for (const char* png : {"pr_labels.png", "roc_labels.png"}) {
    const RawImage img = read_image((tmp / "rep" / png).string());
    EXPECT_EQ(img.width, 800);
    EXPECT_EQ(img.height, 600);
  }
  EXPECT_THAT(r.out, HasSubstr("AP  75.56"));
}

// LaF layout, 96x48: free space in the lower half, one object per frame, scores high on the object.
constexpr int kW = 96, kH = 48;
fs::path make_laf(const test::TempDir& tmp, const fs::path& scores) {
  const fs::path root = tmp / "laf";
  const char* fids[] = {"01_Hanns_Klemm_Str_45_000000_000010", "01_Hanns_Klemm_Str_45_000000_000020",
                        "04_Maurener_Weg_8_000001_000030"};
  for (int f = 0; f < 3; ++f) {
    const std::string fid = fids[f], scene = fid.substr(0, fid.size() - 14);
    const int ox = 20 + 20 * f;
    rgb_png(root / "leftImg8bit/test" / scene / (fid + "_leftImg8bit.png"), kW, kH, f, ox);
    std::vector<uint16_t> ids(static_cast<size_t>(kW * kH), 0);
    std::vector<float> s(ids.size());
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x) {
        const size_t i = static_cast<size_t>(y * kW + x);
        if (y >= 18 && y <= 42) ids[i] = 1;
        const bool obj = x >= ox && x < ox + 12 && y >= 20 && y < 30;
        if (obj) ids[i] = 2;
        s[i] = static_cast<float>(((x * 37 + y * 11 + f) % 97) / 97.0 * 0.7 + (obj ? 0.25 : 0.0));
      }
    gray_png(root / "gtCoarse/test" / scene / (fid + "_gtCoarse_labelIds.png"), kW, kH, ids);
    if (!scores.empty()) save_map(scores / (fid + "_leftImg8bit.anomaly.npy"), kW, kH, s);
  }
  return root;
}

TEST(EvalCli, LafRoadAndFullFromScores) {
  test::TempDir tmp;
  const fs::path root = make_laf(tmp, tmp / "s");
  const auto r = test::run_cli({"eval", "--dataset", "laf", "--root", root.string(), "--protocol", "road,full",
                                "--scores", (tmp / "s").string(), "--out", (tmp / "rep").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = read_json(tmp / "rep/report.json");
  ASSERT_EQ(j["runs"].size(), 2u);
  // road: 25 rows of free space incl. the 120 object pixels; full: the ego band (rows 43..47, derived) is void.
  const uint64_t objects = 3 * 120, road = 3 * 25 * kW, band = 3 * 5 * kW, total = 3 * kW * kH;
  EXPECT_EQ(j["runs"][0]["protocol"], "road");
  EXPECT_EQ(j["runs"][0]["pixels"]["positives"], objects);
  EXPECT_EQ(j["runs"][0]["pixels"]["negatives"], road - objects);
  EXPECT_EQ(j["runs"][0]["pixels"]["void"], total - road);
  EXPECT_EQ(j["runs"][1]["protocol"], "full");
  EXPECT_EQ(j["runs"][1]["pixels"]["positives"], objects);
  EXPECT_EQ(j["runs"][1]["pixels"]["negatives"], total - band - objects);
  EXPECT_EQ(j["runs"][1]["pixels"]["void"], band);
  EXPECT_TRUE(fs::is_regular_file(tmp / "rep/roi_derived.png"));
  EXPECT_EQ(j["dataset"]["roi"]["source"], "derived");
  for (const auto& run : j["runs"]) {
    EXPECT_GT(run["ap"].get<double>(), 0.05);
    EXPECT_LE(run["ap"].get<double>(), 1.0);
  }
  EXPECT_GT(j["runs"][0]["ap"].get<double>(), j["runs"][1]["ap"].get<double>());  // more negatives, lower AP
}

// A random model whose anomaly map varies with the image (small prototype distances, logits in the fitted range).
std::string make_model(const test::TempDir& tmp) {
  RandomModelSpec s;
  s.arch = "dinov3_vits16";
  s.depth = 2;
  s.classes = 3;
  s.prototypes_per_class = 4;
  s.label = 64;
  s.np_grid = 100;
  PixoodFile m = make_random_model(s);
  m.sim_slope = 0.02;
  for (Tensor& p : m.prototypes) {
    float* v = p.mutable_data_as<float>();
    for (int64_t i = 0; i < p.numel(); ++i) v[i] *= 0.1f;
  }
  DecoderLayer& last = m.decoder.back();
  float* w = last.weight.mutable_data_as<float>();
  for (int64_t i = 0; i < last.weight.numel(); ++i) w[i] *= 3.0f;
  float* b = last.bias.mutable_data_as<float>();
  for (int64_t i = 0; i < last.bias.numel(); ++i) b[i] = 8.0f;
  const std::string path = (tmp / "demo.pixood").string();
  write_model(path, m);
  return path;
}

size_t count_color(const RawImage& img, std::array<uint8_t, 3> c) {
  size_t n = 0;
  for (size_t i = 0; i < img.samples.size(); i += 3)
    n += img.samples[i] == c[0] && img.samples[i + 1] == c[1] && img.samples[i + 2] == c[2];
  return n;
}

TEST(EvalCli, ModelSweepTwoSizesThreeScoringsInOneCommand) {
  test::TempDir tmp;
  const std::string model = make_model(tmp);
  const fs::path root = make_laf(tmp, {});
  const auto r = test::run_cli({"eval", "--dataset", "laf", "--root", root.string(), "--protocol", "road,full",
                                "--model", model, "--sizes", "64,48", "--scoring", "lut,exact,baseline", "--threads",
                                "1", "--worst", "2", "--out", (tmp / "rep").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = read_json(tmp / "rep/report.json");
  ASSERT_EQ(j["runs"].size(), 12u);
  std::map<std::string, double> ap;
  for (const auto& run : j["runs"]) {
    EXPECT_EQ(run["source"], "model");
    EXPECT_EQ(run["frames"], 3);
    EXPECT_EQ(run["details"]["label"], run["size"]);
    for (const char* k : {"ap", "fpr95", "auroc"}) {
      EXPECT_GE(run[k].get<double>(), 0.0);
      EXPECT_LE(run[k].get<double>(), 1.0);
    }
    ap[fmt::format("{}/{}/{}", run["size"].get<int>(), run["scoring"].get<std::string>(),
                   run["protocol"].get<std::string>())] = run["ap"].get<double>();
    EXPECT_EQ(run["worst_frames"].size(), 2u);
  }
  ASSERT_EQ(ap.size(), 12u);
  for (const char* p : {"road", "full"})
    for (int size : {64, 48}) {
      EXPECT_NEAR(ap[fmt::format("{}/exact/{}", size, p)], ap[fmt::format("{}/baseline/{}", size, p)], 1e-3);
      EXPECT_NEAR(ap[fmt::format("{}/lut/{}", size, p)], ap[fmt::format("{}/baseline/{}", size, p)], 0.05);
    }
  EXPECT_NE(ap["64/exact/road"], ap["48/exact/road"]);  // the sizes really differ
  EXPECT_EQ(lines(tmp / "rep/frames.csv"), 1u + 12 * 3);
  for (const char* png : {"pr_road.png", "roc_full.png"}) {
    const RawImage img = read_image((tmp / "rep" / png).string());
    for (size_t s = 0; s < 6; ++s) EXPECT_GT(count_color(img, eval::series_color(s)), 50u) << png << " series " << s;
  }
  std::ifstream md(tmp / "rep/report.md");
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("| Model | Road Region @ 64 px AP ↑ |"));
  EXPECT_THAT(text, HasSubstr("| demo (baseline) |"));
  size_t overlays = 0;
  for (const auto& f : fs::directory_iterator(tmp / "rep/overlays/demo-s48-lut/full")) {
    const RawImage o = read_image(f.path().string());
    EXPECT_EQ(o.width, std::max(2 * kW, 480));  // image | score map, on a canvas wide enough for the legend
    EXPECT_GT(o.height, kH);                    // and the colour bars / legend below
    ++overlays;
  }
  EXPECT_EQ(overlays, 2u);

  // The model run equals `pixood detect` + `eval --scores` on the same maps.
  for (const char* scene : {"01_Hanns_Klemm_Str_45", "04_Maurener_Weg_8"}) {
    const auto d = test::run_cli({"detect", "--model", model, "--input", (root / "leftImg8bit/test" / scene).string(),
                                  "--output", (tmp / "det").string(), "--size", "48", "--scoring", "exact",
                                  "--threads", "1"});
    ASSERT_EQ(d.exit_code, 0) << d.out;
  }
  const auto e = test::run_cli({"eval", "--dataset", "laf", "--root", root.string(), "--protocol", "road,full",
                                "--scores", (tmp / "det").string(), "--out", (tmp / "rep2").string()});
  ASSERT_EQ(e.exit_code, 0) << e.out;
  const nlohmann::json j2 = read_json(tmp / "rep2/report.json");
  EXPECT_EQ(j2["runs"][0]["ap"].get<double>(), ap["48/exact/road"]);
  EXPECT_EQ(j2["runs"][1]["ap"].get<double>(), ap["48/exact/full"]);
}

// Drops what differs between two reports of the same evaluation (time, paths of the report folder).
nlohmann::json figures(const fs::path& report) {
  nlohmann::json j = read_json(report);
  nlohmann::json out = nlohmann::json::array();
  for (auto run : j["runs"]) {
    run.erase("worst_frames");
    out.push_back(run);
  }
  return out;
}

TEST(EvalCli, ResumesWhereItStopped) {
  test::TempDir tmp;
  const fs::path root = make_laf(tmp, tmp / "s");
  const std::vector<std::string> base = {"eval", "--dataset", "laf", "--root", root.string(), "--protocol",
                                         "road,full", "--scores", (tmp / "s").string(), "--compat", "exact,smiyc",
                                         "--segments", "--threads", "2"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return test::run_cli(args);
  };
  ASSERT_EQ(with({"--out", (tmp / "whole").string()}).exit_code, 0);
  const auto stopped = with({"--out", (tmp / "parts").string(), "--max-frames", "2"});
  ASSERT_EQ(stopped.exit_code, 0) << stopped.out;
  EXPECT_THAT(stopped.out, HasSubstr("stopped after 2 frame(s)"));
  EXPECT_FALSE(fs::exists(tmp / "parts/report.json"));
  EXPECT_TRUE(fs::is_regular_file(tmp / "parts/state/s/pixels_000001.bin"));
  const auto second = with({"--out", (tmp / "parts").string(), "--max-frames", "3"});  // 1 pixel + 2 segment frames
  ASSERT_EQ(second.exit_code, 0) << second.out;
  EXPECT_THAT(second.out, HasSubstr("resuming after 2 of 3 frames"));
  const auto last = with({"--out", (tmp / "parts").string()});
  ASSERT_EQ(last.exit_code, 0) << last.out;
  EXPECT_EQ(figures(tmp / "parts/report.json"), figures(tmp / "whole/report.json"));
  EXPECT_TRUE(read_json(tmp / "whole/report.json")["runs"][0].contains("segments"));

  // Other settings start over instead of mixing states.
  const auto changed = test::run_cli({"eval", "--dataset", "laf", "--root", root.string(), "--scores",
                                      (tmp / "s").string(), "--out", (tmp / "parts").string()});
  ASSERT_EQ(changed.exit_code, 0) << changed.out;
  EXPECT_THAT(changed.out, HasSubstr("other settings; starting over"));
  // A rewritten score map redoes its frame's chunk and the later ones (here the only chunk).
  save_map(tmp / "s/04_Maurener_Weg_8_000001_000030_leftImg8bit.anomaly.npy", kW, kH,
           std::vector<float>(static_cast<size_t>(kW * kH), 0.5f));
  const auto rewritten = test::run_cli({"eval", "--dataset", "laf", "--root", root.string(), "--scores",
                                        (tmp / "s").string(), "--out", (tmp / "parts").string()});
  ASSERT_EQ(rewritten.exit_code, 0) << rewritten.out;
  EXPECT_THAT(rewritten.out, HasSubstr("(#2): its files changed since it was evaluated; redoing from frame #0"));
}

TEST(EvalCli, ModelRunsResumeAcrossRunsWithCachedSegmentMaps) {
  test::TempDir tmp;
  const std::string model = make_model(tmp);
  const fs::path root = make_laf(tmp, {});
  const std::vector<std::string> base = {"eval", "--dataset", "laf", "--root", root.string(), "--model", model,
                                         "--scoring", "exact,lut", "--segments", "--worst", "1",
                                         "--threads", "1"};
  auto with = [&](std::vector<std::string> extra) {
    std::vector<std::string> args = base;
    args.insert(args.end(), extra.begin(), extra.end());
    return test::run_cli(args);
  };
  ASSERT_EQ(with({"--out", (tmp / "whole").string()}).exit_code, 0);
  EXPECT_FALSE(fs::exists(tmp / "whole/state/demo-exact/maps"));  // cached maps go once the run is done
  // Stop inside the first run's segment pass, then inside the second run's pixel pass.
  for (const char* k : {"4", "4"}) {
    const auto r = with({"--out", (tmp / "parts").string(), "--max-frames", k});
    ASSERT_EQ(r.exit_code, 0) << r.out;
    EXPECT_THAT(r.out, HasSubstr("stopped after"));
  }
  const auto last = with({"--out", (tmp / "parts").string()});
  ASSERT_EQ(last.exit_code, 0) << last.out;
  EXPECT_THAT(last.out, HasSubstr("demo-lut: resuming after"));
  EXPECT_EQ(figures(tmp / "parts/report.json"), figures(tmp / "whole/report.json"));
}

std::string file_text(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// A distributed evaluation without Ray (what python -m pixood.ray eval does): shards of frames through
// eval::run_eval, joined by eval::merge_shards, finished by run_eval. Reference: the CLI's one-process run with the
// same options; report.json (but its wall-clock seconds), report.md and frames.csv must be equal byte for byte.
TEST(EvalCli, ShardsMergedEqualOneRun) {
  test::TempDir tmp;
  const std::string model = make_model(tmp);
  const fs::path root = make_laf(tmp, {});
  const auto whole = test::run_cli({"eval", "--dataset", "laf", "--root", root.string(), "--protocol", "road,full",
                                    "--model", model, "--scoring", "exact,lut", "--segments", "--compat",
                                    "exact,smiyc", "--worst", "1", "--threads", "1", "--out", (tmp / "whole").string()});
  ASSERT_EQ(whole.exit_code, 0) << whole.out;
  eval::EvalOptions o;
  o.dataset = "laf", o.root = root.string(), o.protocols = {"road", "full"}, o.models = {model};
  o.scorings = {Scoring::Exact, Scoring::Lut};
  o.segments = true, o.compat = {eval::Compat::Exact, eval::Compat::Smiyc}, o.worst = 1, o.threads = 1;
  std::vector<std::string> shards;
  for (auto [b, e] : {std::pair{0, 2}, std::pair{2, 3}}) {  // uneven shards
    eval::EvalOptions so = o;
    so.out = (tmp / fmt::format("shard{}", b)).string();
    so.shard_begin = b, so.shard_end = e;
    shards.push_back(so.out);
    const eval::EvalSummary r = eval::run_eval(so);
    EXPECT_TRUE(r.shard);
    EXPECT_EQ(r.frames, static_cast<size_t>(e - b));
    EXPECT_FALSE(fs::exists(fs::path(so.out) / "report.json"));
    EXPECT_TRUE(fs::is_directory(fs::path(so.out) / "state/demo-lut/maps"));  // --segments: the maps stay
  }
  EXPECT_EQ(eval::merge_shards((tmp / "parts").string(), shards), 4u);  // 2 runs x 2 shards, one chunk each
  o.out = (tmp / "parts").string();
  std::vector<std::string> notes;
  o.log = [&](const std::string& m) { notes.push_back(m); };
  const eval::EvalSummary done = eval::run_eval(o);
  ASSERT_FALSE(done.stopped || done.shard);
  EXPECT_THAT(notes, ::testing::Contains(HasSubstr("demo-exact: resuming after 3 of 3 frames")));
  nlohmann::json a = read_json(tmp / "whole/report.json"), b = read_json(tmp / "parts/report.json");
  a.erase("seconds"), b.erase("seconds");
  EXPECT_EQ(a.dump(), b.dump());
  EXPECT_TRUE(a["runs"][0].contains("segments"));
  for (const char* f : {"report.md", "frames.csv", "pr_road.png", "roc_full.png"})
    EXPECT_EQ(file_text(tmp / "whole" / f), file_text(tmp / "parts" / f)) << f;

  // A shard of other settings is refused, naming it; a bad range names the dataset's size.
  eval::EvalOptions other = o;
  other.out = (tmp / "other").string(), other.scorings = {Scoring::Exact}, other.segments = false;
  other.compat = {eval::Compat::Exact};
  other.shard_begin = 2, other.shard_end = 3;
  eval::run_eval(other);
  test::expect_error([&] { eval::merge_shards((tmp / "bad").string(), {shards[0], other.out}); },
                     "was run with other settings");
  other.shard_begin = 2, other.shard_end = 9;
  test::expect_error([&] { eval::run_eval(other); }, "shard [2, 9) is not a range of frames of the 3 in the dataset");
}

TEST(EvalCli, BadInput) {
  test::TempDir tmp;
  const fs::path root = make_known_folder(tmp, tmp / "s");
  const std::string out = (tmp / "o").string();
  const std::string s = (tmp / "s").string();
  expect_error(test::run_cli({"eval", "--dataset", "kitti", "--root", root.string(), "--scores", s, "--out", out}),
               "unknown dataset 'kitti'");
  const auto no_root = test::run_cli({"eval", "--dataset", "folder", "--root", (tmp / "nope").string(), "--scores", s,
                                      "--out", out});
  EXPECT_EQ(no_root.exit_code, 2) << no_root.out;  // a bad command line, refused before any work
  EXPECT_THAT(no_root.out, HasSubstr("--root: Directory does not exist"));
  expect_error(test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--out", out}),
               "give --model M.pixood or --scores DIR");
  test::write_file(tmp / "m.pixood", std::vector<unsigned char>{'x'});  // exists: the exclusivity is what fails
  expect_error(test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores", s, "--model",
                              (tmp / "m.pixood").string(), "--out", out}),
               "--scores and --model are exclusive");
  expect_error(test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores", s, "--sizes", "640",
                              "--out", out}),
               "--sizes applies to --model runs only");
  expect_error(test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores", s, "--mask-map",
                              "0:0,255", "--out", out}),
               "bad mask map");
  expect_error(test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores", s, "--protocol",
                              "road", "--out", out}),
               "--protocol road: folder has the protocol(s) labels");
  expect_error(test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores", s, "--compat",
                              "sklearn", "--out", out}),
               "'sklearn' is not exact, smiyc or ood_metrics");
  // Each list option parsed once at the CLI: the flag, the bad item and the allowed values.
  const auto with = [&](std::vector<std::string> extra, const std::string& dataset = "folder") {
    std::vector<std::string> args = {"eval", "--dataset", dataset, "--root", root.string(), "--scores", s, "--out", out};
    args.insert(args.end(), extra.begin(), extra.end());
    return test::run_cli(args);
  };
  expect_error(with({"--track", "road", "--segments"}), "--track: 'road' is not anomaly or obstacle");
  expect_error(with({"--track", "anomaly"}), "--track needs --segments");
  expect_error(with({"--compat", "exact,,smiyc"}), "--compat: an empty item in the list 'exact,,smiyc'");
  expect_error(with({"--mask-suffix", "_gt"}, "laf"), "--mask-suffix applies to folder only");
  expect_error(with({"--laf-root", root.string()}), "--laf-root applies to fs_laf only");
  fs::remove(tmp / "s/b.anomaly.npy");
  expect_error(test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores", s, "--out", out}),
               "frame b: no score map");
  save_map(tmp / "s/b.anomaly.npy", 4, 1, {0, 0, 0, 0});
  const auto r = test::run_cli({"eval", "--dataset", "folder", "--root", root.string(), "--scores", s, "--out", out});
  expect_error(r, "frame b: score map");
  EXPECT_THAT(r.out, HasSubstr("has shape [1, 4], the frame's labels are 3x1"));
  const auto help = test::run_cli({"eval", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.out, HasSubstr("--compat"));
  EXPECT_THAT(help.out, Not(HasSubstr("--max-frames")));
}

}  // namespace
}  // namespace pixood
