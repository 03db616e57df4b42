// The kernels ref and cpu share, and host memory.
#include "backend/host_backend.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <new>

#include <sys/mman.h>

#include "backend/host_preprocess.h"
#include "backend/resample.h"
#include "core/check.h"
#include "core/thread_pool.h"

namespace pixood {

namespace {

void release_host(void* data, void*) { std::free(data); }
void release_mapped(void* data, void* bytes) { ::munmap(data, reinterpret_cast<size_t>(bytes)); }

// Buffers from this size on are mapped pages of their own: a plan evicted from the cache gives its memory back to
// the system at once, where malloc would keep it in its heap (glibc raises its mmap threshold to the size of each
// block freed, so after the first eviction the buffers of later plans would come from the heap and fragment it).
// AddressSanitizer builds keep malloc, whose blocks it guards with redzones.
#if defined(__SANITIZE_ADDRESS__)
#define PIXOOD_HOST_MALLOC_ONLY 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define PIXOOD_HOST_MALLOC_ONLY 1
#endif
#endif
#ifdef PIXOOD_HOST_MALLOC_ONLY
constexpr size_t kMappedFrom = SIZE_MAX;
#else
constexpr size_t kMappedFrom = size_t{256} << 10;
#endif

}  // namespace

Buffer HostBackend::allocate(size_t bytes) {
  constexpr size_t kAlign = 64;
  const size_t rounded = std::max<size_t>(kAlign, (bytes + kAlign - 1) / kAlign * kAlign);
  if (rounded >= kMappedFrom) {  // zero-filled by the kernel, page-aligned
    void* p = ::mmap(nullptr, rounded, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    return Buffer(p, bytes, release_mapped, reinterpret_cast<void*>(rounded), this);
  }
  void* p = std::aligned_alloc(kAlign, rounded);
  if (!p) throw std::bad_alloc();
  std::memset(p, 0, rounded);
  return Buffer(p, bytes, release_host, nullptr, this);
}

void HostBackend::upload(Buffer& dst, size_t dst_offset, const void* src, size_t bytes) {
  check_buffer(dst, "upload");
  PIXOOD_CHECK(dst_offset + bytes <= dst.bytes(), "upload: {} bytes at {} into a buffer of {}", bytes, dst_offset,
               dst.bytes());
  if (bytes) std::memcpy(static_cast<char*>(dst.data()) + dst_offset, src, bytes);
}

void HostBackend::download(void* dst, const Buffer& src, size_t src_offset, size_t bytes) {
  check_buffer(src, "download");
  PIXOOD_CHECK(src_offset + bytes <= src.bytes(), "download: {} bytes at {} from a buffer of {}", bytes, src_offset,
               src.bytes());
  if (bytes) std::memcpy(dst, static_cast<const char*>(src.data()) + src_offset, bytes);
}

std::unique_ptr<ExecContext> HostBackend::make_context() { return std::make_unique<ExecContext>(); }

void HostBackend::preprocess(ExecContext&, const PreprocessArgs& a) {
  preprocess_into(a.image, a.resize, a.norm.mean, a.norm.std, a.staging, a.out);
}

void HostBackend::patch_embed(ExecContext& ctx, const PreparedLinear& proj, const PatchEmbedArgs& a) {
  const int p = a.patch, gw = a.grid.width, height = a.height, width = a.width;
  const int64_t P = a.grid.patches(), row = 3LL * p * p;
  const float* input = a.input;
  float* patches = a.patches;
  // im2col in the conv weight's (channel, ky, kx) order.
  parallel_blocks(P, block_size_for(P, 16), [&](int64_t lo, int64_t hi) {
    for (int64_t t = lo; t < hi; ++t) {
      const int py = static_cast<int>(t / gw), px = static_cast<int>(t % gw);
      float* dst = patches + t * row;
      for (int ch = 0; ch < 3; ++ch) {
        for (int ky = 0; ky < p; ++ky) {
          const float* src = input + (static_cast<int64_t>(ch) * height + py * p + ky) * width + px * p;
          std::memcpy(dst + (ch * p + ky) * p, src, sizeof(float) * static_cast<size_t>(p));
        }
      }
    }
  });
  linear(ctx, proj, patches, P, a.tokens, Epilogue{});
}

void HostBackend::embed_tokens(ExecContext&, const EmbedTokensArgs& a) {
  float* x = a.x;
  const int64_t dim = a.dim, num_registers = a.num_registers, patches = a.patches;
  const float *cls = a.cls, *pos_cls = a.pos_cls, *registers = a.registers, *pos_patch = a.pos_patch;
  std::copy(cls, cls + dim, x);
  if (pos_cls) {
    for (int64_t i = 0; i < dim; ++i) x[i] += pos_cls[i];
  }
  const int64_t prefix = 1 + num_registers;
  if (pos_patch) {
    float* p = x + prefix * dim;
    for (int64_t i = 0; i < patches * dim; ++i) p[i] += pos_patch[i];
  }
  // Registers come after the position add, so they carry none.
  if (num_registers) std::copy(registers, registers + num_registers * dim, x + dim);
}

void HostBackend::resample_rows(ExecContext&, Resampler& resample, const ResampleRowsArgs& a) {
  const float* in = a.in;
  const int64_t channels = a.channels, in_stride = a.in_pitch();
  float *out = a.out, *planes = a.planes;
  const PlanarDims i = resample.input(), o = resample.output();
  PIXOOD_CHECK(i.channels == channels, "resample_rows: {} channels, the resampler has {}", channels, i.channels);
  const int64_t P = static_cast<int64_t>(i.height) * i.width, Po = static_cast<int64_t>(o.height) * o.width;
  float* planes_in = planes;
  float* planes_out = planes + P * channels;
  // [P, C] rows (with a stride) → [C, h, w] planes, resample, back to rows.
  for (int64_t p = 0; p < P; ++p)
    for (int64_t c = 0; c < channels; ++c) planes_in[c * P + p] = in[p * in_stride + c];
  resample.run({planes_in, static_cast<size_t>(P * channels)}, {planes_out, static_cast<size_t>(Po * channels)});
  for (int64_t p = 0; p < Po; ++p)
    for (int64_t c = 0; c < channels; ++c) out[p * channels + c] = planes_out[c * Po + p];
}

void HostBackend::similarity(ExecContext&, const float* d2, int64_t n, float slope, float* sims) {
  for (int64_t i = 0; i < n; ++i) sims[i] = 1.0f / (1.0f + slope * std::sqrt(d2[i]));
}

}  // namespace pixood
