// `pixood features` as a library call: one image's normalised patch features of the tapped blocks, written as
// float32 .npy [L, h, w, D], optionally timed.
#pragma once
#include <string>
#include <vector>

#include "pixood/backbone.h"

namespace pixood::inspect {

struct FeaturesRequest {
  std::string image, out;           // input image; output .npy
  std::string dump_input;           // also write the preprocessed [3, H, W] input (.npy), when set
  int label = 0;                    // resolution label S
  Rounding rounding = Rounding::Paper;
  std::vector<int> taps;            // empty: the last block of each quarter
  int repeat = 0;                   // time this many more forward passes
};

struct FeaturesResult {
  int grid_h = 0, grid_w = 0;
  double backbone_ms = 0;  // median of the timed passes (repeat > 0)
  double peak_rss_mb = 0;
};

FeaturesResult write_features(Backbone& backbone, const FeaturesRequest& request);

}  // namespace pixood::inspect
