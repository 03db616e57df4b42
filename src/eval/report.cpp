// Report writers: JSON with every figure and setting, the paper-style Markdown tables, per-frame CSV, curves and plots.
#include "eval/report.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <set>

#include "core/check.h"
#include "eval/plot.h"
#include "io/atomic_file.h"
#include "io/visualize.h"

namespace pixood::eval {

namespace fs = std::filesystem;

namespace {

constexpr size_t kBins = PixelAccumulator::kBins;

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

std::string pct(double v) { return std::isfinite(v) ? fmt::format("{:.2f}", 100.0 * v) : "n/a"; }

std::string csv_num(double v) { return std::isfinite(v) ? fmt::format("{:.9g}", v) : ""; }

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string md_cell(const std::string& s) {
  std::string out;
  for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
  return out;
}

nlohmann::json metrics_json(const PixelMetrics& m) {
  return {{"ap", num(m.ap)},
          {"fpr95", num(m.fpr95)},
          {"auroc", num(m.auroc)},
          {"tpr95_reached", m.tpr95_reached},
          {"fpr95_threshold", num(m.fpr95_threshold)},
          {"best_f1", num(m.best_f1)},
          {"best_f1_threshold", num(m.best_f1_threshold)},
          {"curve_points", m.curve_points},
          {"positives", m.positives},
          {"negatives", m.negatives}};
}

nlohmann::json segments_json(const ProtocolResult& p) {
  const SegmentMetrics& s = *p.segments;
  nlohmann::json f1 = nlohmann::json::array(), tp = nlohmann::json::array(), fn = nlohmann::json::array(),
                 fp = nlohmann::json::array(), tau = nlohmann::json::array();
  const auto thresholds = siou_thresholds();
  for (int i = 0; i < kSiouThresholds; ++i) {
    const auto k = static_cast<size_t>(i);
    tau.push_back(thresholds[k]);
    f1.push_back(num(s.f1[k]));
    tp.push_back(s.tp[k]);
    fn.push_back(s.fn[k]);
    fp.push_back(s.fp[k]);
  }
  return {{"track", p.track},
          {"threshold", p.segment_config.threshold},
          {"threshold_source", "best pixel F1 of the SMIYC PixBinaryClass curve"},
          {"min_segment_size", p.segment_config.min_segment_size},
          {"min_instance_size", p.segment_config.min_instance_size},
          {"siou_gt", num(s.siou_gt)},
          {"siou_pred", num(s.siou_pred)},
          {"ppv", num(s.ppv)},
          {"mean_f1", num(s.mean_f1)},
          {"siou_thresholds", tau},
          {"f1", f1},
          {"tp", tp},
          {"fn", fn},
          {"fp", fp},
          {"gt_instances", s.gt_instances},
          {"pred_segments", s.pred_segments},
          {"frames", s.frames}};
}

std::string row_label(const RunInfo& r) { return r.source == "model" ? fmt::format("{} ({})", r.name, r.scoring) : r.name; }

std::string series_label(const RunInfo& r) {
  return r.source == "model" ? fmt::format("{} {}px {}", r.name, r.size, r.scoring) : r.name;
}

std::string protocol_title(const std::string& p) {
  if (p == "road") return "Road Region";
  if (p == "full") return "Full Frame";
  return p;
}

const ProtocolResult* find_protocol(const RunResult& r, const std::string& protocol) {
  for (const ProtocolResult& p : r.protocols)
    if (p.protocol == protocol) return &p;
  return nullptr;
}

std::vector<std::string> protocols_of(const Report& report) {
  std::vector<std::string> out;
  for (const RunResult& r : report.runs)
    for (const ProtocolResult& p : r.protocols)
      if (std::find(out.begin(), out.end(), p.protocol) == out.end()) out.push_back(p.protocol);
  return out;
}

// Bolds the best value of each column (max for AP, min for FPR95) when more than one row has a value: every cell
// that reads the same as the best (two runs that differ beyond the printed digits tie, both bold).
void bold_best(std::vector<std::vector<double>>& values, std::vector<std::vector<std::string>>& cells,
               const std::vector<bool>& higher_is_better) {
  for (size_t c = 0; c < higher_is_better.size(); ++c) {
    size_t count = 0, best = 0;
    for (size_t r = 0; r < values.size(); ++r) {
      if (!std::isfinite(values[r][c])) continue;
      const bool better = higher_is_better[c] ? values[r][c] > values[best][c] : values[r][c] < values[best][c];
      if (count == 0 || better) best = r;
      ++count;
    }
    if (count < 2) continue;
    const std::string shown = cells[best][c];
    for (size_t r = 0; r < values.size(); ++r)
      if (std::isfinite(values[r][c]) && cells[r][c] == shown) cells[r][c] = "**" + cells[r][c] + "**";
  }
}

}  // namespace

double constant_score_ap(const PixelMetrics& m) {
  const uint64_t all = m.positives + m.negatives;
  return all ? static_cast<double>(m.positives) / static_cast<double>(all) : NAN;
}

Curve pr_curve(const PixelAccumulator& acc, size_t max_points) {
  Curve c;
  const auto P = static_cast<double>(acc.positives());
  if (P == 0) return c;
  uint64_t tp = 0, fp = 0;
  for (size_t k = kBins; k-- > 0;) {
    const uint64_t p = acc.count(true, static_cast<uint16_t>(k)), n = acc.count(false, static_cast<uint16_t>(k));
    if (p + n == 0) continue;
    tp += p;
    fp += n;
    if (c.x.empty()) {
      c.x.push_back(0);
      c.y.push_back(static_cast<double>(tp) / static_cast<double>(tp + fp));
    }
    c.x.push_back(static_cast<double>(tp) / P);
    c.y.push_back(static_cast<double>(tp) / static_cast<double>(tp + fp));
  }
  decimate(c.x, c.y, max_points);
  return c;
}

Curve roc_curve(const PixelAccumulator& acc, size_t max_points) {
  Curve c;
  const auto P = static_cast<double>(acc.positives()), N = static_cast<double>(acc.negatives());
  if (P == 0 || N == 0) return c;
  c.x.push_back(0);
  c.y.push_back(0);
  uint64_t tp = 0, fp = 0;
  for (size_t k = kBins; k-- > 0;) {
    const uint64_t p = acc.count(true, static_cast<uint16_t>(k)), n = acc.count(false, static_cast<uint16_t>(k));
    if (p + n == 0) continue;
    tp += p;
    fp += n;
    c.x.push_back(static_cast<double>(fp) / N);
    c.y.push_back(static_cast<double>(tp) / P);
  }
  decimate(c.x, c.y, max_points);
  return c;
}

ProtocolResult protocol_result(const RunState& state, size_t k, std::span<const Compat> compat,
                               const std::string& track) {
  ProtocolResult r;
  r.protocol = state.protocols().at(k);
  r.rows = state.rows(k);
  r.frames = static_cast<int64_t>(r.rows.size());
  for (const FrameRow& row : r.rows) {
    r.counts.negatives += row.counts.negatives;
    r.counts.positives += row.counts.positives;
    r.counts.void_pixels += row.counts.void_pixels;
  }
  for (Compat c : compat) r.metrics.push_back(state.pixels(k).metrics(c));
  r.pr = pr_curve(state.pixels(k));
  r.roc = roc_curve(state.pixels(k));
  if (state.segments_started()) {
    r.segments = state.segments(k).metrics();
    r.segment_config = state.segments(k).config();
    r.track = track;
  }
  return r;
}

std::vector<size_t> worst_frames(std::span<const FrameRow> rows, size_t n) {
  std::vector<size_t> idx(rows.size());
  std::iota(idx.begin(), idx.end(), size_t{0});
  auto fpr_desc = [](double a, double b) {  // defined values first, higher first
    if (std::isfinite(a) != std::isfinite(b)) return std::isfinite(a);
    return std::isfinite(a) && a > b;
  };
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) {
    const FrameRow &ra = rows[a], &rb = rows[b];
    const bool fa = std::isfinite(ra.ap), fb = std::isfinite(rb.ap);
    if (fa != fb) return fa;
    if (fa && ra.ap != rb.ap) return ra.ap < rb.ap;
    return fpr_desc(ra.fpr95, rb.fpr95);
  });
  if (idx.size() > n) idx.resize(n);
  return idx;
}

