// Types shared by the stages of `pixood fit`: a training frame as the feature cache hands it out, and progress.
#pragma once
#include <cstdint>
#include <functional>
#include <string>

#include <vector>

#include "core/rng.h"
#include "core/tensor.h"

namespace pixood {

// One frame after feature extraction: the interleaved tap features on its patch grid and the pixel labels at the
// network input size (nearest-resized train ids, 255 = ignore).
struct TrainFrame {
  Tensor features;  // [h, w, L·D] f32
  Tensor labels;    // [H, W] u8, H = h · p, W = w · p
};
using TrainFrameSource = std::function<TrainFrame(size_t index)>;

// done / total of the current stage, with a short note (loss, frame name).
using FitProgress = std::function<void(int64_t done, int64_t total, const std::string& note)>;

// Fisher–Yates with pixood::Rng (the same permutation on every platform).
void seeded_shuffle(std::vector<size_t>& values, Rng& rng);
// A uniform index in [0, n) (n > 0).
size_t seeded_index(Rng& rng, size_t n);

}  // namespace pixood
