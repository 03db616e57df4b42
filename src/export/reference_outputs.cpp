// Reference outputs through the CPU stages (logits, distances) and the Detector (the anomaly map).
#include "export/reference_outputs.h"

#include "backend/backend.h"
#include "core/check.h"
#include "pixood/detector.h"
#include "stages/backbone.h"
#include "stages/decoder.h"
#include "stages/prototypes.h"

namespace pixood {

std::vector<float> reference_preprocess(const Image& image, InputSize net, const std::array<float, 3>& mean,
                                        const std::array<float, 3>& std) {
  const Tensor x = preprocess(image, net, mean, std);  // [3, h, w]
  const float* v = x.data_as<float>();
  return std::vector<float>(v, v + x.numel());
}

ReferenceOutputs compute_reference_outputs(const PixoodFile& m, const BackboneWeights& w, const Image& image,
                                           const ReferenceRequest& req) {
  const ArchConfig& a = w.arch;
  const std::shared_ptr<Backend> backend = get_backend(BackendKind::Cpu);
  const std::unique_ptr<ExecContext> ctx = backend->create_context();
  ReferenceOutputs r;
  const std::vector<float> input = reference_preprocess(image, req.net, m.mean, m.std);
  r.input = Tensor::from_f32({1, 3, req.net.height, req.net.width}, input);

  // The stages as the Detector chains them: backbone → decoder → prototypes (with the eval_scale_factor
  // upsampling); the prototype plan keeps the squared distances its similarities are made of.
  BackboneStage backbone(w, backend, Precision::FP32);
  const PatchGrid grid = backbone.grid_for(req.net.height, req.net.width);
  const int64_t P = grid.patches(), D = a.embed_dim, L = static_cast<int64_t>(m.backbone.taps.size());
  const int64_t C = static_cast<int64_t>(m.classes.size());
  std::vector<float> features(static_cast<size_t>(P * L * D)), logits(static_cast<size_t>(P * C));
  backbone.forward(input.data(), req.net.height, req.net.width, m.backbone.taps, features.data(), TapLayout::Interleaved);
  const PreparedDecoder decoder = prepare_decoder(*backend, m.decoder, L * D, Precision::FP32);
  DecoderPlan decoder_plan = plan_decoder(*backend, decoder, P);
  decoder_forward(*backend, *ctx, decoder, decoder_plan, features.data(), logits.data());
  const PreparedPrototypeStage prototypes =
      prepare_prototype_stage(*backend, m.prototypes, m.sim_slope, m.eval_scale_factor, Precision::FP32);
  PrototypePlan plan = plan_prototypes(*backend, prototypes, grid.height, grid.width);
  const PrototypeOutput head =
      prototypes_forward(*backend, *ctx, prototypes, plan, features.data() + (L - 1) * D, L * D, logits.data());
  const int64_t Ph = plan.head_patches();
  r.logits = Tensor::from_f32({Ph, C}, {head.logits, static_cast<size_t>(Ph * C)});
  r.distances = Tensor::from_f32({Ph, C}, {plan.d2.floats(), static_cast<size_t>(Ph * C)});

  // The anomaly map as `pixood detect` makes it.
  DetectorOptions opt;
  opt.backend = BackendKind::Cpu;
  opt.precision = Precision::FP32;
  opt.scoring = req.variant;
  opt.classes = req.classes;
  opt.label = req.label;
  Detector det = Detector::open(req.model_path, opt);
  const Detection out = det.detect(ImageView(image));
  PIXOOD_CHECK(out.grid_h == plan.out_h && out.grid_w == plan.out_w,
               "reference: the detector ran on a {}x{} grid, the export on {}x{}", out.grid_w, out.grid_h, plan.out_w,
               plan.out_h);
  r.anomaly = Tensor::from_f32({image.height, image.width}, out.anomaly);
  return r;
}

}  // namespace pixood