nlohmann::json report_json(const Report& report) {
  nlohmann::json j;
  j["tool"] = "pixood eval";
  j["settings"] = report.settings;
  j["dataset"] = report.dataset;
  nlohmann::json compat = nlohmann::json::array();
  for (Compat c : report.compat) compat.push_back(compat_name(c));
  j["compat"] = compat;
  j["seconds"] = report.seconds;
  j["units"] = "ap, fpr95, auroc and constant_score here and in frames.csv are fractions in [0, 1]; report.md "
               "shows them in %";
  nlohmann::json runs = nlohmann::json::array();
  for (const RunResult& rr : report.runs) {
    for (const ProtocolResult& p : rr.protocols) {
      nlohmann::json e;
      e["id"] = rr.run.id;
      e["name"] = rr.run.name;
      e["source"] = rr.run.source;
      e["path"] = rr.run.path;
      if (rr.run.source == "model") {
        e["size"] = rr.run.size;
        e["scoring"] = rr.run.scoring;
      }
      e["details"] = rr.run.details;
      e["protocol"] = p.protocol;
      e["frames"] = p.frames;
      e["pixels"] = {{"negatives", p.counts.negatives},
                     {"positives", p.counts.positives},
                     {"void", p.counts.void_pixels}};
      const PixelMetrics& head = p.metrics.at(0);
      e["compat"] = compat_name(head.compat);
      e["ap"] = num(head.ap);
      e["fpr95"] = num(head.fpr95);
      e["auroc"] = num(head.auroc);
      e["constant_score"] = {{"ap", num(constant_score_ap(head))},
                             {"fpr95", 1.0},
                             {"auroc", 0.5},
                             {"definition", "a score equal on every pixel: AP = the positive rate, the floor a "
                                            "useful method must clear"}};
      nlohmann::json all = nlohmann::json::object();
      for (const PixelMetrics& m : p.metrics) all[std::string(compat_name(m.compat))] = metrics_json(m);
      e["metrics"] = all;
      if (p.segments) e["segments"] = segments_json(p);
      nlohmann::json worst = nlohmann::json::array();
      for (const WorstFrame& w : p.worst) {
        const FrameRow& row = p.rows.at(w.row);
        worst.push_back({{"frame", row.frame}, {"ap", num(row.ap)}, {"fpr95", num(row.fpr95)}, {"overlay", w.overlay}});
      }
      e["worst_frames"] = worst;
      runs.push_back(e);
    }
  }
  j["runs"] = runs;
  return j;
}

