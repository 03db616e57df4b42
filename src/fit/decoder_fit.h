// Decoder training (docs/algorithm.md#decoder): a per-patch MLP of Linear(+GELU) layers, its logits upsampled to the
// network input resolution and compared with the pixel labels by cross-entropy (ignore 255), AdamW.
#pragma once
#include <array>
#include <cstdint>
#include <map>
#include <span>
#include <vector>

#include "fit/adamw.h"
#include "fit/fit_types.h"
#include "fit/train_ops.h"
#include "stages/decoder.h"

namespace pixood {

struct MlpShape {
  int64_t in = 0, out = 0;
  bool gelu = false;  // exact GELU after the layer
};
// The original's decoder: 1×1 conv L·D → L·D, GELU, 1×1 conv L·D → C.
std::vector<MlpShape> original_decoder_shape(int64_t input_dim, int classes);

template <class T>
struct Mlp {
  explicit Mlp(std::vector<MlpShape> layer_shapes);  // zero weights
  std::vector<MlpShape> shapes;
  std::vector<std::vector<T>> weight, bias;  // per layer [out, in], [out]
  int64_t input_dim() const { return shapes.front().in; }
  int classes() const { return static_cast<int>(shapes.back().out); }
};
// PyTorch's default Conv2d / Linear initialisation: weight and bias U(−1/√in, 1/√in), from Rng(seed).
void init_mlp_default(Mlp<float>& net, uint64_t seed);
std::vector<DecoderLayer> mlp_to_layers(const Mlp<float>& net);

// A frame of a training batch: features on the patch grid, labels at the network input size.
template <class T>
struct SegFrame {
  const T* features = nullptr;  // [grid_h · grid_w, in]
  int grid_h = 0, grid_w = 0;
  const uint8_t* labels = nullptr;  // [height, width]
  int height = 0, width = 0;
};

// Buffers of one batch, reused across steps (sized by the largest batch seen).
template <class T>
struct MlpWorkspace {
  std::vector<T> input;                   // [N, in]: the batch's patches, frame after frame
  std::vector<std::vector<T>> pre, post;  // per layer [N, out]: the Linear output, and GELU of it
  std::vector<std::vector<T>> grad_w, grad_b;
  std::vector<T> pixels, scratch, delta, delta_next;
  std::map<std::array<int, 4>, BilinearUpsampler> upsamplers;
};

// torch.nn.CrossEntropyLoss(ignore_index=255) of the batch (loss summed over all valid pixels of all frames,
// divided by their count); with `backward`, the gradients of that mean land in ws.grad_w / ws.grad_b. A batch
// without a valid pixel gives valid = 0 and zero gradients (the original would produce NaN there).
template <class T>
CrossEntropySum mlp_batch_loss(const Mlp<T>& net, std::span<const SegFrame<T>> frames, MlpWorkspace<T>& ws,
                               bool backward);

struct DecoderTrainOptions {
  int epochs = 30;             // the original's backbone_lp experiment
  int batch = 4;               // INPUT.BATCH_SIZE
  double lr = 1e-4;            // OPTIMIZER.LR, constant (SCHEDULER: none)
  double weight_decay = 5e-4;  // OPTIMIZER.WEIGHT_DECAY (defaults.py)
  uint64_t seed = 42;          // initialisation and shuffling
};

struct DecoderFitResult {
  std::vector<DecoderLayer> layers;
  std::vector<double> epoch_loss;  // mean over the epoch's batches of the batch loss
  int64_t steps = 0;
};

// Trains from `frames` frames handed out by `source` (re-read every epoch), shuffled each epoch with a seeded
// permutation, batches of options.batch frames (the last batch may be smaller).
DecoderFitResult train_decoder(size_t frames, const TrainFrameSource& source, int64_t input_dim, int classes,
                               const DecoderTrainOptions& options, const FitProgress& progress = {});

}  // namespace pixood
