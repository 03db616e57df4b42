// Latency statistics on hand-computed series, FLOP counts against docs/vit.md / docs/algorithm.md, peak memory
// and the machine description.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <vector>

#include "bench/flops.h"
#include "bench/machine.h"
#include "bench/memory.h"
#include "bench/stats.h"
#include "model/arch.h"
#include "model/random_model.h"
#include "pixood/error.h"

namespace pixood::bench {
namespace {

TEST(BenchStats, OneToFive) {
  const std::vector<double> v = {3, 1, 5, 2, 4};
  const LatencyStats s = latency_stats(v);
  EXPECT_EQ(s.count, 5u);
  EXPECT_DOUBLE_EQ(s.mean_ms, 3.0);
  EXPECT_DOUBLE_EQ(s.min_ms, 1.0);
  EXPECT_DOUBLE_EQ(s.max_ms, 5.0);
  EXPECT_DOUBLE_EQ(s.p50_ms, 3.0);
  EXPECT_NEAR(s.p90_ms, 4.6, 1e-12);   // h = 4·0.9 = 3.6 → 4 + 0.6·(5 − 4)
  EXPECT_NEAR(s.p99_ms, 4.96, 1e-12);  // h = 3.96
  EXPECT_NEAR(s.stddev_ms, std::sqrt(2.5), 1e-12);
  EXPECT_NEAR(s.fps, 1000.0 / 3.0, 1e-9);
}

TEST(BenchStats, UnevenSeriesMatchesNumpyLinear) {
  // np.percentile([10, 0, 5, 20], [50, 90, 99]) = [7.5, 17.0, 19.7]
  const std::vector<double> v = {10, 0, 5, 20};
  const LatencyStats s = latency_stats(v);
  EXPECT_DOUBLE_EQ(s.mean_ms, 8.75);
  EXPECT_NEAR(s.p50_ms, 7.5, 1e-12);
  EXPECT_NEAR(s.p90_ms, 17.0, 1e-12);
  EXPECT_NEAR(s.p99_ms, 19.7, 1e-12);
  EXPECT_NEAR(s.fps, 1000.0 / 8.75, 1e-9);
  EXPECT_DOUBLE_EQ(percentile(v, 0), 0.0);
  EXPECT_DOUBLE_EQ(percentile(v, 100), 20.0);
  EXPECT_NEAR(percentile(v, 25), 3.75, 1e-12);  // h = 0.75 → 0 + 0.75·5
}

TEST(BenchStats, ThousandFramesWithOneSpike) {
  // 999 frames of 10 ms and one of 100 ms: the mean moves, the median does not, p99 interpolates towards the spike
  // only above rank 998 (h = 999·0.99 = 989.01 → 10), and max shows it.
  std::vector<double> v(999, 10.0);
  v.push_back(100.0);
  const LatencyStats s = latency_stats(v);
  EXPECT_NEAR(s.mean_ms, 10.09, 1e-12);
  EXPECT_DOUBLE_EQ(s.p50_ms, 10.0);
  EXPECT_DOUBLE_EQ(s.p99_ms, 10.0);
  EXPECT_NEAR(percentile(v, 99.95), 10.0 + 0.5005 * 90.0, 1e-9);  // h = 998.5005
  EXPECT_DOUBLE_EQ(s.max_ms, 100.0);
}

TEST(BenchStats, SingleValue) {
  const LatencyStats s = latency_stats(std::vector<double>{7.0});
  EXPECT_DOUBLE_EQ(s.p50_ms, 7.0);
  EXPECT_DOUBLE_EQ(s.p99_ms, 7.0);
  EXPECT_DOUBLE_EQ(s.stddev_ms, 0.0);
}

TEST(BenchStats, BadSeries) {
  EXPECT_THROW(latency_stats(std::vector<double>{}), Error);
  EXPECT_THROW(latency_stats(std::vector<double>{1.0, -2.0}), Error);
  EXPECT_THROW(latency_stats(std::vector<double>{std::numeric_limits<double>::quiet_NaN()}), Error);
  EXPECT_THROW(percentile(std::vector<double>{1.0}, 101), Error);
  EXPECT_THROW(percentile(std::vector<double>{1.0}, -1), Error);
}

// docs/vit.md#work-counted, docs/algorithm.md#work-per-frame.
TEST(BenchFlops, ViTSmallAtLabel640) {
  const ArchConfig v2 = find_arch("dinov2_vits14");
  EXPECT_NEAR(backbone_flops(v2, 22, 45), 60.63e9, 0.005e9);  // 630×308, 990 patches, 991 tokens
  EXPECT_DOUBLE_EQ(backbone_flops(v2, 22, 45), 60633907200.0);
  EXPECT_NEAR(backbone_flops(find_arch("dinov2_vits14_reg"), 22, 45), 60.95e9, 0.005e9);
  const ArchConfig v3 = find_arch("dinov3_vits16");
  EXPECT_NEAR(backbone_flops(v3, 20, 40), 46.60e9, 0.005e9);  // 640×320, 800 patches, 805 tokens
  EXPECT_NEAR(prototype_flops(990, 19 * 1000, 384), 14.4e9, 0.05e9);
  EXPECT_DOUBLE_EQ(prototype_flops(990, 19 * 1000, 384), 14446080000.0);
  EXPECT_NEAR(decoder_flops({{1536, 1536}, {1536, 19}}, 990), 4.7e9, 0.05e9);
  EXPECT_DOUBLE_EQ(decoder_flops({{1536, 1536}, {1536, 19}}, 990), 4729190400.0);
}

TEST(BenchFlops, MlpAndSwiGluByHand) {
  ArchConfig a = find_arch("dinov3_vits16");
  a.embed_dim = 64;
  a.depth = 1;
  a.patch = 2;
  a.ffn_hidden = 128;
  a.registers = 0;
  a.ffn = FfnKind::Mlp;
  // P = 4, N = 5: MAC/token = 4·64² + 2·64·128 + 2·5·64 = 33408; ×2×5 = 334080; patch embed 2·4·64·12 = 6144.
  EXPECT_DOUBLE_EQ(backbone_flops(a, 2, 2), 340224.0);
  a.ffn = FfnKind::SwiGLU;  // 4·64² + 3·64·128 + 640 = 41600 → 416000 + 6144
  EXPECT_DOUBLE_EQ(backbone_flops(a, 2, 2), 422144.0);
  EXPECT_THROW(backbone_flops(a, 0, 2), Error);
}

TEST(BenchFlops, CountWorkOfAModel) {
  RandomModelSpec spec;
  spec.arch = "dinov2_vits14";
  spec.depth = 2;
  spec.classes = 3;
  spec.prototypes_per_class = 5;
  spec.np_grid = 40;
  PixoodFile m = make_random_model(spec);
  const ArchConfig a = [] {
    ArchConfig x = find_arch("dinov2_vits14");
    x.depth = 2;
    return x;
  }();
  StageWork w = count_work(a, m, 308, 630);
  EXPECT_EQ(w.grid_h, 22);
  EXPECT_EQ(w.grid_w, 45);
  EXPECT_EQ(w.tokens, 991);
  EXPECT_DOUBLE_EQ(w.backbone, backbone_flops(a, 22, 45));
  const int64_t L = static_cast<int64_t>(m.backbone.taps.size());
  std::vector<std::pair<int64_t, int64_t>> layers;
  for (const DecoderLayer& l : m.decoder) layers.emplace_back(l.weight.dim(1), l.weight.dim(0));
  EXPECT_EQ(layers.front().first, L * 384);
  EXPECT_DOUBLE_EQ(w.decoder, decoder_flops(layers, 990));
  EXPECT_DOUBLE_EQ(w.prototypes, 2.0 * 990 * 15 * 384);
  EXPECT_DOUBLE_EQ(w.total(), w.backbone + w.decoder + w.prototypes);
  m.eval_scale_factor = 2;  // prototypes on the 44×90 grid, the decoder still on 22×45
  w = count_work(a, m, 308, 630);
  EXPECT_EQ(w.head_h, 44);
  EXPECT_EQ(w.head_w, 90);
  EXPECT_DOUBLE_EQ(w.prototypes, 2.0 * 44 * 90 * 15 * 384);
  EXPECT_DOUBLE_EQ(w.decoder, decoder_flops(layers, 990));
}

TEST(BenchMemory, ParsesProcStatus) {
  const std::string status = "Name:\tpixood\nVmPeak:\t  912340 kB\nVmHWM:\t  204800 kB\nVmRSS:\t  102400 kB\n";
  EXPECT_EQ(parse_status_kb(status, "VmHWM"), 204800 * 1024LL);
  EXPECT_EQ(parse_status_kb(status, "VmRSS"), 102400 * 1024LL);
  EXPECT_EQ(parse_status_kb(status, "VmSwap"), -1);
  EXPECT_EQ(parse_status_kb("VmHWM:\tlots\n", "VmHWM"), -1);
}

TEST(BenchMemory, PeakGrowsWithTouchedMemory) {
  const MemoryUsage before = memory_usage();
  ASSERT_GT(before.peak_rss_bytes, 0);
  ASSERT_FALSE(before.source.empty());
  constexpr size_t kBytes = size_t{96} << 20;
  std::vector<char> block(kBytes);
  std::memset(block.data(), 1, block.size());
  const MemoryUsage after = memory_usage();
  volatile char sink = block[kBytes / 2];
  (void)sink;
  EXPECT_GE(after.peak_rss_bytes, before.current_rss_bytes + static_cast<int64_t>(kBytes) - (8 << 20));
  EXPECT_GE(after.peak_rss_bytes, before.peak_rss_bytes);
}

TEST(BenchMachine, ParsesX86AndArmCpuinfo) {
  const std::string x86 =
      "processor\t: 0\nvendor_id\t: GenuineIntel\nmodel name\t: Intel(R) Xeon(R) Processor\nphysical id\t: 0\n"
      "core id\t\t: 0\nflags\t\t: fpu sse4_2 avx avx2 fma avx512f avx512_bf16 amx_bf16 amx_tile\n\n"
      "processor\t: 1\nmodel name\t: Intel(R) Xeon(R) Processor\nphysical id\t: 0\ncore id\t\t: 1\n"
      "flags\t\t: fpu sse4_2 avx avx2 fma avx512f avx512_bf16 amx_bf16 amx_tile\n\n"
      "processor\t: 2\nmodel name\t: Intel(R) Xeon(R) Processor\nphysical id\t: 0\ncore id\t\t: 1\n\n";
  const MachineInfo m = parse_cpuinfo(x86);
  EXPECT_EQ(m.cpu_model, "Intel(R) Xeon(R) Processor");
  EXPECT_EQ(m.logical_cpus, 3);
  EXPECT_EQ(m.physical_cores, 2);  // processors 1 and 2 share core 1 (hyper-threads)
  EXPECT_EQ(m.isa, (std::vector<std::string>{"sse4_2", "avx", "avx2", "fma", "avx512f", "avx512_bf16", "amx_tile", "amx_bf16"}));
  const std::string arm =
      "processor\t: 0\nmodel name\t: ARMv8 Processor rev 1 (v8l)\nBogoMIPS\t: 62.50\n"
      "Features\t: fp asimd evtstrm aes pmull sha1 sha2 crc32 atomics fphp asimdhp cpuid asimdrdm lrcpc dcpop asimddp\n"
      "CPU implementer\t: 0x41\nCPU part\t: 0xd42\n\nprocessor\t: 1\nCPU implementer\t: 0x41\nCPU part\t: 0xd42\n";
  const MachineInfo j = parse_cpuinfo(arm);
  EXPECT_EQ(j.logical_cpus, 2);
  EXPECT_EQ(j.physical_cores, 2);
  EXPECT_EQ(j.isa, (std::vector<std::string>{"asimd", "fphp", "asimdhp", "asimddp"}));
  const MachineInfo here = machine_info();
  EXPECT_GT(here.logical_cpus, 0);
  EXPECT_FALSE(here.os.empty());
}

}  // namespace
}  // namespace pixood::bench