std::string report_markdown(const Report& report) {
  PIXOOD_CHECK(!report.compat.empty(), "report without a compat mode");
  std::string md;
  const nlohmann::json& d = report.dataset;
  md += fmt::format("# pixood eval: {} ({})\n\n", d.value("dataset", "?"), d.value("subset", "?"));
  md += fmt::format("{} frames from `{}` ({}).", d.value("frames", 0), d.value("root", "?"), d.value("layout", "?"));
  if (d.value("unlabeled_images", 0) > 0)
    md += fmt::format(" {} images without labels were not evaluated.", d.value("unlabeled_images", 0));
  md += " AP, FPR95 and AUROC are over the pooled pixels of all frames, in % (report.json and frames.csv hold the "
        "same figures as fractions in [0, 1]). *Constant score* is the floor: a map equal on every pixel has AP = "
        "the share of positive pixels and FPR95 = 100 %.\n\n";
  const std::vector<std::string> protocols = protocols_of(report);
  for (const std::string& p : protocols)
    if (d.contains("protocols") && d["protocols"].contains(p))
      md += fmt::format("- **{}**: {}\n", p, d["protocols"][p].get<std::string>());
  md += "\n";

  // Headline table: rows = (name, scoring), column groups = (protocol, size), like the paper's Tables 1-2.
  std::vector<std::string> rows;
  std::vector<std::pair<std::string, int>> groups;
  std::map<std::pair<std::string, std::pair<std::string, int>>, const ProtocolResult*> cell;
  std::set<int> sizes;
  for (const RunResult& r : report.runs) sizes.insert(r.run.size);
  for (const RunResult& r : report.runs) {
    const std::string row = row_label(r.run);
    if (std::find(rows.begin(), rows.end(), row) == rows.end()) rows.push_back(row);
    for (const ProtocolResult& p : r.protocols) {
      const std::pair<std::string, int> g{p.protocol, r.run.size};
      if (std::find(groups.begin(), groups.end(), g) == groups.end()) groups.push_back(g);
      cell[{row, g}] = &p;
    }
  }
  auto group_title = [&](const std::pair<std::string, int>& g) {
    if (sizes.size() < 2) return protocol_title(g.first);
    if (protocols.size() < 2) return fmt::format("{} px", g.second);
    return fmt::format("{} @ {} px", protocol_title(g.first), g.second);
  };
  for (size_t ci = 0; ci < report.compat.size(); ++ci) {
    md += fmt::format("## AP / FPR95 ({})\n\n| Model |", compat_name(report.compat[ci]));
    for (const auto& g : groups) md += fmt::format(" {0} AP ↑ | {0} FPR95 ↓ |", group_title(g));
    md += "\n|---|";
    for (size_t g = 0; g < groups.size(); ++g) md += "---:|---:|";
    md += "\n";
    std::vector<std::vector<double>> values;
    std::vector<std::vector<std::string>> cells;
    for (const std::string& row : rows) {
      std::vector<double> v;
      std::vector<std::string> c;
      for (const auto& g : groups) {
        const auto it = cell.find({row, g});
        const double ap = it == cell.end() ? NAN : it->second->metrics.at(ci).ap;
        const double fpr = it == cell.end() ? NAN : it->second->metrics.at(ci).fpr95;
        v.insert(v.end(), {ap, fpr});
        c.insert(c.end(), {pct(ap), pct(fpr)});
      }
      values.push_back(v);
      cells.push_back(c);
    }
    std::vector<bool> higher;
    for (size_t g = 0; g < groups.size(); ++g) higher.insert(higher.end(), {true, false});
    bold_best(values, cells, higher);
    for (size_t r = 0; r < rows.size(); ++r) {
      md += "| " + md_cell(rows[r]) + " |";
      for (const std::string& c : cells[r]) md += " " + c + " |";
      md += "\n";
    }
    md += "| *constant score* |";
    for (const auto& g : groups) {
      const ProtocolResult* any = nullptr;
      for (const std::string& row : rows)
        if (const auto it = cell.find({row, g}); it != cell.end() && !any) any = it->second;
      md += any ? fmt::format(" {} | {} |", pct(constant_score_ap(any->metrics.at(ci))), pct(1.0)) : " | |";
    }
    md += "\n\n";
  }

  bool any_segments = false;
  for (const RunResult& r : report.runs)
    for (const ProtocolResult& p : r.protocols) any_segments |= p.segments.has_value();
  md += "## Every run\n\n| run | protocol | frames | compat | AP % | constant-score AP % | FPR95 % | AUROC % | "
        "positives | negatives | void |";
  md += any_segments ? " sIoU gt % | PPV % | mean F1 % |\n" : "\n";
  md += "|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|";
  md += any_segments ? "---:|---:|---:|\n" : "\n";
  for (const RunResult& r : report.runs)
    for (const ProtocolResult& p : r.protocols)
      for (const PixelMetrics& m : p.metrics) {
        md += fmt::format("| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |", md_cell(r.run.id), p.protocol,
                          p.frames, compat_name(m.compat), pct(m.ap), pct(constant_score_ap(m)), pct(m.fpr95),
                          pct(m.auroc), p.counts.positives, p.counts.negatives, p.counts.void_pixels);
        if (any_segments) {
          if (p.segments) md += fmt::format(" {} | {} | {} |", pct(p.segments->siou_gt), pct(p.segments->ppv),
                                            pct(p.segments->mean_f1));
          else md += " | | |";
        }
        md += "\n";
      }
  md += "\n";
  if (any_segments) {
    md += "Segment metrics (SMIYC SegEval): binary prediction at the best-F1 threshold of the PixBinaryClass curve;\n";
    for (const RunResult& r : report.runs)
      for (const ProtocolResult& p : r.protocols)
        if (p.segments)
          md += fmt::format("- {} / {}: {} track, threshold {:.6g}, segments < {} px dropped, instances < {} px "
                            "void; {} GT instances, {} predicted segments\n",
                            r.run.id, p.protocol, p.track, p.segment_config.threshold,
                            p.segment_config.min_segment_size, p.segment_config.min_instance_size,
                            p.segments->gt_instances, p.segments->pred_segments);
    md += "\n";
  }
  md += "## Files\n\n- `report.json`: every figure and setting (metrics as fractions in [0, 1])\n- `frames.csv`: "
        "per-frame AP, FPR95, AUROC (fractions in [0, 1]) and pixel counts\n";
  for (const std::string& p : protocols)
    md += fmt::format("- `pr_{0}.png`, `roc_{0}.png`: curves of the {0} protocol, one per run\n", p);
  bool any_overlay = false;
  for (const RunResult& r : report.runs)
    for (const ProtocolResult& p : r.protocols) any_overlay |= !p.worst.empty();
  if (any_overlay) {
    md += "\n## Worst frames (per-frame AP, then FPR95, in %)\n\nLeft: evaluated pixels scoring above the run's "
          "TPR-95 % threshold painted red to yellow, void (not evaluated) pixels dark gray; right: the score map "
          "(inferno colour map, 0 to 1); a green ring around each ground-truth object on both; colour bars below.\n\n";
    for (const RunResult& r : report.runs)
      for (const ProtocolResult& p : r.protocols) {
        if (p.worst.empty()) continue;
        md += fmt::format("- {} / {}:\n", r.run.id, p.protocol);
        for (const WorstFrame& w : p.worst) {
          const FrameRow& row = p.rows.at(w.row);
          md += fmt::format("  - [{}]({}): AP {}, FPR95 {}\n", md_cell(row.frame), w.overlay, pct(row.ap),
                            pct(row.fpr95));
        }
      }
  }
  return md;
}

