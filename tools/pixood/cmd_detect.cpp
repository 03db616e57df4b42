// `pixood detect`: anomaly maps, overlays and class maps for one image or a folder tree (run/detect_folder.h).
#include <fmt/format.h>

#include <memory>

#include "cli_util.h"
#include "commands.h"
#include "pixood/detector.h"
#include "progress.h"
#include "run/detect_folder.h"

namespace pixood::cli {

namespace {

struct DetectArgs {
  std::string model, input, output = "detect-out";
  DetectorOptions options;
  float threshold = -1;
  bool save_classes = false, save_heatmap = false, keep_going = false;
};

void run_detect(const DetectArgs& a) {
  DetectorOptions opt = a.options;
  opt.class_map = true;  // the overlay's scoring region
  Detector det = Detector::open(a.model, opt);
  run::DetectFolderOptions o;
  o.input = a.input;
  o.output = a.output;
  o.threshold = a.threshold;
  o.save_heatmap = a.save_heatmap;
  o.save_classes = a.save_classes;
  o.keep_going = a.keep_going;
  o.settings = {{"model", run::file_identity(a.model)}, {"scoring", name(opt.scoring)},
                {"classes", opt.classes.text()}, {"backend", name(opt.backend)},
                {"precision", name(opt.precision)}, {"size", opt.label}};
  std::unique_ptr<Progress> progress;
  o.progress = [&](int64_t done, int64_t total, const std::string& frame) {
    if (!progress) progress = std::make_unique<Progress>("detect", total);
    progress->tick(done, frame);
  };
  const run::DetectFolderResult r = run::detect_folder(det, o);
  if (progress) progress->finish();
  StageSeries series;
  for (const StageTimes& t : r.times) series.add(t);
  if (r.run.settings_changed) fmt::print("{}: an earlier run had other settings; every frame was redone\n", a.output);
  fmt::print("{} image(s) -> {} ({} computed, {} already done; threshold {:.3f}, scoring {}, classes {})\n",
             r.listing.items.size(), a.output, r.run.processed, r.run.reused, r.threshold, name(opt.scoring),
             join_ints(det.classes()));
  if (r.listing.excluded > 0)
    fmt::print("{} path(s) below the output folder or named like outputs were not read as inputs\n", r.listing.excluded);
  if (!r.times.empty()) fmt::print("{}\n", series.summary());
  if (!r.run.failed.empty()) {
    fmt::print(stderr, "{} file(s) failed and were skipped (--keep-going):\n", r.run.failed.size());
    for (const run::FailedFrame& f : r.run.failed) fmt::print(stderr, "  {}: {}\n", f.path, f.message);
    fail("{} of {} file(s) failed; rerun after fixing them (finished frames are kept and skipped)",
         r.run.failed.size(), r.listing.items.size() + r.listing.unsupported.size());
  }
}

}  // namespace

void add_detect_command(CLI::App& app) {
  auto a = std::make_shared<DetectArgs>();
  auto* cmd = app.add_subcommand(
      "detect", "Anomaly maps (NAME.anomaly.npy) and overlays (NAME.overlay.png) for an image or a folder tree");
  cmd->add_option("--model", a->model, "Model file (.pixood)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--input", a->input,
                  "An image (PNG/JPEG) or a folder, searched recursively; outputs mirror its subfolders")
      ->required()
      ->check(CLI::ExistingPath);
  cmd->add_option("--output", a->output,
                  "Output folder (default detect-out, created if missing); a rerun skips the frames it finished");
  cmd->add_option("--size", a->options.label, "Resolution label S (default: the model's)")->check(positive());
  add_scoring_option(cmd, a->options.scoring);
  add_classes_option(cmd, a->options.classes);
  cmd->add_option("--threshold", a->threshold, "Overlay threshold on the anomaly score (default: the model's)")
      ->check(between(0, 1));
  cmd->add_flag("--save-classes", a->save_classes,
                "Also write NAME.classes.png (arg-max class, Cityscapes/RailSem19 colours by name, with a legend)");
  cmd->add_flag("--save-heatmap", a->save_heatmap,
                "Also write NAME.heatmap.png (the anomaly map in a colour map, with a colour bar)");
  cmd->add_flag("--keep-going", a->keep_going,
                "Skip files that fail (unreadable, unsupported format), list them at the end and exit 1");
  add_backend_option(cmd, a->options.backend);
  add_precision_option(cmd, a->options.precision);
  cmd->add_option("--threads", a->options.threads, "Threads (default: all cores)")->check(non_negative());
  cmd->callback([a] {
    check_output_folder(a->output, "--output");
    if (checks_only()) return;
    run_detect(*a);
  });
}

}  // namespace pixood::cli
