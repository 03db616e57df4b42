// Evaluation state and reports: hand-computed figures, JSON/CSV/Markdown fields, plots, checkpoint replay, pipeline.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "core/half.h"
#include "eval/eval_state.h"
#include "eval/frame_pipeline.h"
#include "eval/plot.h"
#include "eval/report.h"
#include "io/visualize.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood::eval {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using F = std::vector<float>;

GroundTruth gt_of(int w, int h, std::vector<uint8_t> labels) { return {w, h, std::move(labels)}; }

// Pooled: positives 0.875, 0.75, 0.25; negatives 0.8125, 0.625, 0.125, 0.0625 (all exact in float16).
// AP = (1/3)(1 + 2/3 + 3/5) = 34/45, AUROC = 9/12, FPR95 = 2/4 (TPR first reaches 0.95 at 0.25).
RunState hand_state() {
  RunState s({"labels"}, true);
  std::vector<FramePixels> a, b;
  a.push_back(evaluate_frame_pixels(F{0.875f, 0.8125f, 0.75f, 0.125f, 0.5f}, gt_of(5, 1, {1, 0, 1, 0, 255}), "a", true));
  b.push_back(evaluate_frame_pixels(F{0.625f, 0.25f, 0.0625f}, gt_of(3, 1, {0, 1, 0}), "b", true));
  s.add_frame("a", "stamp-a", std::move(a));
  s.add_frame("b", "stamp-b", std::move(b));
  return s;
}

Report hand_report(const RunState& s, std::vector<Compat> compat) {
  Report r;
  r.compat = compat;
  r.dataset = {{"dataset", "folder"}, {"subset", "all"}, {"frames", 2}, {"root", "/x"}, {"layout", "test"},
               {"protocols", {{"labels", "as given"}}}};
  RunResult run;
  run.run = {"hand", "hand", "scores", "/scores", 0, "", nlohmann::json::object()};
  run.protocols.push_back(protocol_result(s, 0, compat));
  r.runs.push_back(run);
  return r;
}

