// Reference outputs through the CPU stages (logits, distances) and the Detector (the anomaly map).
#include "export/reference_outputs.h"

#include "backend/backend.h"
#include "core/check.h"
#include "pixood/detector.h"
#include "stages/backbone.h"
#include "stages/decoder.h"
#include "stages/prototypes.h"
#include "stages/resample.h"

namespace pixood {

std::vector<float> reference_preprocess(const Image& image, InputSize net, const std::array<float, 3>& mean,
                                        const std::array<float, 3>& std) {
  Preprocessor pre(image.height, image.width, net, mean, std);
  std::vector<float> out(static_cast<size_t>(3) * net.height * net.width);
  pre.run(image, out);
  return out;
}

ReferenceOutputs compute_reference_outputs(const PixoodModel& m, const BackboneWeights& w, const Image& image,
                                           const ReferenceRequest& req) {
  const ArchConfig& a = w.arch;
  auto backend = create_backend("cpu");
  ReferenceOutputs r;
  const std::vector<float> input = reference_preprocess(image, req.net, m.mean, m.std);
  r.input = Tensor::from_f32({1, 3, req.net.height, req.net.width}, input);

  BackboneStage backbone(w, *backend, Precision::F32);
  const PatchGrid grid = backbone.grid_for(req.net.height, req.net.width);
  const int64_t P = grid.patches(), D = a.embed_dim, L = static_cast<int64_t>(m.backbone.taps.size());
  const int64_t C = static_cast<int64_t>(m.classes.size());
  std::vector<float> features(static_cast<size_t>(P * L * D)), logits(static_cast<size_t>(P * C));
  backbone.forward(input.data(), req.net.height, req.net.width, m.backbone.taps, features.data(), TapLayout::Interleaved);
  DecoderStage decoder(m.decoder, L * D, *backend, Precision::F32);
  decoder.forward(features.data(), P, logits.data());
  PrototypeStage prototypes(m.prototypes, m.sim_slope, m.eval_scale_factor, *backend, Precision::F32);
  const PrototypeStage::Output head =
      prototypes.forward(features.data() + (L - 1) * D, L * D, logits.data(), grid.height, grid.width);
  const int64_t Ph = static_cast<int64_t>(head.grid_h) * head.grid_w;
  r.logits = Tensor::from_f32({Ph, C}, {head.logits, static_cast<size_t>(Ph * C)});

  // The squared distances the similarity is made of: the last tap (upsampled by eval_scale_factor as the
  // prototype stage does) through the backend's prototype kernel.
  std::vector<float> e(static_cast<size_t>(Ph * D));
  if (m.eval_scale_factor > 1) {
    Tensor planes = Tensor::zeros(DType::F32, {D, grid.height, grid.width});
    float* pl = planes.mutable_data_as<float>();
    for (int64_t p = 0; p < P; ++p)
      for (int64_t d = 0; d < D; ++d) pl[d * P + p] = features[static_cast<size_t>(p * L * D + (L - 1) * D + d)];
    const double f = m.eval_scale_factor;
    const Tensor up = resample(planes, ResampleMode::Bilinear, head.grid_h, head.grid_w, ResampleScales{f, f});
    const float* u = up.data_as<float>();
    for (int64_t p = 0; p < Ph; ++p)
      for (int64_t d = 0; d < D; ++d) e[static_cast<size_t>(p * D + d)] = u[d * Ph + p];
  } else {
    for (int64_t p = 0; p < P; ++p)
      std::copy_n(features.begin() + p * L * D + (L - 1) * D, D, e.begin() + p * D);
  }
  auto prepared = backend->prepare_prototypes(m.prototypes, Precision::F32);
  r.distances = Tensor::zeros(DType::F32, {Ph, C});
  backend->min_sq_distance(*prepared, e.data(), Ph, D, r.distances.mutable_data_as<float>());

  // The anomaly map as `pixood detect` makes it.
  DetectorOptions opt;
  opt.scoring = std::string(scoring_variant_name(req.variant));
  opt.classes = req.classes;
  opt.label = req.label;
  opt.backend = "cpu";
  opt.precision = "fp32";
  Detector det = Detector::open(req.model_path, opt);
  const Detection out = det.run(image);
  PIXOOD_CHECK(out.grid_h == head.grid_h && out.grid_w == head.grid_w,
               "reference: the detector ran on a {}x{} grid, the export on {}x{}", out.grid_w, out.grid_h, head.grid_w,
               head.grid_h);
  r.anomaly = Tensor::from_f32({image.height, image.width}, out.anomaly);
  return r;
}

}  // namespace pixood
