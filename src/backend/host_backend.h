// HostBackend: what the backends whose buffers are host memory (ref, cpu) share — allocation, copies, and the
// kernels that have one host implementation for both (preprocessing, patch embedding, token assembly, the
// eval-scale resampling, the similarity).
#pragma once
#include "backend/backend.h"

namespace pixood {

class HostBackend : public Backend {
 public:
  bool host_memory() const override { return true; }
  Buffer allocate(size_t bytes) override;
  void upload(Buffer& dst, size_t dst_offset, const void* src, size_t bytes) override;
  void download(void* dst, const Buffer& src, size_t src_offset, size_t bytes) override;

  void preprocess(ExecContext& ctx, const PreprocessArgs& args) override;
  void patch_embed(ExecContext& ctx, const PreparedLinear& proj, const PatchEmbedArgs& args) override;
  void embed_tokens(ExecContext& ctx, const EmbedTokensArgs& args) override;
  void resample_rows(ExecContext& ctx, Resampler& resample, const ResampleRowsArgs& args) override;
  void similarity(ExecContext& ctx, const float* d2, int64_t n, float slope, float* sims) override;

 protected:
  std::unique_ptr<ExecContext> make_context() override;
};

}  // namespace pixood
