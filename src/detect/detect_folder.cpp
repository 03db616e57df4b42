// The per-frame work of `pixood detect`: detection, then the map and the pictures, each written atomically.
#include "detect/detect_folder.h"

#include <filesystem>

#include <fmt/format.h>

#include "core/check.h"
#include "core/tensor.h"
#include "io/npy.h"
#include "io/regular_file.h"
#include "io/visualize.h"

namespace pixood::detect {

namespace fs = std::filesystem;

namespace {
const OutputSpec kRegion{".region.png", true};  // 255 = inside the scoring region (the overlay's dimming)
}  // namespace

std::vector<OutputSpec> detect_outputs(const DetectFolderOptions& o) {
  std::vector<OutputSpec> s = {{".anomaly.npy"}, kRegion, {".overlay.png", false, true}};
  if (o.save_heatmap) s.push_back({".heatmap.png", false, true});
  if (o.save_classes) s.push_back({".classes.png"});
  return s;
}

std::vector<std::string> detect_output_suffixes(const DetectFolderOptions& o) { return output_suffixes(detect_outputs(o)); }

nlohmann::json file_identity(const std::string& path) {
  std::error_code ec;
  const fs::path abs = fs::weakly_canonical(fs::absolute(path), ec);
  const std::optional<FileStamp> st = file_stamp(path);
  PIXOOD_CHECK(st.has_value(), "'{}' is not a regular file", path);
  return {{"path", abs.string()}, {"bytes", st->bytes}, {"mtime_ns", st->mtime_ns}};
}

std::string detect_redraw_key(float threshold) { return fmt::format("threshold {}", threshold); }

OverlayCaption overlay_caption(const ModelInfo& info, const std::vector<int>& classes, float threshold) {
  OverlayCaption c;
  c.threshold = threshold >= 0 ? threshold : info.threshold;
  for (int k : classes) c.scoring_classes.push_back(info.classes.at(static_cast<size_t>(k)));
  c.all_classes = c.scoring_classes.size() >= info.classes.size();
  return c;
}

FrameWriter::FrameWriter(const ModelInfo& info, const std::vector<int>& classes, const DetectFolderOptions& o)
    : info_(info), save_heatmap_(o.save_heatmap), save_classes_(o.save_classes), outputs_(detect_outputs(o)),
      caption_(overlay_caption(info, classes, o.threshold)) {}

namespace {

std::string out(const std::string& stem, const OutputSpec& spec) { return output_path(stem, spec).string(); }

RawImage region_png(int width, int height, std::span<const uint8_t> region) {
  RawImage r;
  r.width = width;
  r.height = height;
  r.channels = 1;
  r.samples.resize(region.size());
  for (size_t i = 0; i < region.size(); ++i) r.samples[i] = region[i] ? 255 : 0;
  return r;
}

}  // namespace

void FrameWriter::write_pictures(const Image& img, std::span<const float> anomaly, std::span<const uint8_t> region,
                                 const std::string& stem) const {
  write_png(stem + ".overlay.png", anomaly_overlay(img, anomaly, region, caption_));
  if (save_heatmap_) write_png(stem + ".heatmap.png", anomaly_heatmap(img.width, img.height, anomaly, threshold()));
}

RawImage overlay_picture(const Image& image, const Detection& d, const OverlayCaption& caption, int num_classes) {
  PIXOOD_CHECK(d.class_map.size() == d.anomaly.size(), "detect: the session was made without class maps");
  const std::vector<uint8_t> region = scoring_region(d.width, d.height, d.class_map, d.classes, num_classes);
  return anomaly_overlay(image, d.anomaly, region, caption);
}

StageTimes FrameWriter::run(Session& session, const std::string& input, const std::string& stem) {
  const Image img = load_rgb(input);
  session.detect(img, d_);
  PIXOOD_CHECK(d_.class_map.size() == d_.anomaly.size(), "detect: the session was made without class maps");
  const std::vector<uint8_t> region =
      scoring_region(d_.width, d_.height, d_.class_map, d_.classes, static_cast<int>(info_.classes.size()));
  // The map first: a picture that fails to be written (disk full) leaves the map of the work done.
  write_npy(stem + ".anomaly.npy", Tensor::from_f32({d_.height, d_.width}, d_.anomaly));
  write_png(out(stem, kRegion), region_png(d_.width, d_.height, region));
  write_pictures(img, d_.anomaly, region, stem);
  if (save_classes_) write_png(stem + ".classes.png", class_colors(d_.width, d_.height, d_.class_map, info_.classes));
  return d_.times;
}

void FrameWriter::redraw(const std::string& input, const std::string& stem) {
  const Image img = load_rgb(input);
  const Tensor map = read_npy(stem + ".anomaly.npy");
  const RawImage region_img = read_image(out(stem, kRegion));
  PIXOOD_CHECK(map.rank() == 2 && map.dim(0) == img.height && map.dim(1) == img.width &&
                   region_img.width == img.width && region_img.height == img.height && region_img.channels == 1,
               "{}: the saved map or region does not match the image; delete the outputs to redo it", stem);
  std::vector<uint8_t> region(region_img.samples.size());
  for (size_t i = 0; i < region.size(); ++i) region[i] = region_img.samples[i] ? 1 : 0;
  write_pictures(img, map.to_f32_vector(), region, stem);
}

DetectFolderResult detect_folder(Detector& det, const DetectFolderOptions& o) {
  DetectFolderResult r;
  FrameWriter writer(det.info(), det.classes(), o);
  r.listing = list_inputs(o.input, o.output, output_suffixes(writer.outputs()));
  r.threshold = writer.threshold();

  FolderRunOptions fo;
  fo.outputs = writer.outputs();
  fo.settings = o.settings;
  fo.settings["classes"] = det.classes();
  fo.redraw_key = detect_redraw_key(r.threshold);
  fo.keep_going = o.keep_going;
  fo.progress = o.progress;
  r.run = run_folder(
      r.listing, o.output, fo,
      [&](const FolderItem& it) { r.times.push_back(writer.run(det.session(), it.input.string(), it.stem.string())); },
      [&](const FolderItem& it) { writer.redraw(it.input.string(), it.stem.string()); });
  return r;
}

}  // namespace pixood::detect
