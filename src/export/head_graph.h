// Graph 1 of the export: the normalised, resized image → backbone (patch embedding, position embeddings or RoPE
// baked for one input size, explicit attention, LayerNormalization) → taps → decoder → (eval_scale_factor
// upsampling) → per-class nearest-prototype squared distances. Outputs logits and distances [P, C] float32.
#pragma once
#include <string>

#include "export/onnx_graph.h"
#include "model/pixood_file.h"
#include "model/weight_spec.h"

namespace pixood::onnx_export {

struct HeadGraphSpec {
  int input_h = 0, input_w = 0;  // network input in pixels (multiples of the patch)
  bool fp16 = false;             // GEMMs and convolution in float16; LayerNorm, softmax, residuals, distances fp32
};

struct HeadGraphValues {
  std::string logits, distances;  // [P, C] float32, P = head_h · head_w (row-major)
  int grid_h = 0, grid_w = 0;     // the backbone's patch grid
  int head_h = 0, head_w = 0;     // the grid the head runs on (× eval_scale_factor)
};

// `image` is a float32 [1, 3, input_h, input_w] value of the builder. Names the two results exactly "logits" and
// "distances".
HeadGraphValues add_head_graph(GraphBuilder& b, const std::string& image, const BackboneWeights& weights,
                               const PixoodFile& model, const HeadGraphSpec& spec);

}  // namespace pixood::onnx_export
