// One layer of the decoder MLP as a model file stores it (prepared for a backend by stages/decoder.h).
#pragma once
#include "core/tensor.h"

namespace pixood {

struct DecoderLayer {
  Tensor weight;  // [out, in] f32
  Tensor bias;    // [out] f32 (may be empty)
  bool gelu = false;  // exact-erf GELU after this layer
};

}  // namespace pixood