TEST(EvalReport, HandComputedFiguresInJsonCsvAndMarkdown) {
  const RunState s = hand_state();
  const Report r = hand_report(s, {Compat::Exact, Compat::OodMetrics, Compat::Smiyc});
  const ProtocolResult& p = r.runs[0].protocols[0];
  EXPECT_DOUBLE_EQ(p.metrics[0].ap, 34.0 / 45.0);
  EXPECT_DOUBLE_EQ(p.metrics[0].auroc, 0.75);
  EXPECT_DOUBLE_EQ(p.metrics[0].fpr95, 0.5);
  EXPECT_EQ(p.counts.positives, 3u);
  EXPECT_EQ(p.counts.negatives, 4u);
  EXPECT_EQ(p.counts.void_pixels, 1u);
  ASSERT_EQ(p.rows.size(), 2u);
  EXPECT_DOUBLE_EQ(p.rows[0].ap, 0.5 * 1 + 0.5 * 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(p.rows[1].ap, 0.5);
  EXPECT_EQ(worst_frames(p.rows, 5), (std::vector<size_t>{1, 0}));

  const nlohmann::json j = report_json(r);
  ASSERT_EQ(j["runs"].size(), 1u);
  const nlohmann::json& e = j["runs"][0];
  EXPECT_DOUBLE_EQ(e["ap"].get<double>(), 34.0 / 45.0);
  EXPECT_DOUBLE_EQ(e["fpr95"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(e["auroc"].get<double>(), 0.75);
  EXPECT_EQ(e["compat"], "exact");
  EXPECT_EQ(e["protocol"], "labels");
  EXPECT_EQ(e["frames"], 2);
  EXPECT_EQ(e["pixels"]["positives"], 3);
  EXPECT_EQ(e["pixels"]["negatives"], 4);
  EXPECT_EQ(e["pixels"]["void"], 1);
  for (const char* c : {"exact", "ood_metrics", "smiyc"}) {
    ASSERT_TRUE(e["metrics"].contains(c)) << c;
    for (const char* k : {"ap", "fpr95", "auroc"}) {
      const double v = e["metrics"][c][k].get<double>();
      EXPECT_GE(v, 0.0);
      EXPECT_LE(v, 1.0);
    }
  }
  // ood_metrics: trapezoid AP from (0, 1) over (recall, precision) = (1/3, 1), (1/3, 1/2), (2/3, 2/3), (2/3, 1/2),
  // (1, 3/5), ...; FPR95 interpolated between (TPR 2/3, FPR 2/4) and (TPR 1, FPR 2/4).
  const double trap = (1.0 / 3) * (1 + 1) / 2 + (1.0 / 3) * (1.0 / 2 + 2.0 / 3) / 2 + (1.0 / 3) * (1.0 / 2 + 3.0 / 5) / 2;
  EXPECT_NEAR(e["metrics"]["ood_metrics"]["ap"].get<double>(), trap, 1e-12);
  EXPECT_NEAR(e["metrics"]["ood_metrics"]["fpr95"].get<double>(), 0.5, 1e-12);
  EXPECT_EQ(j["compat"], (nlohmann::json{"exact", "ood_metrics", "smiyc"}));

  const std::string csv = frames_csv(r);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 3);
  EXPECT_THAT(csv, HasSubstr("run,name,size,scoring,protocol,frame,positives,negatives,void,ap,fpr95,auroc\n"));
  EXPECT_THAT(csv, HasSubstr("hand,hand,,,labels,b,1,2,0,0.5,0.5,0.5\n"));

  const std::string md = report_markdown(r);
  EXPECT_THAT(md, HasSubstr("| Model | labels AP ↑ | labels FPR95 ↓ |"));
  EXPECT_THAT(md, HasSubstr("| hand | 75.56 | 50.00 |"));
  EXPECT_THAT(md, HasSubstr("## AP / FPR95 (smiyc)"));
}

TEST(EvalReport, PaperLayoutColumnsAndBold) {
  const RunState s = hand_state();
  Report r = hand_report(s, {Compat::Exact});
  RunResult second = r.runs[0];
  second.run = {"m-s896-lut", "m", "model", "m.pixood", 896, "lut", nlohmann::json::object()};
  second.protocols[0].metrics[0].ap = 0.9;
  second.protocols[0].metrics[0].fpr95 = 0.1;
  RunResult third = second;
  third.run.id = "m-s640-lut";
  third.run.size = 640;
  r.runs = {second, third};
  const std::string md = report_markdown(r);
  EXPECT_THAT(md, HasSubstr("| Model | 896 px AP ↑ | 896 px FPR95 ↓ | 640 px AP ↑ | 640 px FPR95 ↓ |"));
  EXPECT_THAT(md, HasSubstr("| m (lut) | 90.00 | 10.00 | 90.00 | 10.00 |"));
  RunResult other = second;
  other.run.name = "n";
  other.run.id = "n-s896-lut";
  other.protocols[0].metrics[0].ap = 0.5;
  r.runs = {second, other};
  const std::string md2 = report_markdown(r);
  EXPECT_THAT(md2, HasSubstr("| m (lut) | **90.00** | **10.00** |"));
  EXPECT_THAT(md2, HasSubstr("| n (lut) | 50.00 | **10.00** |"));  // a tie is bold in both rows
  // Numbers that differ beyond the printed digits read the same: both bold, or neither (not one of two equal).
  other.protocols[0].metrics[0].ap = 0.9000004;
  other.protocols[0].metrics[0].fpr95 = 0.1000003;
  r.runs = {second, other};
  const std::string md3 = report_markdown(r);
  EXPECT_THAT(md3, HasSubstr("| m (lut) | **90.00** | **10.00** |"));
  EXPECT_THAT(md3, HasSubstr("| n (lut) | **90.00** | **10.00** |"));
}

size_t count_color(const RawImage& img, std::array<uint8_t, 3> c) {
  size_t n = 0;
  for (size_t i = 0; i < img.samples.size(); i += 3)
    n += img.samples[i] == c[0] && img.samples[i + 1] == c[1] && img.samples[i + 2] == c[2];
  return n;
}

TEST(EvalReport, CurvesAndPlots) {
  const RunState s = hand_state();
  Report r = hand_report(s, {Compat::Exact});
  const Curve& roc = r.runs[0].protocols[0].roc;
  ASSERT_GE(roc.x.size(), 2u);
  EXPECT_EQ(roc.x.front(), 0.0);
  EXPECT_EQ(roc.y.front(), 0.0);
  EXPECT_EQ(roc.x.back(), 1.0);
  EXPECT_EQ(roc.y.back(), 1.0);
  const Curve& pr = r.runs[0].protocols[0].pr;
  EXPECT_EQ(pr.x.back(), 1.0);
  EXPECT_DOUBLE_EQ(pr.y.back(), 3.0 / 7.0);
  RunResult second = r.runs[0];
  second.run.id = second.run.name = "twin";
  second.protocols[0].pr = {{0, 1}, {0.2, 0.2}};
  second.protocols[0].roc = {{0, 1}, {0.5, 0.7}};
  r.runs.push_back(second);
  for (const RawImage& img : {pr_plot(r, "labels"), roc_plot(r, "labels")}) {
    EXPECT_EQ(img.width, 800);
    EXPECT_EQ(img.height, 600);
    EXPECT_EQ(img.channels, 3);
    EXPECT_GT(count_color(img, series_color(0)), 100u);
    EXPECT_GT(count_color(img, series_color(1)), 100u);
    EXPECT_GT(count_color(img, {0, 0, 0}), 1000u);  // frame, ticks and text
    const RawImage back = decode_image(encode_png(img), "plot");
    EXPECT_EQ(back.samples, img.samples);
  }
  PlotOptions tiny;
  tiny.width = 10;
  EXPECT_THROW(render_plot(tiny, {}), Error);
  EXPECT_EQ(text_width("ab", 2), 22);
}

TEST(EvalReport, DecimateKeepsEndsAndBoundsPoints) {
  std::vector<double> x, y;
  for (int i = 0; i <= 100000; ++i) {
    x.push_back(i / 100000.0);
    y.push_back(std::sqrt(i / 100000.0));
  }
  decimate(x, y, 1000);
  EXPECT_LE(x.size(), 2002u);
  EXPECT_GE(x.size(), 1000u);
  EXPECT_EQ(x.front(), 0.0);
  EXPECT_EQ(x.back(), 1.0);
  EXPECT_EQ(y.back(), 1.0);
}

std::vector<float> random_scores(std::mt19937& rng, size_t n) {
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<float> v(n);
  for (float& s : v) s = u(rng);
  return v;
}

TEST(EvalReport, CheckpointReplayIsBitIdentical) {
  for (bool smiyc : {false, true}) {
    test::TempDir tmp;
    std::mt19937 rng(7);
    RunState live({"road", "full"}, smiyc);
    std::vector<std::string> ids, stamps;
    const int w = 40, h = 30;
    std::vector<std::vector<float>> scores;
    std::vector<std::vector<uint8_t>> labels;
    for (int f = 0; f < 5; ++f) {
      ids.push_back("frame" + std::to_string(f));
      stamps.push_back("files of frame " + std::to_string(f));
      scores.push_back(random_scores(rng, w * h));
      std::vector<uint8_t> l(w * h);
      for (size_t i = 0; i < l.size(); ++i) l[i] = static_cast<uint8_t>(rng() % 5 == 0 ? 1 : rng() % 7 == 0 ? 255 : 0);
      labels.push_back(l);
    }
    for (int f = 0; f < 5; ++f) {
      std::vector<FramePixels> per;
      for (int k = 0; k < 2; ++k)
        per.push_back(evaluate_frame_pixels(scores[f], gt_of(w, h, labels[f]), ids[f], smiyc));
      live.add_frame(ids[f], stamps[f], std::move(per));
      if (f == 1 || f == 4) live.checkpoint(tmp.path().string());
    }
    RunState back({"road", "full"}, smiyc);
    std::string why;
    ASSERT_TRUE(back.restore(tmp.path().string(), ids, stamps, &why)) << why;
    ASSERT_EQ(back.frames_done(), 5u);
    for (size_t k = 0; k < 2; ++k) {
      for (Compat c : smiyc ? std::vector<Compat>{Compat::Exact, Compat::Smiyc, Compat::OodMetrics}
                            : std::vector<Compat>{Compat::Exact, Compat::OodMetrics}) {
        const PixelMetrics a = live.pixels(k).metrics(c), b = back.pixels(k).metrics(c);
        EXPECT_EQ(a.ap, b.ap) << smiyc;
        EXPECT_EQ(a.fpr95, b.fpr95);
        EXPECT_EQ(a.auroc, b.auroc);
        EXPECT_EQ(a.best_f1_threshold, b.best_f1_threshold);
        EXPECT_EQ(a.curve_points, b.curve_points);
      }
      ASSERT_EQ(back.rows(k).size(), 5u);
      EXPECT_EQ(back.rows(k)[3].ap, live.rows(k)[3].ap);
      EXPECT_EQ(back.rows(k)[3].counts.void_pixels, live.rows(k)[3].counts.void_pixels);
    }
    // The segment pass resumes the same way.
    const double thr = live.pixels(0).metrics(Compat::Exact).best_f1_threshold;
    live.start_segments({SegmentConfig::obstacle_track(thr), SegmentConfig::anomaly_track(thr)});
    for (int f = 0; f < 3; ++f) {
      std::vector<FrameSegments> seg;
      seg.push_back(evaluate_segments(scores[f], labels[f], h, w, live.segments(0).config(), ids[f]));
      seg.push_back(evaluate_segments(scores[f], labels[f], h, w, live.segments(1).config(), ids[f]));
      live.add_segments(ids[f], std::move(seg));
    }
    live.checkpoint(tmp.path().string());
    back.start_segments({SegmentConfig::obstacle_track(thr), SegmentConfig::anomaly_track(thr)});
    ASSERT_TRUE(back.restore_segments(tmp.path().string(), ids, &why)) << why;
    EXPECT_EQ(back.segment_frames_done(), 3u);
    EXPECT_EQ(back.segments(0).metrics().gt_instances, live.segments(0).metrics().gt_instances);
    EXPECT_EQ(back.segments(1).metrics().mean_f1, live.segments(1).metrics().mean_f1);

    // Other frames, other settings, a damaged chunk: refused with a reason, state left empty.
    std::vector<std::string> other = ids;
    other[3] = "elsewhere";
    RunState r2({"road", "full"}, smiyc);
    EXPECT_FALSE(r2.restore(tmp.path().string(), other, stamps, &why));
    EXPECT_THAT(why, HasSubstr("is not frame #3"));
    EXPECT_EQ(r2.frames_done(), 0u);
    RunState r3({"road", "full"}, !smiyc);
    EXPECT_FALSE(r3.restore(tmp.path().string(), ids, stamps, &why));
    EXPECT_THAT(why, HasSubstr("other SMIYC settings"));
    {
      std::fstream f(tmp / "pixels_000002.bin", std::ios::in | std::ios::out | std::ios::binary);
      f.seekp(40);
      f.put('\x5a');
    }
    EXPECT_FALSE(r2.restore(tmp.path().string(), ids, stamps, &why));
    EXPECT_THAT(why, HasSubstr("checksum"));
    // A frame whose files changed (its stamp differs): the chunks before it are kept, its chunk and every later
    // one (and the segment chunks) are deleted, and the replay says which frame.
    test::TempDir tmp2;
    RunState fresh({"road", "full"}, smiyc);
    for (int f = 0; f < 5; ++f) {
      std::vector<FramePixels> per;
      for (int k = 0; k < 2; ++k)
        per.push_back(evaluate_frame_pixels(scores[f], gt_of(w, h, labels[f]), ids[f], smiyc));
      fresh.add_frame(ids[f], stamps[f], std::move(per));
      if (f == 1 || f == 4) fresh.checkpoint(tmp2.path().string());
    }
    fresh.start_segments({SegmentConfig::obstacle_track(thr), SegmentConfig::anomaly_track(thr)});
    fresh.add_segments(ids[0], {evaluate_segments(scores[0], labels[0], h, w, fresh.segments(0).config(), ids[0]),
                                evaluate_segments(scores[0], labels[0], h, w, fresh.segments(1).config(), ids[0])});
    fresh.checkpoint(tmp2.path().string());
    ASSERT_TRUE(fs::exists(tmp2 / "segments_000001.bin"));
    std::vector<std::string> changed = stamps;
    changed[3] = "a replaced mask";
    RunState r4({"road", "full"}, smiyc);
    why.clear();
    ASSERT_TRUE(r4.restore(tmp2.path().string(), ids, changed, &why));
    EXPECT_THAT(why, HasSubstr("frame 'frame3' (#3): its files changed since it was evaluated; redoing from frame #2"));
    EXPECT_EQ(r4.frames_done(), 2u);
    EXPECT_TRUE(fs::exists(tmp2 / "pixels_000001.bin"));
    EXPECT_FALSE(fs::exists(tmp2 / "pixels_000002.bin"));
    EXPECT_FALSE(fs::exists(tmp2 / "segments_000001.bin"));
  }
}

TEST(EvalReport, FrameRowsNameNaNAndSizeErrors) {
  EXPECT_THROW(evaluate_frame_pixels(F{0.5f}, gt_of(2, 1, {0, 1}), "f", false), Error);
  try {
    evaluate_frame_pixels(F{0.5f, NAN}, gt_of(2, 1, {0, 1}), "frame_x", false);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("frame_x"));
  }
  const FramePixels none = evaluate_frame_pixels(F{0.5f, 0.25f}, gt_of(2, 1, {0, 0}), "neg", false);
  EXPECT_TRUE(std::isnan(none.row.ap));
  EXPECT_TRUE(std::isnan(none.row.fpr95));
}

TEST(EvalReport, OrderedPipelineKeepsOrderAndNamesFirstError) {
  for (int threads : {0, 1, 3}) {
    std::vector<size_t> seen;
    ordered_pipeline<size_t>(2, 40, threads, 4, [](size_t i) { return i * i; },
                             [&](size_t i, size_t& v) {
                               EXPECT_EQ(v, i * i);
                               seen.push_back(i);
                               return true;
                             });
    ASSERT_EQ(seen.size(), 38u);
    for (size_t k = 0; k < seen.size(); ++k) EXPECT_EQ(seen[k], k + 2);
    seen.clear();
    try {
      ordered_pipeline<size_t>(0, 40, threads, 4,
                               [](size_t i) -> size_t {
                                 if (i == 5 || i == 9) throw Error("bad frame " + std::to_string(i));
                                 return i;
                               },
                               [&](size_t i, size_t&) {
                                 seen.push_back(i);
                                 return true;
                               });
      ADD_FAILURE();
    } catch (const Error& e) {
      EXPECT_STREQ(e.what(), "bad frame 5");
    }
    EXPECT_EQ(seen.size(), 5u);
    seen.clear();
    ordered_pipeline<size_t>(0, 40, threads, 4, [](size_t i) { return i; },
                             [&](size_t i, size_t&) {
                               seen.push_back(i);
                               return i < 6;
                             });
    EXPECT_EQ(seen.size(), 7u);
  }
}

TEST(EvalReport, FrameOverlayPicture) {
  // 12x8, all void except a road band (rows 4..7, label 0) holding a 1-pixel object (label 1) at (6, 5).
  std::vector<uint8_t> labels(96, 255);
  for (int y = 4; y < 8; ++y)
    for (int x = 0; x < 12; ++x) labels[static_cast<size_t>(y * 12 + x)] = 0;
  labels[5 * 12 + 6] = 1;
  const GroundTruth gt = gt_of(12, 8, labels);
  std::vector<float> scores(96, 0.9f);  // above the threshold everywhere, void included
  scores[5 * 12 + 6] = 1.0f;
  const RawImage img = frame_overlay(Image{}, scores, gt, 0.5f);
  EXPECT_EQ(img.width, 480);  // 2 x 12 px, on a canvas wide enough for the legend
  EXPECT_GT(img.height, 8);
  auto px = [&](int x, int y) {
    const size_t i = static_cast<size_t>((y * img.width + x) * 3);
    return std::array<int, 3>{img.samples[i], img.samples[i + 1], img.samples[i + 2]};
  };
  // Void: gray, never painted and never tinted (the old blue tint over red read as magenta).
  const auto v = px(3, 1);
  EXPECT_EQ(v[0], v[1]);
  EXPECT_EQ(v[1], v[2]);
  // Evaluated pixels above the threshold: painted red.
  EXPECT_GT(px(1, 7)[0], 150);
  EXPECT_LT(px(1, 7)[2], 80);
  // The 1-pixel object keeps its own paint, and a 2-pixel green ring around it survives.
  EXPECT_NE(px(6, 5), (std::array<int, 3>{0, 255, 0}));
  for (const auto& [x, y] : std::vector<std::pair<int, int>>{{4, 5}, {8, 5}, {6, 3}, {6, 7}, {5, 4}})
    EXPECT_EQ(px(x, y), (std::array<int, 3>{0, 255, 0})) << x << "," << y;
  EXPECT_NE(px(3, 5), (std::array<int, 3>{0, 255, 0}));
  // Right half: the score map in the colour map (1.0 -> inferno's pale yellow), the ring drawn there too.
  EXPECT_EQ(px(12 + 0, 0), (std::array<int, 3>{score_color(0.9f)[0], score_color(0.9f)[1], score_color(0.9f)[2]}));
  EXPECT_EQ(px(12 + 4, 5), (std::array<int, 3>{0, 255, 0}));
  EXPECT_THROW(frame_overlay(Image{}, F{0.0f}, gt, 0.5f), Error);
}

TEST(EvalReport, ConstantScoreBaselineAndUnitsInTheReport) {
  const RunState s = hand_state();
  const Report r = hand_report(s, {Compat::Exact});
  const nlohmann::json j = report_json(r);
  EXPECT_DOUBLE_EQ(j["runs"][0]["constant_score"]["ap"].get<double>(), 3.0 / 7.0);  // 3 positives, 4 negatives
  EXPECT_DOUBLE_EQ(j["runs"][0]["constant_score"]["fpr95"].get<double>(), 1.0);
  EXPECT_THAT(j["units"].get<std::string>(), HasSubstr("fractions in [0, 1]"));
  const std::string md = report_markdown(r);
  EXPECT_THAT(md, HasSubstr("| *constant score* | 42.86 | 100.00 |"));
  EXPECT_THAT(md, HasSubstr("in %"));
  EXPECT_THAT(md, HasSubstr("| AP % | constant-score AP % | FPR95 % |"));
  EXPECT_THAT(md, HasSubstr("fractions in [0, 1]"));
}

TEST(EvalReport, StaleOverlaysAreRemoved) {
  test::TempDir tmp;
  RunResult rr;
  rr.run.id = "m-lut";
  ProtocolResult p;
  p.protocol = "road";
  p.worst = {{0, "overlays/m-lut/road/01_a.png"}};
  rr.protocols.push_back(p);
  const fs::path dir = tmp / "overlays" / "m-lut" / "road";
  fs::create_directories(dir);
  for (const char* f : {"01_a.png", "02_b.png", "03_c.png", "notes.txt"}) test::write_file(dir / f, {});
  remove_stale_overlays(tmp.path().string(), rr);
  EXPECT_TRUE(fs::exists(dir / "01_a.png"));
  EXPECT_FALSE(fs::exists(dir / "02_b.png"));  // left from a run with a larger --worst
  EXPECT_FALSE(fs::exists(dir / "03_c.png"));
  EXPECT_TRUE(fs::exists(dir / "notes.txt"));
}

TEST(EvalReport, WriteReportFiles) {
  test::TempDir tmp;
  const RunState s = hand_state();
  const Report r = hand_report(s, {Compat::Exact});
  write_report(tmp.path().string(), r);
  for (const char* f : {"report.json", "report.md", "frames.csv", "pr_labels.png", "roc_labels.png"})
    EXPECT_TRUE(fs::is_regular_file(tmp / f)) << f;
  std::ifstream in(tmp / "report.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_DOUBLE_EQ(j["runs"][0]["ap"].get<double>(), 34.0 / 45.0);
  const RawImage png = read_image((tmp / "roc_labels.png").string());
  EXPECT_EQ(png.width, 800);
  EXPECT_EQ(png.height, 600);
}

}  // namespace
}  // namespace pixood::eval
