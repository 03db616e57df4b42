// The CUDA backend, on a GPU (`cuda`) and executed on the CPU (`cuda-emu`: the same sources against the emulation
// of src/backend/cuda_emu). Without a GPU: the registration rule, the errors a machine without one gives, and the
// plugin (it loads and resolves every symbol; a process working on the CPU maps neither plugin nor the CUDA
// libraries), tested for real; every `cuda` case is SKIPPED with the reason printed (never counted as passed), and
// the same tests run on `cuda-emu`. Reference: a cpu fp32 Session on the same model and image. Tolerances on the
// anomaly map, max |diff|: fp32 1e-3 (fp32 GEMMs in another order, the attention's online softmax), fp16 and bf16
// 1e-2 (16-bit operands, fp32 accumulation); the maps must vary (a saturated map would prove nothing).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "backend/cuda_emu/emu_api.h"
#include "backend/cuda/capabilities.h"
#include "backend/cuda/probe.h"
#include "backend/cuda_emu/probe.h"
#include "model/random_model.h"
#include "model/random_weights.h"
#include "pixood/model.h"
#include "pixood/runtime.h"
#include "support/backends.h"
#include "support/test_support.h"
#include "support/varied.h"

namespace pixood {
namespace {

// Why the GPU tests cannot run here ("" where they can).
std::string no_gpu_reason() {
  if (!cuda_plugin::built()) return "this build has no CUDA backend (PIXOOD_CUDA=OFF, or no nvcc at configure time)";
  if (cuda_plugin::device_count() == 0) return "no usable GPU (" + cuda_plugin::device_status() + ")";
  return "";
}

// The shared objects this process has mapped (/proc/self/maps), one path per line.
std::string mapped_files() {
  std::ifstream f("/proc/self/maps");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// A 2-block random model of the architecture (ViT-S width), `classes` classes × 40 prototypes, label 112: the
// shared varied test model (support/varied.h: de-saturated by calibration, so the maps vary over an image).
std::string random_model_file(const test::TempDir& tmp, const std::string& arch, int classes = 4,
                              int eval_scale = 1) {
  RandomModelSpec s = test::small_varied_spec();
  s.arch = arch;
  s.classes = classes;
  return test::write_varied_model(
      tmp, arch + "_" + std::to_string(classes) + "_" + std::to_string(eval_scale) + ".pixood", s, eval_scale);
}

double map_tolerance(Precision p) { return p == Precision::FP32 ? 1e-3 : 1e-2; }

TEST(CudaRegistration, CudaIsRegisteredExactlyWhenAGpuIsUsable) {
  const std::vector<BackendKind> b = available_backends();
  const bool listed = std::find(b.begin(), b.end(), BackendKind::Cuda) != b.end();
  EXPECT_EQ(listed, no_gpu_reason().empty()) << no_gpu_reason();
  EXPECT_EQ(backend_available(BackendKind::Cuda), listed);
  bool has_case = false;
  for (const test::BackendCase& c : test::backend_cases(true)) has_case |= c.kind == BackendKind::Cuda;
  EXPECT_EQ(has_case, listed);  // the backend-parameterised suites run on cuda exactly when it is registered
}

TEST(CudaRegistration, WithoutAGpuTheErrorSaysWhatAndWhy) {
  if (backend_available(BackendKind::Cuda)) GTEST_SKIP() << "a GPU is usable here: this test covers machines without one";
  const std::string e = test::error_of([] { get_backend(BackendKind::Cuda); });
  EXPECT_NE(e.find("backend 'cuda' is not available"), std::string::npos) << e;
  EXPECT_NE(e.find("this build has: ref, cpu"), std::string::npos) << e;
  if (cuda_plugin::built())
    EXPECT_NE(e.find("built with CUDA, but no usable GPU: " + cuda_plugin::device_status()), std::string::npos) << e;
  else
    EXPECT_NE(e.find("this build has no CUDA: configure with -DPIXOOD_CUDA=ON"), std::string::npos) << e;
  test::expect_error([] { backend_precisions(BackendKind::Cuda); }, "backend 'cuda' is not available");
  // A Session asking for it fails the same way, naming the backend.
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  SessionOptions o;
  o.backend = BackendKind::Cuda;
  test::expect_error([&] { (void)model.session(o); }, "backend 'cuda' is not available");
}

TEST(CudaRegistration, CudaEmuIsOfferedOnlyWhenAskedFor) {
  if (!cuda_plugin::emu_present()) GTEST_SKIP() << "this build has no cuda-emu: " << cuda_plugin::emu_status();
  const char* was = std::getenv("PIXOOD_CUDA_EMU");
  unsetenv("PIXOOD_CUDA_EMU");
  EXPECT_FALSE(cuda_plugin::emu_enabled());
  EXPECT_NE(cuda_plugin::emu_status().find("PIXOOD_CUDA_EMU=1"), std::string::npos) << cuda_plugin::emu_status();
  setenv("PIXOOD_CUDA_EMU", "1", 1);
  EXPECT_TRUE(cuda_plugin::emu_enabled()) << cuda_plugin::emu_status();
  if (was) setenv("PIXOOD_CUDA_EMU", was, 1); else unsetenv("PIXOOD_CUDA_EMU");
  EXPECT_EQ(parse_backend("cuda-emu"), BackendKind::CudaEmu);
}

// Listing the backend cases (what the parameterised suites do during InitGoogleTest) loads no plugin, and CPU work
// maps none of it. The check runs in a child process (this binary again, filtered to this test): a run of the
// whole binary in one process (as on a GPU machine) has loaded the plugins for the other tests.
TEST(CudaPlugin, CpuWorkMapsNoCudaLibrary) {
  if (std::getenv("PIXOOD_CHILD_CPU_WORK") == nullptr) {
    char self[4096] = {};
    const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
    ASSERT_GT(n, 0);
    const std::string cmd = "PIXOOD_CHILD_CPU_WORK=1 '" + std::string(self) +
                            "' --gtest_filter=CudaPlugin.CpuWorkMapsNoCudaLibrary --gtest_brief=1";
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
    return;
  }
  (void)test::backend_cases(true);  // lists cuda-emu (and cuda on a GPU) without loading them
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  SessionOptions o;
  o.backend = BackendKind::Cpu;
  (void)model.session(o).detect(test::random_image(64, 48, 3));
  (void)available_backends();  // the driver probe runs; the plugins stay unloaded
  (void)backend_available(BackendKind::Cuda);
  const std::string maps = mapped_files();
  EXPECT_EQ(maps.find("libpixood_cuda"), std::string::npos) << maps;  // also libpixood_cuda_emu
  EXPECT_EQ(maps.find("libcublas"), std::string::npos) << maps;
  EXPECT_EQ(maps.find("libcudart"), std::string::npos) << maps;
}

TEST(CudaPlugin, LoadsAndResolvesEverySymbolWithoutAGpu) {
  if (!cuda_plugin::built()) GTEST_SKIP() << no_gpu_reason();
  // The plugin's own CUDA runtime answers (cudaGetDeviceCount): on a machine without a driver it says so.
  const std::string status = cuda_plugin::plugin_device_status();
  EXPECT_FALSE(status.empty());
  if (cuda_plugin::device_count() == 0) {
    EXPECT_TRUE(status.find("no usable CUDA driver or device") != std::string::npos ||
                status.find("no CUDA device") != std::string::npos ||
                status.find("compute capability") != std::string::npos) << status;
  }
  EXPECT_NE(mapped_files().find("libpixood_cuda.so"), std::string::npos);  // loaded now, from plugin_path()
  EXPECT_NE(mapped_files().find(cuda_plugin::plugin_path()), std::string::npos) << cuda_plugin::plugin_path();
}

TEST(CudaHostSide, MakeBackendWithoutADeviceRefusesWithTheStatus) {
  if (cuda_plugin::device_count() > 0) GTEST_SKIP() << "a GPU is usable here (" << cuda_plugin::device_status() << ")";
  const std::string status = cuda_plugin::device_status();
  EXPECT_FALSE(status.empty());
  if (cuda_plugin::built()) {
    EXPECT_NE(status.find("no NVIDIA driver"), std::string::npos) << status;
  }
  EXPECT_EQ(cuda_plugin::device_count(), 0);  // asked twice: the probe is cached and stays 0
  test::expect_error([] { (void)cuda_plugin::make_backend(); }, "the cuda backend has no device: " + status);
}

TEST(CudaHostSide, GraphSwitch) {
  if (!cuda_plugin::built()) GTEST_SKIP() << no_gpu_reason();
  const bool before = cuda_plugin::graphs_enabled();
  cuda_plugin::set_graphs_enabled(false);
  EXPECT_FALSE(cuda_plugin::graphs_enabled());
  cuda_plugin::set_graphs_enabled(true);
  EXPECT_TRUE(cuda_plugin::graphs_enabled());
  cuda_plugin::set_graphs_enabled(before);
}

// ---- On a GPU (cuda) and on its emulation (cuda-emu) -------------------------------------------------------------

struct DeviceCase {
  BackendKind kind;
  Precision precision;
};

std::string device_case_name(const ::testing::TestParamInfo<DeviceCase>& i) {
  return test::backend_case_name({i.param.kind, i.param.precision});
}

std::vector<DeviceCase> device_cases() {
  std::vector<DeviceCase> out;
  for (BackendKind k : {BackendKind::Cuda, BackendKind::CudaEmu})
    for (Precision p : all_precisions())
      if (cuda::computes(p)) out.push_back({k, p});
  return out;
}

// Skips a case whose backend is not here, saying why.
#define PIXOOD_SKIP_UNLESS_DEVICE(kind)                                                                  \
  do {                                                                                                   \
    test::register_test_backends();                                                                      \
    if ((kind) == BackendKind::Cuda && !no_gpu_reason().empty()) GTEST_SKIP() << "needs a CUDA GPU: " << no_gpu_reason(); \
    if ((kind) == BackendKind::CudaEmu && !cuda_plugin::emu_present())                                   \
      GTEST_SKIP() << "this build has no cuda-emu: " << cuda_plugin::emu_status();                        \
  } while (0)

void set_graphs(BackendKind kind, bool on) {
  if (kind == BackendKind::Cuda) cuda_plugin::set_graphs_enabled(on);
  else cuda_plugin::set_emu_graphs_enabled(on);
}

class DeviceFrame : public ::testing::TestWithParam<DeviceCase> {};

TEST_P(DeviceFrame, DetectMatchesCpuFp32) {
  const auto [kind, p] = GetParam();
  PIXOOD_SKIP_UNLESS_DEVICE(kind);
  test::TempDir tmp;
  for (const std::string arch : {"dinov2_vits14", "dinov3_vits16"}) {
    const Model model = Model::open(random_model_file(tmp, arch));
    const Image img = test::random_image(200, 100, 5);
    for (Scoring v : {Scoring::Lut, Scoring::Exact}) {
      SessionOptions ref;
      ref.backend = BackendKind::Cpu;
      ref.scoring = v;
      const Detection want = model.session(ref).detect(img);
      SessionOptions o = ref;
      o.backend = kind;
      o.precision = p;
      const Detection got = model.session(o).detect(img);
      EXPECT_TRUE(test::close_and_varied(got.anomaly, want.anomaly, map_tolerance(p)))
          << arch << " " << name(p) << " " << name(v);
    }
  }
}

// The first frame of a plan runs eagerly and is captured; later frames replay the graph with their own image.
TEST_P(DeviceFrame, GraphReplaysEqualTheEagerFrameAndAreCounted) {
  const auto [kind, p] = GetParam();
  PIXOOD_SKIP_UNLESS_DEVICE(kind);
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  const Image a = test::random_image(200, 100, 6), b = test::random_image(200, 100, 7);
  SessionOptions o;
  o.backend = kind;
  o.precision = p;
  o.class_scores = true;
  o.class_map = true;
  set_graphs(kind, false);
  Session eager = model.session(o);
  const Detection ea = eager.detect(a), eb = eager.detect(b);
  EXPECT_EQ(eager.plan_stats().graphs_captured, 0u);
  set_graphs(kind, true);
  Session s = model.session(o);
  const Detection first = s.detect(a);    // eager, then captured
  const Detection replay = s.detect(b);   // replayed with a new image
  const Detection again = s.detect(a);
  EXPECT_FALSE(first.times.graph_replay);
  EXPECT_TRUE(replay.times.graph_replay);
  const PlanStats st = s.plan_stats();
  EXPECT_EQ(st.graphs_captured, 1u);
  EXPECT_EQ(st.graph_replays, 2u);
  EXPECT_EQ(st.graph_failures, 0u) << st.graph_error;
  EXPECT_EQ(first.anomaly, ea.anomaly);
  EXPECT_EQ(replay.anomaly, eb.anomaly);  // the replay read the new image, not the captured one
  EXPECT_EQ(replay.class_scores, eb.class_scores);
  EXPECT_EQ(replay.class_map, eb.class_map);
  EXPECT_EQ(again.anomaly, ea.anomaly);
  EXPECT_TRUE(test::varied(ea.anomaly));  // equal maps of a saturated model would prove nothing
  EXPECT_TRUE(test::varied(eb.anomaly));
  EXPECT_TRUE(test::varied_labels(eb.class_map));
  EXPECT_NE(ea.anomaly, eb.anomaly);
}

// LayerScale γ of real checkpoints (~1e-5): γ·W rounded to fp16 would fall into fp16's subnormals. y = 0 + γ ⊙
// (x·Wᵀ + b) against ref at the precision's kernel tolerance relative to max |y| (the γ term alone).
TEST_P(DeviceFrame, SmallLayerScaleKeepsItsPrecision) {
  const auto [kind, p] = GetParam();
  PIXOOD_SKIP_UNLESS_DEVICE(kind);
  auto ref = get_backend(BackendKind::Ref);
  auto be = get_backend(kind);
  const int64_t rows = 33, in = 96, out = 64;
  const Tensor w = Tensor::from_f32({out, in}, normal_floats(static_cast<size_t>(out * in), 1, 0.05));
  const Tensor bias = Tensor::from_f32({out}, normal_floats(static_cast<size_t>(out), 2, 0.05));
  const auto x = normal_floats(static_cast<size_t>(rows * in), 3);
  std::vector<float> gamma = normal_floats(static_cast<size_t>(out), 4, 1e-5);
  std::vector<float> want(static_cast<size_t>(rows * out), 0.0f);
  auto lr = ref->prepare_linear(w, bias, Precision::FP32);
  auto rctx = ref->create_context();
  ref->linear(*rctx, *lr, x.data(), rows, want.data(), Epilogue{Epilogue::Kind::ScaledResidual, gamma.data()});
  auto lc = be->prepare_linear(w, bias, p);
  auto ctx = be->create_context();
  test::DeviceArray dx(*be, x), dg(*be, gamma), dy(*be, want.size());
  be->linear(*ctx, *lc, dx.get(), rows, dy.get(), Epilogue{Epilogue::Kind::ScaledResidual, dg.get()});
  const test::Diff d = test::compare(dy.host(), want);
  EXPECT_LE(d.max_abs, test::kernel_tolerance(p) * d.ref_max_abs) << name(p);
  EXPECT_GT(d.ref_max_abs, 0.0);
}

INSTANTIATE_TEST_SUITE_P(Devices, DeviceFrame, ::testing::ValuesIn(device_cases()), device_case_name);

// ---- cuda-emu only: what the emulation lets a test see that a GPU would not ----------------------------------

class CudaEmu : public ::testing::Test {
 protected:
  void SetUp() override {
    PIXOOD_SKIP_UNLESS_DEVICE(BackendKind::CudaEmu);
    emu_ = &cuda_plugin::emu_control();
  }
  void TearDown() override {
    if (!emu_) return;
    emu_->set_seed(seed_);
    emu_->set_heuristic_returns_none(false);
    emu_->set_fail_captures(false);
    emu_->set_capture_hook(nullptr, nullptr);
  }
  static SessionOptions options(Precision p = Precision::FP16) {
    SessionOptions o;
    o.backend = BackendKind::CudaEmu;
    o.precision = p;
    return o;
  }
  const emu::EmuApi* emu_ = nullptr;
  uint64_t seed_ = std::getenv("PIXOOD_CUDA_EMU_SEED") ? std::strtoull(std::getenv("PIXOOD_CUDA_EMU_SEED"), nullptr, 10) : 1;
};

// ViT-S/14's patch embedding (K = 588) and a 19-class decoder (N = 19) run on 16-byte aligned rows.
TEST_F(CudaEmu, FramesRunOnAlignedGemmsOnly) {
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14", 19));
  for (Precision p : {Precision::FP16, Precision::FP32}) {
    Session s = model.session(options(p));
    emu_->reset_stats();
    (void)s.detect(test::random_image(120, 90, 1));
    const emu::EmuStats st = emu_->stats();
    EXPECT_GT(st.gemms, 10u);
    EXPECT_EQ(st.low_alignment_gemms, 0u) << name(p);
  }
}

TEST_F(CudaEmu, NoCublasLtAlgorithmIsAClearError) {
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  const SessionOptions o = options();
  Session s = model.session(o);
  emu_->set_heuristic_returns_none(true);
  test::expect_error([&] { (void)s.detect(test::random_image(120, 90, 1)); }, "cuBLASLt has no algorithm");
}

// A capture that fails is reported (PlanStats, the bench's line), and the frames still come out right, eagerly.
TEST_F(CudaEmu, AFailedCaptureIsReportedAndTheFramesStayRight) {
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  const SessionOptions o = options();
  const Image a = test::random_image(200, 100, 6), b = test::random_image(200, 100, 7);
  cuda_plugin::set_emu_graphs_enabled(false);
  const Detection eb = model.session(o).detect(b);
  cuda_plugin::set_emu_graphs_enabled(true);
  emu_->set_fail_captures(true);
  Session s = model.session(o);
  (void)s.detect(a);
  const Detection second = s.detect(b);
  const PlanStats st = s.plan_stats();
  EXPECT_EQ(st.graphs_captured, 0u);
  EXPECT_EQ(st.graph_failures, 1u);
  EXPECT_NE(st.graph_error.find("cudaStreamEndCapture"), std::string::npos) << st.graph_error;
  EXPECT_FALSE(second.times.graph_replay);
  EXPECT_EQ(second.anomaly, eb.anomaly);
  EXPECT_TRUE(test::varied(eb.anomaly));
}

// A copy from another thread while a Session's frame is being captured does not break the capture (the copies
// wait for their own thread's streams, not the whole device: cudaDeviceSynchronize would invalidate it). The
// emulation's capture hook makes the copy happen inside the capture window, every time.
TEST_F(CudaEmu, ACopyFromAnotherThreadDoesNotBreakACapture) {
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  const SessionOptions o = options();
  auto be = get_backend(BackendKind::CudaEmu);
  test::DeviceArray d(*be, std::vector<float>(4096, 1.0f));
  struct Copy {
    test::DeviceArray* d;
    int copies = 0;
  } copy{&d};
  emu_->set_capture_hook(
      [](void* arg) {
        auto* c = static_cast<Copy*>(arg);
        std::thread([c] { EXPECT_EQ(c->d->host()[7], 1.0f); }).join();
        ++c->copies;
      },
      &copy);
  Session s = model.session(o);
  (void)s.detect(test::random_image(150, 80, 1));
  (void)s.detect(test::random_image(150, 80, 2));
  emu_->set_capture_hook(nullptr, nullptr);
  const PlanStats p = s.plan_stats();
  EXPECT_EQ(copy.copies, 1);
  EXPECT_EQ(p.graph_failures, 0u) << p.graph_error;
  EXPECT_EQ(p.graphs_captured, 1u);
  EXPECT_EQ(p.graph_replays, 1u);
}

// Threads interleave between sync points in a seed-set order: the kernels must not depend on it. Each output under
// seeds 1, 2 and 3, bit for bit: attention (both head widths, RoPE, fp16 and fp32), prototypes, LayerNorm, a frame.
TEST_F(CudaEmu, SeedsAgreeBitForBit) {
  auto be = get_backend(BackendKind::CudaEmu);
  auto run_all = [&] {
    std::vector<std::vector<float>> out;
    for (Precision p : {Precision::FP16, Precision::FP32}) {
      for (int d : {32, 64}) {
        const int64_t N = 77, H = 2, prefix = 1;
        const auto qkv = normal_floats(static_cast<size_t>(N * 3 * H * d), 9, 1.5);
        std::vector<float> cs(static_cast<size_t>((N - prefix) * d)), sn(cs.size());
        for (size_t i = 0; i < cs.size(); ++i) {
          cs[i] = std::cos(0.1f * static_cast<float>(i));
          sn[i] = std::sin(0.1f * static_cast<float>(i));
        }
        test::DeviceArray dq(*be, qkv), dc(*be, cs), ds(*be, sn), dy(*be, static_cast<size_t>(N * H * d));
        auto ctx = be->create_context();
        be->attention(*ctx, dq.get(), AttentionShape{N, static_cast<int>(H), d, dc.get(), ds.get(), prefix, p}, dy.get());
        out.push_back(dy.host());
      }
      std::vector<Tensor> classes;
      for (int64_t k : {3, 70}) classes.push_back(Tensor::from_f32({k, 40}, normal_floats(static_cast<size_t>(k * 40), 5)));
      auto pr = be->prepare_prototypes(classes, p);
      test::DeviceArray de(*be, normal_floats(67 * 40, 6)), dd(*be, 67 * 2);
      auto ctx = be->create_context();
      be->min_sq_distance(*ctx, *pr, {.e = de.get(), .rows = 67, .e_stride = 40, .out = dd.get()});
      out.push_back(dd.host());
    }
    test::DeviceArray x(*be, normal_floats(37 * 100, 7)), w(*be, normal_floats(100, 8)), b(*be, normal_floats(100, 9)),
        y(*be, 37 * 100);
    auto ctx = be->create_context();
    be->layer_norm(*ctx, {.x = x.get(), .rows = 37, .dim = 100, .weight = w.get(), .bias = b.get(), .eps = 1e-6f,
                          .y = y.get(), .y_stride = 100});
    out.push_back(y.host());
    return out;
  };
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov3_vits16"));
  const SessionOptions o = options();
  std::vector<std::vector<std::vector<float>>> runs;
  for (uint64_t seed : {1, 2, 3}) {
    emu_->set_seed(seed);
    runs.push_back(run_all());
    runs.back().push_back(model.session(o).detect(test::random_image(90, 70, 2)).anomaly);
  }
  for (size_t i = 0; i < runs[0].size(); ++i) {
    EXPECT_EQ(runs[0][i], runs[1][i]) << "output " << i << " differs between seeds 1 and 2";
    EXPECT_EQ(runs[0][i], runs[2][i]) << "output " << i << " differs between seeds 1 and 3";
  }
  EXPECT_TRUE(test::varied(runs[0].back()));  // the frame's map: equal constants would prove nothing
}

// Every __global__ function of src/backend/cuda runs under the emulation: a workload through the backend's
// interface that reaches each of them, then the list of what ran against the list in the sources.
TEST_F(CudaEmu, EveryKernelIsLaunched) {
  std::set<std::string> declared;
  const std::regex global(R"(__global__\s+void\s+(?:__launch_bounds__\s*\([^)]*\)\s+)?([A-Za-z_]\w*))");
  for (const char* f : {"attention.cu", "elementwise.cu", "layer_norm.cu", "prototypes.cu", "resample.cu", "scoring.cu"}) {
    std::ifstream in(std::string(PIXOOD_SOURCE_DIR) + "/src/backend/cuda/" + f);
    ASSERT_TRUE(in.good()) << f;
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string text = ss.str();
    for (std::sregex_iterator it(text.begin(), text.end(), global), end; it != end; ++it) declared.insert((*it)[1]);
  }
  ASSERT_GE(declared.size(), 17u);

  // A frame of every kind: DINOv2 fp16 with eval scale 2 and both extra maps, DINOv3 SwiGLU fp32, every scoring.
  test::TempDir tmp;
  for (const auto& [arch, p, scale] : {std::tuple{std::string("dinov2_vits14"), Precision::FP16, 2},
                                      std::tuple{std::string("dinov3_vits16plus"), Precision::FP32, 1}}) {
    const Model model = Model::open(random_model_file(tmp, arch, 5, scale));
    for (Scoring v : all_scorings()) {
      SessionOptions o;
      o.backend = BackendKind::CudaEmu;
      o.precision = p;
      o.scoring = v;
      o.class_scores = o.class_map = true;
      (void)model.session(o).detect(test::random_image(90, 70, 3));
    }
  }
  // The kernel-level paths a frame does not take: an fp16 layer of unaligned K, the unfused small-γ residual, the
  // kernel-level patch embedding and SwiGLU.
  auto be = get_backend(BackendKind::CudaEmu);
  auto ctx = be->create_context();
  const Tensor w = Tensor::from_f32({24, 100}, normal_floats(2400, 1, 0.1)), b = Tensor::from_f32({24}, normal_floats(24, 2));
  auto l16 = be->prepare_linear(w, b, Precision::FP16);
  test::DeviceArray x(*be, normal_floats(300, 3)), y(*be, 72), g(*be, normal_floats(24, 4, 1e-5));
  be->linear(*ctx, *l16, x.get(), 3, y.get(), Epilogue{Epilogue::Kind::ScaledResidual, g.get()});
  test::DeviceArray gated(*be, 150);
  be->swiglu(*ctx, x.get(), 3, 50, gated.get());
  const Tensor pw = Tensor::from_f32({8, 48}, normal_floats(384, 5, 0.1));
  auto lp = be->prepare_linear(pw, Tensor(), Precision::FP32);
  test::DeviceArray img(*be, normal_floats(3 * 8 * 12, 6)), patches(*be, 6 * 48), tokens(*be, 6 * 8);
  be->patch_embed(*ctx, *lp, {.input = img.get(), .height = 8, .width = 12, .patch = 4, .grid = PatchGrid{2, 3},
                              .patches = patches.get(), .tokens = tokens.get()});
  (void)y.host();

  std::set<std::string> launched;
  for (std::string name : emu_->launched_kernels()) {
    name = name.substr(0, name.find('<'));
    name = name.substr(0, name.find('('));
    const size_t colon = name.rfind("::");
    launched.insert(colon == std::string::npos ? name : name.substr(colon + 2));
  }
  std::string missing;
  for (const std::string& k : declared)
    if (!launched.count(k)) missing += " " + k;
  EXPECT_TRUE(missing.empty()) << "never launched under cuda-emu:" << missing;
}

// cuDNN's fused attention needs cuDNN's own kernels: the emulation executes only pixood's.
TEST(CudnnAttention, RunsOnAGpuOnly) {
  if (!no_gpu_reason().empty())
    GTEST_SKIP() << "cuDNN's fused SDPA runs cuDNN's kernels, which cuda-emu cannot execute, and there is no GPU: "
                 << no_gpu_reason();
  GTEST_SKIP() << "the cuDNN attention path is checked by scripts/device_check.sh on a GPU";
}

}  // namespace
}  // namespace pixood