std::string frames_csv(const Report& report) {
  std::string s = "run,name,size,scoring,protocol,frame,positives,negatives,void,ap,fpr95,auroc\n";
  for (const RunResult& r : report.runs)
    for (const ProtocolResult& p : r.protocols)
      for (const FrameRow& row : p.rows)
        s += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", csv_field(r.run.id), csv_field(r.run.name),
                         r.run.source == "model" ? std::to_string(r.run.size) : "", r.run.scoring, p.protocol,
                         csv_field(row.frame), row.counts.positives, row.counts.negatives, row.counts.void_pixels,
                         csv_num(row.ap), csv_num(row.fpr95), csv_num(row.auroc));
  return s;
}

RawImage pr_plot(const Report& report, const std::string& protocol) {
  PlotOptions o;
  o.title = fmt::format("Precision-recall, {} ({} protocol)", report.dataset.value("dataset", "?"), protocol);
  o.x_label = "recall (TPR)";
  o.y_label = "precision";
  o.legend = LegendCorner::BottomLeft;
  std::vector<PlotSeries> series;
  for (const RunResult& r : report.runs)
    if (const ProtocolResult* p = find_protocol(r, protocol))
      series.push_back({fmt::format("{}  AP {}", series_label(r.run), pct(p->metrics.at(0).ap)), p->pr.x, p->pr.y});
  return render_plot(o, series);
}

