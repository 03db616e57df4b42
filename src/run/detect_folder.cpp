// The per-frame work of `pixood detect`: detection, then the map and the pictures, each written atomically.
#include "run/detect_folder.h"

#include <filesystem>

#include "core/check.h"
#include "core/tensor.h"
#include "io/npy.h"
#include "io/visualize.h"

namespace pixood::run {

namespace fs = std::filesystem;

std::vector<std::string> detect_output_suffixes(const DetectFolderOptions& o) {
  std::vector<std::string> s = {".anomaly.npy", ".overlay.png"};
  if (o.save_heatmap) s.push_back(".heatmap.png");
  if (o.save_classes) s.push_back(".classes.png");
  return s;
}

nlohmann::json file_identity(const std::string& path) {
  std::error_code ec;
  const fs::path abs = fs::weakly_canonical(fs::absolute(path), ec);
  return {{"path", abs.string()},
          {"bytes", fs::file_size(path, ec)},
          {"mtime", fs::last_write_time(path, ec).time_since_epoch().count()}};
}

DetectFolderResult detect_folder(Detector& det, const DetectFolderOptions& o) {
  DetectFolderResult r;
  const std::vector<std::string> suffixes = detect_output_suffixes(o);
  r.listing = list_inputs(o.input, o.output, suffixes);
  const ModelInfo& info = det.info();
  r.threshold = o.threshold >= 0 ? o.threshold : info.threshold;
  OverlayCaption caption;
  caption.threshold = r.threshold;
  for (int c : det.classes()) caption.scoring_classes.push_back(info.classes.at(static_cast<size_t>(c)));
  caption.all_classes = caption.scoring_classes.size() >= info.classes.size();

  FolderRunOptions fo;
  fo.suffixes = suffixes;
  fo.settings = o.settings;
  fo.settings["input"] = fs::absolute(o.input).lexically_normal().string();
  fo.settings["threshold"] = r.threshold;
  fo.settings["classes"] = det.classes();
  fo.settings["outputs"] = suffixes;
  fo.keep_going = o.keep_going;
  fo.progress = o.progress;
  Detection d;
  r.run = run_folder(r.listing, o.output, fo, [&](const FolderItem& it) {
    const Image img = load_rgb(it.input.string());
    det.run(img, d);
    PIXOOD_CHECK(d.class_map.size() == d.anomaly.size(), "detect: the detector was opened without class maps");
    r.times.push_back(d.times);
    const std::string stem = it.stem.string();
    const std::vector<uint8_t> region =
        scoring_region(d.width, d.height, d.class_map, d.classes, static_cast<int>(info.classes.size()));
    write_png(stem + ".overlay.png", anomaly_overlay(img, d.anomaly, region, caption));
    if (o.save_heatmap) write_png(stem + ".heatmap.png", anomaly_heatmap(d.width, d.height, d.anomaly, r.threshold));
    if (o.save_classes) write_png(stem + ".classes.png", class_colors(d.width, d.height, d.class_map, info.classes));
    write_npy(stem + ".anomaly.npy", Tensor::from_f32({d.height, d.width}, d.anomaly));
  });
  return r;
}

}  // namespace pixood::run
