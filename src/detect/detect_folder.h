// `pixood detect` over an image or a folder tree as a library call: per frame the anomaly map
// (NAME.anomaly.npy), the overlay (NAME.overlay.png) and optionally the heatmap and the class map, written into
// a tree that mirrors the input's, resumable and crash-safe (detect/folder_run.h). The scoring region is kept beside
// them (.NAME.region.png), so that a rerun with another --threshold redraws the overlays and heatmaps from the
// saved maps without detecting again.
#pragma once
#include <functional>
#include <span>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/visualize.h"
#include "pixood/detector.h"
#include "detect/folder_run.h"

namespace pixood::detect {

struct DetectFolderOptions {
  std::string input, output;
  float threshold = -1;  // overlay threshold; < 0 = the model's
  bool save_heatmap = false, save_classes = false;
  bool keep_going = false;
  // What else the outputs depend on (the model file and the detector options), for the resume check; the
  // threshold is not in it (it only redraws the pictures).
  nlohmann::json settings = nlohmann::json::object();
  std::function<void(int64_t done, int64_t total, const std::string& frame)> progress;
};

struct DetectFolderResult {
  FolderListing listing;
  FolderRunResult run;
  std::vector<StageTimes> times;  // of the frames computed by this run
  float threshold = 0;
};

// NAME.overlay.png's picture of a detection (made with class maps: the scoring region comes from them); shared by
// folder runs and robot logs (robotlog/detect_mcap.h).
RawImage overlay_picture(const Image& image, const Detection& d, const OverlayCaption& caption, int num_classes);

// One frame's outputs as detect_folder writes them (STEM.anomaly.npy, STEM.overlay.png, and the heatmap and class
// pictures when asked), each file written atomically; shared by the folder run and the Python module's Ray runner.
class FrameWriter {
 public:
  // `classes`: the session's selected classes (the overlay's caption).
  FrameWriter(const ModelInfo& info, const std::vector<int>& classes, const DetectFolderOptions& options);
  float threshold() const { return caption_.threshold; }
  // The files a frame gets (the hidden region file included).
  const std::vector<OutputSpec>& outputs() const { return outputs_; }
  // Reads the image, detects with `session` (made with class maps), writes the outputs (the map first, so that
  // it stays when a picture cannot be written); the frame's stage times.
  StageTimes run(Session& session, const std::string& input, const std::string& stem);
  // Rewrites the threshold's pictures (overlay, heatmap) from the image, the saved map and the saved region.
  void redraw(const std::string& input, const std::string& stem);

 private:
  void write_pictures(const Image& img, std::span<const float> anomaly, std::span<const uint8_t> region,
                      const std::string& stem) const;
  ModelInfo info_;
  bool save_heatmap_ = false, save_classes_ = false;
  std::vector<OutputSpec> outputs_;
  OverlayCaption caption_;
  Detection d_;
};

// The overlay's caption for a model and its selected classes; threshold < 0: the model's.
OverlayCaption overlay_caption(const ModelInfo& info, const std::vector<int>& classes, float threshold);
// What the redrawable pictures (overlay, heatmap) depend on besides the settings, as the journal's key.
std::string detect_redraw_key(float threshold);
// The outputs a run writes with these options (".anomaly.npy", ".overlay.png", ..., the hidden ".region.png").
std::vector<OutputSpec> detect_outputs(const DetectFolderOptions& options);
std::vector<std::string> detect_output_suffixes(const DetectFolderOptions& options);
// Lists the inputs, then runs `det` on every frame not done yet. The Detector must fill class maps
// (DetectorOptions::class_map): the overlay's scoring region and the class pictures come from them.
DetectFolderResult detect_folder(Detector& det, const DetectFolderOptions& options);

// The model file's identity for resume keys: its absolute path, size and modification time (ns since 1970).
nlohmann::json file_identity(const std::string& path);

}  // namespace pixood::detect
