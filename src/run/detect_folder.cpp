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

OverlayCaption overlay_caption(const ModelInfo& info, const std::vector<int>& classes, float threshold) {
  OverlayCaption caption;
  caption.threshold = threshold >= 0 ? threshold : info.threshold;
  for (int c : classes) caption.scoring_classes.push_back(info.classes.at(static_cast<size_t>(c)));
  caption.all_classes = caption.scoring_classes.size() >= info.classes.size();
  return caption;
}

RawImage overlay_picture(const Image& image, const Detection& d, const OverlayCaption& caption, int num_classes) {
  PIXOOD_CHECK(d.class_map.size() == d.anomaly.size(), "detect: the session was made without class maps");
  const std::vector<uint8_t> region = scoring_region(d.width, d.height, d.class_map, d.classes, num_classes);
  return anomaly_overlay(image, d.anomaly, region, caption);
}

FrameWriter::FrameWriter(const ModelInfo& info, const std::vector<int>& classes, const DetectFolderOptions& o)
    : info_(info), save_heatmap_(o.save_heatmap), save_classes_(o.save_classes),
      caption_(overlay_caption(info, classes, o.threshold)) {}

StageTimes FrameWriter::run(Session& session, const std::string& input, const std::string& stem) {
  const Image img = load_rgb(input);
  session.detect(img, d_);
  write_png(stem + ".overlay.png", overlay_picture(img, d_, caption_, static_cast<int>(info_.classes.size())));
  if (save_heatmap_) write_png(stem + ".heatmap.png", anomaly_heatmap(d_.width, d_.height, d_.anomaly, threshold()));
  if (save_classes_) write_png(stem + ".classes.png", class_colors(d_.width, d_.height, d_.class_map, info_.classes));
  write_npy(stem + ".anomaly.npy", Tensor::from_f32({d_.height, d_.width}, d_.anomaly));
  return d_.times;
}

DetectFolderResult detect_folder(Detector& det, const DetectFolderOptions& o) {
  DetectFolderResult r;
  const std::vector<std::string> suffixes = detect_output_suffixes(o);
  r.listing = list_inputs(o.input, o.output, suffixes);
  FrameWriter writer(det.info(), det.classes(), o);
  r.threshold = writer.threshold();

  FolderRunOptions fo;
  fo.suffixes = suffixes;
  fo.settings = o.settings;
  fo.settings["input"] = fs::absolute(o.input).lexically_normal().string();
  fo.settings["threshold"] = r.threshold;
  fo.settings["classes"] = det.classes();
  fo.settings["outputs"] = suffixes;
  fo.keep_going = o.keep_going;
  fo.progress = o.progress;
  r.run = run_folder(r.listing, o.output, fo, [&](const FolderItem& it) {
    r.times.push_back(writer.run(det.session(), it.input.string(), it.stem.string()));
  });
  return r;
}

}  // namespace pixood::run
