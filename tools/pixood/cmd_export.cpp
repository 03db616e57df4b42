// `pixood export`: a .pixood model as ONNX graphs for one image size (docs/deploy.md).
#include <fmt/format.h>

#include "cli_util.h"
#include "commands.h"
#include "export/export.h"

namespace pixood::cli {

namespace {

// "2048x1024" → width, height.
std::pair<int, int> parse_size(const std::string& text) {
  const size_t x = text.find('x');
  if (x == std::string::npos) fail("--input-size '{}': expected WIDTHxHEIGHT, e.g. 2048x1024", text);
  try {
    return {parse_number<int>(text.substr(0, x), "--input-size: the width", 1, 1 << 16),
            parse_number<int>(text.substr(x + 1), "--input-size: the height", 1, 1 << 16)};
  } catch (const Error& e) {
    fail("{} (expected WIDTHxHEIGHT, e.g. 2048x1024)", e.what());
  }
}

}  // namespace

void add_export_command(CLI::App& app) {
  auto o = std::make_shared<ExportOptions>();
  auto size = std::make_shared<std::string>();
  auto no_resize = std::make_shared<bool>(false);
  auto* cmd = app.add_subcommand(
      "export", "Export a model as ONNX graphs for one image size (TensorRT, ONNX Runtime; see docs/deploy.md)");
  cmd->add_option("-m,--model", o->model_path, "The .pixood model")->required();
  add_enum_option(cmd, "--format", o->format, {ExportFormat::Onnx}, "Output format");
  cmd->add_option("--input-size", *size, "Camera image size WIDTHxHEIGHT: the anomaly map's size; the network input "
                                         "follows from the model's resize rule")->required();
  add_number_option(cmd, "--label", o->label, "Resolution label S (default: the model's)", 1);
  cmd->add_flag("--no-resize", *no_resize, "The network input is the image itself (both sides multiples of the patch)");
  add_enum_option(cmd, "--precision", o->precision, {Precision::FP32, Precision::FP16},
                  "fp32, or fp16 GEMMs with fp32 LayerNorm/softmax/residuals");
  add_enum_option(cmd, "--graphs", o->graphs, {ExportGraphs::Split, ExportGraphs::Single},
                  "split: backbone+head and scoring graphs; single: one graph");
  add_enum_option(cmd, "--scoring", o->scoring, {Scoring::Lut, Scoring::Exact},
                  "N-P scoring in the graph: lut (GridSample) or exact (log space)");
  add_classes_option(cmd, o->classes);
  cmd->add_option("--reference-image", o->reference_image,
                  "Also write reference/{input,logits,distances,anomaly}.npy for this image (pixood CPU fp32)");
  cmd->add_option("-o,--out,--output", o->out_dir, "Output folder")->required();
  cmd->callback([o, size, no_resize] {
    std::tie(o->image_width, o->image_height) = parse_size(*size);
    o->resize = !*no_resize;
    const ExportResult r = export_onnx(*o);
    fmt::print("exported {} for {}x{} images (network input {}x{}, {}, {} scoring) to {}:\n", o->model_path,
               o->image_width, o->image_height, r.input_width, r.input_height, name(o->precision), name(o->scoring),
               o->out_dir);
    for (const std::string& f : r.files) fmt::print("  {}\n", f);
  });
}

}  // namespace pixood::cli