RawImage roc_plot(const Report& report, const std::string& protocol) {
  PlotOptions o;
  o.title = fmt::format("ROC, {} ({} protocol)", report.dataset.value("dataset", "?"), protocol);
  o.x_label = "false positive rate";
  o.y_label = "true positive rate";
  o.y_marker = 0.95;
  o.legend = LegendCorner::BottomRight;
  std::vector<PlotSeries> series;
  for (const RunResult& r : report.runs)
    if (const ProtocolResult* p = find_protocol(r, protocol))
      series.push_back({fmt::format("{}  FPR95 {}", series_label(r.run), pct(p->metrics.at(0).fpr95)), p->roc.x,
                        p->roc.y});
  return render_plot(o, series);
}

void remove_stale_overlays(const std::string& report_dir, const RunResult& result) {
  std::error_code ec;
  for (const ProtocolResult& p : result.protocols) {
    const fs::path dir = fs::path(report_dir) / "overlays" / result.run.id / p.protocol;
    if (!fs::is_directory(dir, ec)) continue;
    std::set<std::string> keep;
    for (const WorstFrame& w : p.worst) keep.insert((fs::path(report_dir) / w.overlay).lexically_normal().string());
    for (const auto& e : fs::directory_iterator(dir, ec))
      if (e.is_regular_file() && e.path().extension() == ".png" && !keep.count(e.path().lexically_normal().string()))
        fs::remove(e.path(), ec);
  }
}

void write_report(const std::string& dir, const Report& report) {
  fs::create_directories(dir);
  auto write_text = [&](const std::string& name, const std::string& text) {
    write_file_atomic((fs::path(dir) / name).string(), text);
  };
  write_text("report.json", report_json(report).dump(2) + "\n");
  write_text("report.md", report_markdown(report));
  write_text("frames.csv", frames_csv(report));
  for (const std::string& p : protocols_of(report)) {
    write_png((fs::path(dir) / ("pr_" + p + ".png")).string(), pr_plot(report, p));
    write_png((fs::path(dir) / ("roc_" + p + ".png")).string(), roc_plot(report, p));
  }
}

