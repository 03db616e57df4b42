// pixood::export_onnx — the paper's deployment path: a .pixood model as ONNX graphs for one camera image size,
// for TensorRT, ONNX Runtime or any other ONNX runtime (docs/deploy.md).
//
// Contract:
// - export_onnx() writes to `out_dir`: the graphs (split: pixood_head.onnx image → logits, distances and
//   pixood_scoring.onnx → anomaly; single: pixood.onnx image → anomaly), each checked with onnx::checker and
//   full shape inference before it is written, and pixood-export.json (what a runtime needs outside the graphs:
//   preprocessing, sizes, classes, threshold, graph I/O, version, model hash). With a reference image it also
//   writes reference/{input,logits,distances,anomaly}.npy computed by pixood's CPU backend in fp32.
// - Preprocessing (antialiased resize, normalisation) stays outside the graphs; ExportPreprocess below does it
//   exactly as the graphs expect.
// - Errors are pixood::Error naming the option (by its field name), file or key at fault; nothing is written on error (files are
//   written atomically, the manifest last).
#pragma once
#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "pixood/image.h"
#include "pixood/options.h"

namespace pixood {

enum class ExportFormat { Onnx };
// Split: pixood_head.onnx (image → logits, distances) + pixood_scoring.onnx (→ anomaly); Single: pixood.onnx.
enum class ExportGraphs { Split, Single };
std::string_view name(ExportFormat format);  // "onnx"
std::string_view name(ExportGraphs graphs);  // "split", "single"

struct ExportOptions {
  std::string model_path;
  std::string out_dir;
  ExportFormat format = ExportFormat::Onnx;
  int image_width = 0, image_height = 0;  // the camera frames' size: the anomaly map's size
  int label = 0;                          // resolution label S; 0 = the model's
  bool resize = true;                     // false: the network input is the image itself (multiples of the patch)
  Precision precision = Precision::FP32;  // FP32 | FP16 (fp16 GEMMs; LayerNorm, softmax, residuals in fp32)
  ExportGraphs graphs = ExportGraphs::Split;
  Scoring scoring = Scoring::Lut;         // Lut | Exact (baseline's float64 has no ONNX form here)
  ClassSelection classes;                 // of 1 − max; default: the model's eval classes
  std::string reference_image;            // optional: write reference/*.npy for this image (image_width × image_height)
};

struct ExportResult {
  std::vector<std::string> files;  // everything written, paths inside out_dir
  int input_width = 0, input_height = 0;
  std::string manifest_path;
};

ExportResult export_onnx(const ExportOptions& options);

// The preprocessing an export expects, as recorded in its pixood-export.json.
struct ExportPreprocess {
  int image_width = 0, image_height = 0;  // frames must have this size
  int input_width = 0, input_height = 0;  // the graph's input
  std::array<float, 3> mean{}, std{};
};
// Reads the "preprocess" section of a pixood-export.json (errors name the file and key).
ExportPreprocess read_export_preprocess(const std::string& manifest_path);
// RGB [0, 1] planar image → the graph input [1, 3, input_height, input_width] float32: bilinear antialiased resize
// (PyTorch interpolate, align_corners=False; skipped when the sizes are equal), then (x − mean) / std.
std::vector<float> export_preprocess(const Image& image, const ExportPreprocess& p);

}  // namespace pixood
