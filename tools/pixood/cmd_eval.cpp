// `pixood eval`: the options of the benchmark evaluation; the work is the library's eval::run_eval.
#include <fmt/format.h>

#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "eval/dataset_protocol.h"
#include "eval/run_eval.h"
#include "progress.h"

namespace pixood::cli {

namespace {

// The flags whose text forms are parsed into EvalOptions in the callback (lists by pixood::split_list).
struct EvalText {
  std::string protocol, sizes, scoring = "lut", compat = "exact", track, mask_map;
};

// Flag text → typed options, each error naming its flag; then the checks that need the dataset's definition, in
// the flags' words, before any work.
void parse_eval_text(const EvalText& t, eval::EvalOptions& a) {
  const auto flag = [](std::string_view name, auto parse) {
    try {
      return parse();
    } catch (const Error& e) {
      fail("{}: {}", name, e.what());
    }
  };
  if (!t.protocol.empty()) a.protocols = split_list(t.protocol, "--protocol");
  if (!t.sizes.empty()) a.sizes = parse_number_list<int>(t.sizes, "--sizes", 1);
  a.scorings = parse_list(t.scoring, "--scoring", parse_scoring);
  a.compat = parse_list(t.compat, "--compat", eval::parse_compat);
  if (!t.track.empty()) a.track = flag("--track", [&] { return eval::parse_track(t.track); });
  if (!t.mask_map.empty()) a.mask_map = flag("--mask-map", [&] { return eval::MaskMap::parse(t.mask_map); });
  const eval::DatasetProtocol& dataset = eval::find_dataset(a.dataset);
  eval::EvalDatasetOptions d;
  d.roi_path = a.roi, d.mask_map = a.mask_map, d.mask_suffix = a.mask_suffix, d.laf_root = a.laf_root;
  eval::check_dataset_inputs(dataset, d, {"--roi", "--mask-map", "--mask-suffix", "--laf-root"});
  eval::check_protocols(dataset, a.protocols, "--protocol");
  if (a.track && !a.segments) fail("--track needs --segments");
}

void run_eval_command(const eval::EvalOptions& a, const std::vector<std::string>& model_only_given) {
  if (a.models.empty() && a.scores.empty()) fail("give --model M.pixood or --scores DIR");
  if (!a.models.empty() && !a.scores.empty())
    fail("--scores and --model are exclusive: evaluate saved maps or run a model, not both");
  if (!a.scores.empty())
    for (const std::string& o : model_only_given) fail("{} applies to --model runs only", o);
  const size_t sources = a.models.empty() ? a.scores.size() : a.models.size();
  if (!a.names.empty() && a.names.size() != sources)
    fail("--name: {} name(s) for {} source(s)", a.names.size(), sources);
  eval::EvalOptions o = a;
  PhaseProgress bars;
  o.progress = bars.callback();
  o.log = [&](const std::string& message) {
    bars.finish();
    fmt::print(stderr, "{}\n", message);
  };
  const eval::EvalSummary r = eval::run_eval(o);
  bars.finish();
  if (r.stopped) {
    fmt::print("stopped after {} frame(s) (--max-frames); state saved under {}, rerun to continue\n", r.stopped_after,
               r.state);
    return;
  }
  fmt::print("{} frame(s) of {} ({}), {} run(s) -> {}\n", r.frames, a.dataset, r.subset, r.runs, r.report);
  for (const eval::EvalRow& row : r.rows)
    fmt::print("  {:<28} {:<7} AP {:6.2f}  FPR95 {:6.2f}  AUROC {:6.2f}  ({}; a constant score: AP {:.2f})\n", row.run,
               row.protocol, 100 * row.ap, 100 * row.fpr95, 100 * row.auroc, row.compat, 100 * row.constant_ap);
}

}  // namespace

void add_eval_command(CLI::App& app) {
  auto a = std::make_shared<eval::EvalOptions>();
  auto text = std::make_shared<EvalText>();
  auto model_only = std::make_shared<std::vector<std::string>>();
  auto* cmd = app.add_subcommand(
      "eval", "Evaluate a model (or saved NAME.anomaly.npy maps) on LostAndFound, Fishyscapes LaF, SMIYC RoadAnomaly21 / "
              "RoadObstacle21, OSDaR-AR or a folder: AP, FPR95, AUROC (+ SMIYC segment metrics), report folder");
  std::string datasets;
  for (const std::string& n : eval::dataset_names()) datasets += (datasets.empty() ? "" : " | ") + n;
  cmd->add_option("--dataset", a->dataset, datasets)->required();
  cmd->add_option("--root", a->root, "The dataset's root folder (its real layout, see docs/eval.md)")->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--protocol", text->protocol,
                  "Comma-separated protocols: laf road,full; osdar_ar full; the others labels (default: the first)");
  cmd->add_option("--subset,--split", a->subset,
                  "laf: test (default), testValid, testNoKnown, train, trainValid; fs_laf: the labels/ subfolder (val); "
                  "ro21: all, test, validation, noNight, night, snowstorm");
  cmd->add_option("-m,--model", a->models, "A .pixood model (repeat for several models)")->check(CLI::ExistingFile);
  cmd->add_option("--scores", a->scores, "A folder of NAME.anomaly.npy maps (repeat for several methods)")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--name", a->names, "Row names of the sources, in order (default: file / folder names)");
  cmd->add_option("--sizes,--size", text->sizes, "Comma-separated resolution labels S to sweep (default: the model's)");
  cmd->add_option("--scoring", text->scoring, "Comma-separated scoring variants to sweep: lut, exact, baseline");
  add_classes_option(cmd, a->classes);
  add_backend_option(cmd, a->backend);
  add_precision_option(cmd, a->precision);
  cmd->add_option("--compat", text->compat,
                  "Comma-separated metric computations: exact (default; sklearn / Fishyscapes), smiyc (the SMIYC "
                  "leaderboard code), ood_metrics (the ood_metrics package); the first fills the headline table");
  cmd->add_flag("--segments", a->segments, "Also the SMIYC segment metrics (sIoU, PPV, mean F1)");
  cmd->add_option("--track", text->track,
                  "Segment size filters: anomaly (500/100 px) or obstacle (50/10 px); default from the dataset");
  cmd->add_option("--roi", a->roi, "laf full: ROI mask (e.g. SMIYC's LAF_roi_2048.png); default: derived from labels")
      ->check(CLI::ExistingFile);
  cmd->add_option("--mask-map", text->mask_map,
                  "osdar_ar / folder: mask value -> class, e.g. 0:0,255:1,128:255 ('*' = other values)");
  cmd->add_option("--mask-suffix", a->mask_suffix, "folder: masks/<rel>/<stem><suffix>.png");
  cmd->add_option("--laf-root", a->laf_root, "fs_laf: a LostAndFound root holding the images")
      ->check(CLI::ExistingDirectory);
  add_number_option(cmd, "--worst", a->worst, "Overlays of the N worst frames per run and protocol (default 5)", 0,
                    1000);
  add_threads_option(cmd, a->threads);
  cmd->add_option("-o,--out,--output", a->out, "Report folder (default eval-out); state/ inside it makes reruns resume");
  cmd->add_flag("--keep-maps", a->keep_maps, "With --model --segments: keep the cached maps under state/");
  add_number_option(cmd, "--max-frames", a->max_frames, "Stop after N frames (state saved)", 0)->group("");
  cmd->callback([a, text, cmd, model_only] {
    for (const char* o : {"--sizes", "--scoring", "--classes", "--backend", "--precision"})
      if (cmd->count(o) > 0) model_only->push_back(o);
    if (a->max_frames != -1 && a->max_frames <= 0) fail("--max-frames: {} is not positive", a->max_frames);
    check_output_folder(a->out, "--out");
    parse_eval_text(*text, *a);
    if (checks_only()) return;
    run_eval_command(*a, *model_only);
  });
}

}  // namespace pixood::cli
