// cuDNN's fused scaled-dot-product attention (flash attention) on the backend's packed qkv layout: the second
// fp16/bf16 attention path (SessionOptions::attention = cudnn). cudnn_attention.cpp says what it builds.
#pragma once
#include "backend/cuda/cuda_context.h"
#include "backend/cuda/kernels.h"

namespace pixood::cuda {

// Whether this build has it (a CUDA build with cuDNN 9; never cuda-emu).
bool cudnn_attention_built();
// As attention() for fp16 / bf16 without RoPE, on the context's stream; throws with the reason where unavailable.
void cudnn_attention(CudaContext& ctx, const AttentionArgs& a);

}  // namespace pixood::cuda