std::vector<uint8_t> outline_ring(const GroundTruth& gt, int thickness) {
  const int w = gt.width, h = gt.height;
  const size_t n = static_cast<size_t>(w) * static_cast<size_t>(h);
  // Dilate the positives by `thickness` (a square, separably); the ring is the dilation minus the positives,
  // so the object itself stays visible inside it however small it is.
  std::vector<uint8_t> rows(n, 0), ring(n, 0);
  for (int y = 0; y < h; ++y) {
    int last = -1 - thickness;  // the nearest positive at or left of x
    for (int x = 0; x < w; ++x) {
      if (gt.labels[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] == kPositive) last = x;
      if (x - last <= thickness) rows[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] = 1;
    }
    last = w + thickness;
    for (int x = w - 1; x >= 0; --x) {
      if (gt.labels[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] == kPositive) last = x;
      if (last - x <= thickness) rows[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] = 1;
    }
  }
  for (int x = 0; x < w; ++x) {
    int last = -1 - thickness;
    for (int y = 0; y < h; ++y) {
      if (rows[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)]) last = y;
      if (y - last <= thickness) ring[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] = 1;
    }
    last = h + thickness;
    for (int y = h - 1; y >= 0; --y) {
      if (rows[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)]) last = y;
      if (last - y <= thickness) ring[static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x)] = 1;
    }
  }
  for (size_t i = 0; i < n; ++i)
    if (gt.labels[i] == kPositive) ring[i] = 0;
  return ring;
}

RawImage frame_overlay(const Image& image, std::span<const float> scores, const GroundTruth& gt, float threshold) {
  const int w = gt.width, h = gt.height;
  const size_t n = static_cast<size_t>(w) * static_cast<size_t>(h);
  PIXOOD_CHECK(scores.size() == n && gt.labels.size() == n, "overlay: {} scores, {} labels for {}x{}", scores.size(),
               gt.labels.size(), w, h);
  const bool has_image = image.planes.size() == 3 * n && image.width == w && image.height == h;
  const std::vector<uint8_t> ring = outline_ring(gt, std::max(2, w / 512));
  constexpr Rgb kRing = {0, 255, 0};
  RawImage top;
  top.width = 2 * w;
  top.height = h;
  top.channels = 3;
  top.bit_depth = 8;
  top.samples.resize(static_cast<size_t>(top.width) * static_cast<size_t>(h) * 3);
  for (size_t i = 0; i < n; ++i) {
    const size_t y = i / static_cast<size_t>(w), x = i % static_cast<size_t>(w);
    uint16_t* left = &top.samples[(y * static_cast<size_t>(top.width) + x) * 3];
    uint16_t* right = left + static_cast<size_t>(w) * 3;
    float rgb[3];
    for (size_t c = 0; c < 3; ++c) rgb[c] = has_image ? std::clamp(image.planes[c * n + i], 0.0f, 1.0f) : 0.6f;
    Rgb px;
    if (gt.labels[i] == kVoid) {
      // Not evaluated: a dark gray picture, never painted (no tint that mixes with the paint).
      const float g = (0.299f * rgb[0] + 0.587f * rgb[1] + 0.114f * rgb[2]) * 0.35f;
      px.fill(static_cast<uint8_t>(std::lround(g * 255.0f)));
    } else {
      for (size_t c = 0; c < 3; ++c) px[c] = static_cast<uint8_t>(std::lround(rgb[c] * 0.5f * 255.0f));
      if (scores[i] > threshold) {
        const Rgb hot = hot_color(scores[i], threshold);
        for (size_t c = 0; c < 3; ++c) px[c] = static_cast<uint8_t>(std::lround(0.25f * px[c] + 0.75f * hot[c]));
      }
    }
    const Rgb map = score_color(scores[i]);
    for (size_t c = 0; c < 3; ++c) {
      left[c] = ring[i] ? kRing[c] : px[c];
      right[c] = ring[i] ? kRing[c] : map[c];
    }
  }
  Footer f(std::max(top.width, 480));
  f.colour_bar([&](float v) { return threshold_paint(v, threshold); }, threshold, fmt::format("threshold {:.4g}", threshold),
               "left: the image, painted where the score exceeds the run's threshold at TPR 95 %");
  f.colour_bar(score_color, threshold, "", "right: the anomaly score");
  f.swatches({{kRing, "ground-truth anomaly (a ring around each object)"},
              {{60, 60, 60}, "void: not evaluated by this protocol (gray, never painted)"}});
  return f.below(top);
}

}  // namespace pixood::eval
