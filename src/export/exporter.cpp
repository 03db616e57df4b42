// export_onnx: options → the model and its backbone → the graphs (checked, shape-inferred) → files + manifest.
#include <onnx/checker.h>
#include <onnx/onnx_pb.h>
#include <onnx/shape_inference/implementation.h>

#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>

#include "core/check.h"
#include "export/export.h"
#include "export/exporter.h"
#include "export/head_graph.h"
#include "export/manifest.h"
#include "export/reference_outputs.h"
#include "export/scoring_graph.h"
#include "io/atomic_file.h"
#include "io/fingerprint.h"
#include "io/npy.h"
#include "model/model_backbone.h"
#include "pixood/options.h"
#include "pixood/version.h"

namespace pixood {

namespace fs = std::filesystem;
using onnx_export::Elem;
using onnx_export::Dims;
using onnx_export::GraphBuilder;

namespace {

constexpr int kOpset = 17;       // LayerNormalization; GridSample is 16
constexpr int kIrVersion = 8;    // the ONNX 1.10+ IR, read by ONNX Runtime >= 1.10 and TensorRT 8.4+
// protobuf's hard limit for one message; larger models would need ONNX external data (not written yet).
constexpr size_t kMaxProtoBytes = (size_t{1} << 31) - (size_t{64} << 20);

struct IoSpec {
  std::string name;
  Dims shape;
};

struct BuiltGraph {
  std::string file, role;
  std::vector<IoSpec> inputs, outputs;
  std::string bytes;
};

// One ModelProto: the builder callback fills the graph; then onnx::checker and strict shape inference (which also
// checks every declared output's type and shape against the inferred one) before it is serialised.
BuiltGraph build_graph(const std::string& file, const std::string& role, const std::string& doc,
                       const std::function<void(GraphBuilder&, BuiltGraph&)>& fill) {
  onnx::ModelProto model;
  model.set_ir_version(kIrVersion);
  model.set_producer_name("pixood");
  model.set_producer_version(version());
  model.set_doc_string(doc);
  auto* opset = model.add_opset_import();
  opset->set_domain("");
  opset->set_version(kOpset);
  onnx::GraphProto* g = model.mutable_graph();
  g->set_name(role);
  BuiltGraph out;
  out.file = file;
  out.role = role;
  GraphBuilder b(*g);
  fill(b, out);
  const size_t bytes = model.ByteSizeLong();
  PIXOOD_CHECK(bytes < kMaxProtoBytes,
               "export: {} would be {:.1f} GB, over protobuf's 2 GB limit for one file (ONNX external data is not "
               "supported yet: export in fp16 or a smaller backbone)",
               file, static_cast<double>(bytes) / 1e9);
  try {
    onnx::checker::check_model(model);
    onnx::shape_inference::InferShapes(model, onnx::OpSchemaRegistry::Instance(),
                                       onnx::ShapeInferenceOptions(/*check_type=*/true, /*strict=*/1, false));
    onnx::checker::check_model(model);
  } catch (const std::exception& e) {
    fail("export: {} fails the ONNX checker / shape inference: {}", file, e.what());
  }
  // Every output must carry the full static shape after inference.
  for (const auto& o : g->output()) {
    const auto& t = o.type().tensor_type();
    PIXOOD_CHECK(t.has_shape(), "export: {} output '{}' has no inferred shape", file, o.name());
    for (const auto& d : t.shape().dim())
      PIXOOD_CHECK(d.has_dim_value(), "export: {} output '{}' has a dynamic dimension", file, o.name());
  }
  PIXOOD_CHECK(model.SerializeToString(&out.bytes), "export: could not serialise {}", file);
  return out;
}

void write_file(const fs::path& path, const std::string& bytes) {
  AtomicFile f(path.string());
  f.write(bytes.data(), bytes.size());
  f.commit();
}

}  // namespace

std::string_view name(ExportFormat) { return "onnx"; }
std::string_view name(ExportGraphs graphs) { return graphs == ExportGraphs::Split ? "split" : "single"; }

namespace {

// "WxH" parsing lives in the CLI; here the sizes are checked.
void check_options(const ExportOptions& o) {
  PIXOOD_CHECK(!o.model_path.empty(), "export: no model path");
  PIXOOD_CHECK(!o.out_dir.empty(), "export: no output folder");
  PIXOOD_CHECK(o.precision == Precision::FP32 || o.precision == Precision::FP16,
               "export: precision {} is not exported (fp32 or fp16)", name(o.precision));
  PIXOOD_CHECK(o.scoring == Scoring::Lut || o.scoring == Scoring::Exact,
               "export: scoring {} has no graph form (lut or exact)", name(o.scoring));
  PIXOOD_CHECK(o.image_width > 0 && o.image_height > 0 && o.image_width <= 16384 && o.image_height <= 16384,
               "export: the image size {}x{} must be positive and at most 16384 per side", o.image_width, o.image_height);
  PIXOOD_CHECK(o.label >= 0, "export: the label must be positive, got {}", o.label);
}

}  // namespace

ExportResult export_onnx(const ExportOptions& o) {
  check_options(o);
  const PixoodFile m = read_model(o.model_path);
  return export_model(m, load_model_backbone(o.model_path, m), o);
}

ExportResult export_model(const PixoodFile& m, const LoadedBackbone& loaded, const ExportOptions& o) {
  check_options(o);
  const BackboneWeights& w = loaded.weights;
  const ArchConfig& a = w.arch;
  const Scoring variant = o.scoring;
  PIXOOD_CHECK(variant != Scoring::Lut || !m.np.lut.values.empty(),
               "export: {} has no LUT (np.lut), so scoring lut cannot be exported; use scoring exact",
               o.model_path);
  const std::vector<int> classes = o.classes.resolve(m.classes, m.eval_classes);

  // The network input: the model's resize rule for this image size, or the image itself.
  int label = o.label > 0 ? o.label : m.label;
  InputSize net;
  if (o.resize) {
    net = target_size(o.image_height, o.image_width, label, a.patch, m.rounding);
  } else {
    PIXOOD_CHECK(o.image_width % a.patch == 0 && o.image_height % a.patch == 0,
                 "export: the image size {}x{} without resizing: both sides must be multiples of the patch size {}",
                 o.image_width, o.image_height, a.patch);
    net = {o.image_height, o.image_width};
    label = std::max(o.image_width, o.image_height);
    PIXOOD_CHECK(target_size(o.image_height, o.image_width, label, a.patch, m.rounding) == net,
                 "export: without resizing, the model's rounding does not keep {}x{}", o.image_width, o.image_height);
  }

  const bool fp16 = o.precision == Precision::FP16;
  const int64_t C = static_cast<int64_t>(m.classes.size());
  onnx_export::HeadGraphSpec hs{net.height, net.width, fp16};
  onnx_export::ScoringGraphSpec ss;
  ss.variant = variant;
  ss.classes = classes;
  ss.sim_slope = m.sim_slope;
  ss.image_h = o.image_height;
  ss.image_w = o.image_width;
  onnx_export::HeadGraphValues hv;
  const Dims image_shape{1, 3, net.height, net.width};
  const std::string doc = fmt::format("pixood {} export of {} for {}x{} images (network input {}x{}), {}",
                                      version(), fs::path(o.model_path).filename().string(), o.image_width,
                                      o.image_height, net.width, net.height, name(o.precision));
  auto head_part = [&](GraphBuilder& b) {
    hv = onnx_export::add_head_graph(b, b.input("image", Elem::F32, image_shape), w, m, hs);
    ss.head_h = hv.head_h;
    ss.head_w = hv.head_w;
  };
  std::vector<BuiltGraph> graphs;
  if (o.graphs == ExportGraphs::Split) {
    graphs.push_back(build_graph("pixood_head.onnx", "head", doc, [&](GraphBuilder& b, BuiltGraph& g) {
      head_part(b);
      const Dims pc{static_cast<int64_t>(hv.head_h) * hv.head_w, C};
      b.output(hv.logits, Elem::F32, pc);
      b.output(hv.distances, Elem::F32, pc);
      g.inputs = {{"image", image_shape}};
      g.outputs = {{"logits", pc}, {"distances", pc}};
    }));
    graphs.push_back(build_graph("pixood_scoring.onnx", "scoring", doc, [&](GraphBuilder& b, BuiltGraph& g) {
      const Dims pc{static_cast<int64_t>(hv.head_h) * hv.head_w, C};
      const std::string l = b.input("logits", Elem::F32, pc), d = b.input("distances", Elem::F32, pc);
      b.output(onnx_export::add_scoring_graph(b, l, d, m.np, ss), Elem::F32, {o.image_height, o.image_width});
      g.inputs = {{"logits", pc}, {"distances", pc}};
      g.outputs = {{"anomaly", {o.image_height, o.image_width}}};
    }));
  } else {
    graphs.push_back(build_graph("pixood.onnx", "full", doc, [&](GraphBuilder& b, BuiltGraph& g) {
      head_part(b);
      b.output(onnx_export::add_scoring_graph(b, hv.logits, hv.distances, m.np, ss), Elem::F32,
               {o.image_height, o.image_width});
      g.inputs = {{"image", image_shape}};
      g.outputs = {{"anomaly", {o.image_height, o.image_width}}};
    }));
  }

  // Everything is built and checked: now write (graphs, reference, then the manifest).
  const fs::path dir(o.out_dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  PIXOOD_CHECK(!ec && fs::is_directory(dir), "export: cannot create the output folder {}: {}", o.out_dir, ec.message());
  ExportResult result;
  result.input_width = net.width;
  result.input_height = net.height;
  for (const BuiltGraph& g : graphs) {
    write_file(dir / g.file, g.bytes);
    result.files.push_back(g.file);
  }

  ExportManifest man;
  man.options = o;
  man.label = label;
  man.net = net;
  man.classes = classes;
  man.model_fingerprint = file_fingerprint(o.model_path);
  if (!m.backbone.path.empty()) man.backbone_fingerprint = file_fingerprint(resolve_backbone_path(o.model_path, m));
  man.grid_h = hv.grid_h;
  man.grid_w = hv.grid_w;
  man.head_h = hv.head_h;
  man.head_w = hv.head_w;
  for (const BuiltGraph& g : graphs) {
    ManifestGraph mg{g.file, g.role, {}, {}};
    for (const IoSpec& s : g.inputs) mg.inputs.push_back({s.name, s.shape});
    for (const IoSpec& s : g.outputs) mg.outputs.push_back({s.name, s.shape});
    man.graphs.push_back(std::move(mg));
  }

  if (!o.reference_image.empty()) {
    const Image img = load_rgb(o.reference_image);
    PIXOOD_CHECK(img.width == o.image_width && img.height == o.image_height,
                 "export: the reference image {} is {}x{}, but the export is for {}x{} images", o.reference_image,
                 img.width, img.height, o.image_width, o.image_height);
    ReferenceRequest rq{o.model_path, net, label, variant, o.classes};
    const ReferenceOutputs ref = compute_reference_outputs(m, w, img, rq);
    fs::create_directories(dir / "reference", ec);
    PIXOOD_CHECK(!ec, "export: cannot create {}: {}", (dir / "reference").string(), ec.message());
    const std::pair<const char*, const Tensor*> files[] = {
        {"input", &ref.input}, {"logits", &ref.logits}, {"distances", &ref.distances}, {"anomaly", &ref.anomaly}};
    for (const auto& [name, t] : files) {
      const std::string rel = std::string("reference/") + name + ".npy";
      write_npy((dir / rel).string(), *t);
      result.files.push_back(rel);
      man.reference_files.push_back(rel);
    }
    man.reference_image = o.reference_image;
  }
  result.manifest_path = (dir / "pixood-export.json").string();
  write_file(result.manifest_path, manifest_json(m, loaded, man).dump(2) + "\n");
  result.files.push_back("pixood-export.json");
  return result;
}

}  // namespace pixood
