// `pixood detect`: anomaly maps, overlays and class maps for one image or a folder of images.
#include <fmt/format.h>

#include <algorithm>
#include <filesystem>

#include "cli_util.h"
#include "commands.h"
#include "core/check.h"
#include "core/tensor.h"
#include "io/npy.h"
#include "io/visualize.h"
#include "pixood/detector.h"
#include "progress.h"

namespace pixood::cli {

namespace {

namespace fs = std::filesystem;

struct DetectArgs {
  std::string model, input, output = "detect-out";
  DetectorOptions options;
  float threshold = -1;
  bool save_classes = false, save_heatmap = false;
};

void run_detect(const DetectArgs& a) {
  const std::vector<fs::path> inputs = list_images(a.input);
  DetectorOptions opt = a.options;
  opt.class_map = a.save_classes;
  Detector det = Detector::open(a.model, opt);
  const float threshold = a.threshold >= 0 ? a.threshold : det.info().threshold;
  fs::create_directories(a.output);
  PIXOOD_CHECK(fs::is_directory(a.output), "--output '{}' is not a folder", a.output);
  StageSeries series;
  Detection d;
  Progress progress("detect", static_cast<int64_t>(inputs.size()));
  for (size_t i = 0; i < inputs.size(); ++i) {
    const fs::path& in = inputs[i];
    const Image img = load_rgb(in.string());
    det.run(img, d);
    series.add(d.times);
    const std::string stem = (fs::path(a.output) / in.stem()).string();
    write_npy(stem + ".anomaly.npy", Tensor::from_f32({d.height, d.width}, d.anomaly));
    write_png(stem + ".overlay.png", anomaly_overlay(img, d.anomaly, threshold));
    if (a.save_heatmap) write_png(stem + ".heatmap.png", anomaly_heatmap(d.width, d.height, d.anomaly));
    if (a.save_classes) write_png(stem + ".classes.png", class_colors(d.width, d.height, d.class_map));
    progress.tick(static_cast<int64_t>(i + 1), in.filename().string());
  }
  progress.finish();
  fmt::print("{} image(s) -> {} (threshold {:.3f}, scoring {}, classes {})\n", inputs.size(), a.output, threshold,
             name(opt.scoring), join_ints(det.classes()));
  fmt::print("{}\n", series.summary());
}

}  // namespace

void add_detect_command(CLI::App& app) {
  auto a = std::make_shared<DetectArgs>();
  auto* cmd = app.add_subcommand("detect", "Anomaly maps (NAME.anomaly.npy) and overlays (NAME.overlay.png) for images");
  cmd->add_option("--model", a->model, "Model file (.pixood)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--input", a->input, "An image (PNG/JPEG) or a folder of images (searched recursively)")->required()->check(CLI::ExistingPath);
  cmd->add_option("--output", a->output, "Output folder (created if missing)");
  cmd->add_option("--size", a->options.label, "Resolution label S (default: the model's)")->check(CLI::PositiveNumber);
  add_scoring_option(cmd, a->options.scoring);
  add_classes_option(cmd, a->options.classes);
  cmd->add_option("--threshold", a->threshold, "Overlay threshold on the anomaly score (default: the model's)")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_flag("--save-classes", a->save_classes, "Also write NAME.classes.png (arg-max class, Cityscapes colours)");
  cmd->add_flag("--save-heatmap", a->save_heatmap, "Also write NAME.heatmap.png (the anomaly map in gray)");
  add_backend_option(cmd, a->options.backend);
  add_precision_option(cmd, a->options.precision);
  cmd->add_option("--threads", a->options.threads, "Threads (default: all cores)")->check(CLI::NonNegativeNumber);
  cmd->callback([a] { run_detect(*a); });
}

}  // namespace pixood::cli
