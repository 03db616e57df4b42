// pixood's own outputs for one image, computed by the CPU backend in fp32: the reference an export's runtime must
// reproduce (written as reference/*.npy by `pixood export --reference-image`). The only export file that uses the
// stage classes and the Detector, so a change of their API is adapted here alone.
#pragma once
#include <string>
#include <vector>

#include "backend/scoring.h"
#include "core/tensor.h"
#include "model/pixood_file.h"
#include "model/weight_spec.h"
#include "pixood/image.h"
#include "pixood/options.h"
#include "stages/preprocess.h"

namespace pixood {

struct ReferenceOutputs {
  Tensor input;      // [1, 3, h, w] the preprocessed image
  Tensor logits;     // [P, C] on the head's grid (after eval_scale_factor upsampling)
  Tensor distances;  // [P, C] squared distance to the nearest prototype of each class
  Tensor anomaly;    // [H, W] as `pixood detect` computes it
};

struct ReferenceRequest {
  std::string model_path;     // the .pixood file (the Detector opens it for the anomaly map)
  InputSize net;              // the network input size the export was made for
  int label = 0;              // the label that gives `net` for this image
  Scoring variant = Scoring::Lut;
  ClassSelection classes;
};

ReferenceOutputs compute_reference_outputs(const PixoodFile& model, const BackboneWeights& weights,
                                           const Image& image, const ReferenceRequest& request);

// The preprocessing of the CPU pipeline for one image and network size: [3, h, w] float32.
std::vector<float> reference_preprocess(const Image& image, InputSize net, const std::array<float, 3>& mean,
                                        const std::array<float, 3>& std);

}  // namespace pixood
