// The int8 path probe: one small oneDNN s8 × s8 → s32 matmul whose 16-bit pair sums would saturate.
#include "backend/cpu/int8_path.h"

#include <dnnl.hpp>

#include <algorithm>
#include <atomic>
#include <cstring>
#include <vector>

#include "backend/cpu/onednn_context.h"
#include "core/check.h"

namespace pixood::cpu {

namespace {

using dnnl::memory;
using tag = memory::format_tag;
using dt = memory::data_type;

// src = 127 everywhere, weights = w: exact when every int32 equals k · 127 · w.
bool product_exact(int8_t w) {
  const auto& ctx = OneDnnContext::get();
  constexpr int64_t m = 64, k = 128, n = 64;
  const memory::desc src({m, k}, dt::s8, tag::ab), dst({m, n}, dt::s32, tag::ab);
  const auto pd = dnnl::matmul::primitive_desc(
      dnnl::matmul::desc(src, memory::desc({k, n}, dt::s8, tag::any), dst), ctx.engine);
  dnnl::stream stream(ctx.engine);
  std::vector<int8_t> a(static_cast<size_t>(m * k), 127), b(static_cast<size_t>(k * n), w);
  std::vector<int32_t> c(static_cast<size_t>(m * n), 0);
  memory plain(memory::desc({k, n}, dt::s8, tag::ab), ctx.engine, b.data());
  memory packed(pd.weights_desc(), ctx.engine);
  dnnl::reorder(plain, packed).execute(stream, plain, packed);
  memory ms(src, ctx.engine, a.data()), md(dst, ctx.engine, c.data());
  dnnl::matmul(pd).execute(stream, {{DNNL_ARG_SRC, ms}, {DNNL_ARG_WEIGHTS, packed}, {DNNL_ARG_DST, md}});
  stream.wait();
  const int32_t want = static_cast<int32_t>(k * 127 * w);
  return std::all_of(c.begin(), c.end(), [&](int32_t v) { return v == want; });
}

Int8Path probe() {
  try {
    if (product_exact(127)) return Int8Path::Exact8;
    if (product_exact(64)) return Int8Path::Pairs16;
  } catch (const dnnl::error&) {
  }
  return Int8Path::None;
}

std::atomic<int> forced_path{-1};

}  // namespace

Int8Path probed_int8_path() {
  static const Int8Path path = probe();
  return path;
}

Int8Path int8_path() {
  const int forced = forced_path.load(std::memory_order_relaxed);
  return forced >= 0 ? static_cast<Int8Path>(forced) : probed_int8_path();
}

int int8_weight_max(Int8Path path) {
  switch (path) {
    case Int8Path::Exact8: return 127;
    case Int8Path::Pairs16: return 64;
    case Int8Path::None: return 0;
  }
  return 0;
}

std::string_view int8_path_name(Int8Path path) {
  switch (path) {
    case Int8Path::Exact8: return "int8 products summed in int32 (VNNI / AMX), 8-bit weights";
    case Int8Path::Pairs16: return "int8 products in 16-bit pairs (no VNNI), 7-bit weights";
    case Int8Path::None: return "no int8 matmul";
  }
  return "?";
}

void set_int8_path_for_testing(std::optional<Int8Path> path) {
  if (path) {
    const Int8Path probed = probed_int8_path();
    PIXOOD_CHECK(probed != Int8Path::None && !(path == Int8Path::Exact8 && probed != Int8Path::Exact8) &&
                     path != Int8Path::None,
                 "int8 path '{}' is not available on this CPU (probed: {})", int8_path_name(*path),
                 int8_path_name(probed));
  }
  forced_path.store(path ? static_cast<int>(*path) : -1, std::memory_order_relaxed);
}

}  // namespace pixood::cpu
