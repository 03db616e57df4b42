// pixood::Backbone — a frozen DINOv2 / DINOv3 ViT loaded from its original .pth or Hugging Face safetensors
// file, producing get_intermediate_layers(taps, norm=True) patch features.
//
// Contract:
// - load() reads the file once (format from its content), checks every key and shape against the architecture,
//   and prepares the weights on the chosen backend. Errors are pixood::Error naming the file and key.
// - extract() takes an ImageNet-normalised [3, H, W] float tensor and returns [L, h, w, D] features
//   (L = number of taps, in tap order; h = H / patch, w = W / patch).
// - One thread at a time: a Backbone reuses its buffers across calls (one plan per input size, the last few
//   sizes kept). Use one Backbone per thread.
#pragma once
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "pixood/image.h"
#include "pixood/options.h"

namespace pixood {

struct BackboneOptions {
  std::string arch;            // torch-hub name (dinov2_vits14, dinov2_vits14_reg, dinov3_vits16, ...); "" = from file
  int heads = 0;               // attention heads; 0 = config.json beside the file, else the named architecture
  std::optional<PosInterp> pos_interp;  // DINOv2 override; unset = the file's reference
  BackendKind backend = BackendKind::Cpu;
  Precision precision = Precision::FP32;
  int threads = 0;             // threads of this Backbone's calls; 0 = the process default
};

struct BackboneInfo {
  std::string arch;        // named architecture, or "custom ..." for a file that matches none
  Family family = Family::DINOv2;
  std::string format;      // display text: pytorch | safetensors (the file's container, as read)
  std::string layout;      // display text: original torch-hub | Hugging Face (its key names)
  std::optional<PosInterp> pos_interp;  // DINOv2; unset for DINOv3 (RoPE, shown as "rope")
  int embed_dim = 0, depth = 0, heads = 0, patch = 0, registers = 0;
  float ln_eps = 0;
};

class Backbone {
 public:
  static Backbone load(const std::string& path, const BackboneOptions& options = {});
  Backbone(Backbone&&) noexcept;
  Backbone& operator=(Backbone&&) noexcept;
  ~Backbone();

  const BackboneInfo& info() const;
  // Patch grid {h, w} for an H×W input; throws when DINOv2's multiple-of-patch rule fails or the input is
  // smaller than one patch.
  std::pair<int, int> grid(int height, int width) const;
  // input [3, H, W] (normalised) → out [L, h, w, D].
  void extract(const float* input, int height, int width, std::span<const int> taps, std::vector<float>& out);
  // `pixood features`: the image as PixOOD feeds it at resolution label `label` (resized to the label's patch
  // grid with `rounding`; ImageNet-normalised) through extract(). Empty taps: the last block of each
  // quarter. Returns the grid {h, w}; out is [L, h, w, D].
  std::pair<int, int> features(const Image& image, int label, std::span<const int> taps, std::vector<float>& out,
                               Rounding rounding = Rounding::Paper);

 private:
  struct Impl;
  explicit Backbone(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace pixood
