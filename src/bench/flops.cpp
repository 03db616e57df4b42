// Analytic FLOP counts per stage.
#include "bench/flops.h"

#include "backend/resample.h"
#include "core/check.h"
#include "model/pixood_file.h"

namespace pixood::bench {

double backbone_flops(const ArchConfig& arch, int grid_h, int grid_w) {
  PIXOOD_CHECK(grid_h > 0 && grid_w > 0, "FLOP count: empty patch grid {}x{}", grid_w, grid_h);
  const double D = arch.embed_dim, H = arch.ffn_hidden, p = arch.patch;
  const double P = static_cast<double>(grid_h) * grid_w;
  const double N = P + arch.prefix_tokens();
  const double ffn_mac = (arch.ffn == FfnKind::SwiGLU ? 3.0 : 2.0) * D * H;
  const double mac_per_token = 4.0 * D * D + ffn_mac + 2.0 * N * D;
  const double blocks = 2.0 * mac_per_token * N * arch.depth;
  const double patch_embed = 2.0 * P * D * 3.0 * p * p;
  return blocks + patch_embed;
}

double decoder_flops(const std::vector<std::pair<int64_t, int64_t>>& layers, int64_t rows) {
  double f = 0;
  for (const auto& [in, out] : layers) f += 2.0 * static_cast<double>(rows) * static_cast<double>(in) * static_cast<double>(out);
  return f;
}

double prototype_flops(int64_t rows, int64_t total_prototypes, int64_t dim) {
  return 2.0 * static_cast<double>(rows) * static_cast<double>(total_prototypes) * static_cast<double>(dim);
}

StageWork count_work(const ArchConfig& arch, const PixoodFile& model, int in_h, int in_w) {
  StageWork w;
  w.grid_h = in_h / arch.patch;
  w.grid_w = in_w / arch.patch;
  const int f = model.eval_scale_factor;
  w.head_h = f > 1 ? scaled_size(w.grid_h, f) : w.grid_h;
  w.head_w = f > 1 ? scaled_size(w.grid_w, f) : w.grid_w;
  w.tokens = static_cast<int64_t>(w.grid_h) * w.grid_w + arch.prefix_tokens();
  w.backbone = backbone_flops(arch, w.grid_h, w.grid_w);
  std::vector<std::pair<int64_t, int64_t>> layers;
  for (const DecoderLayer& l : model.decoder) layers.emplace_back(l.weight.dim(1), l.weight.dim(0));
  // The decoder runs on the backbone grid; the logits are upsampled afterwards.
  w.decoder = decoder_flops(layers, static_cast<int64_t>(w.grid_h) * w.grid_w);
  int64_t k = 0;
  for (const Tensor& t : model.prototypes) k += t.dim(0);
  w.prototypes = prototype_flops(static_cast<int64_t>(w.head_h) * w.head_w, k, arch.embed_dim);
  return w;
}

}  // namespace pixood::bench
