// Saved anomaly maps (NAME.anomaly.npy, as `pixood detect` writes them) matched to a dataset's frames by name.
#pragma once
#include <set>
#include <string>
#include <vector>

#include "eval/datasets.h"

namespace pixood::eval {

// A folder of score maps: for a frame, DIR/<id>.anomaly.npy (mirroring the image folders) or DIR/NAME.anomaly.npy.
// A flat name shared by two frames of the dataset is refused as ambiguous.
class ScoreMaps {
 public:
  ScoreMaps(std::string dir, const std::vector<EvalFrame>& frames);
  const std::string& dir() const { return dir_; }
  // The map's path; an Error naming the frame and the paths tried when there is none.
  std::string locate(const EvalFrame& frame) const;
  // [height, width] float32 (float16/float64 maps are converted); an Error naming the frame when the map is
  // missing, not 2-D floating point, or of another size than the frame's labels.
  std::vector<float> read(const EvalFrame& frame, int width, int height) const;

 private:
  std::string dir_;
  std::set<std::string> ambiguous_;
};

}  // namespace pixood::eval
