// The CUDA backend. Without a GPU: the registration rule (cuda registers only where a usable device is), the
// errors a machine without one gives, and the plugin (it loads and resolves every symbol; a process working on the
// CPU never maps it nor the CUDA libraries), tested for real; every test that needs a GPU is SKIPPED with the reason
// printed (never counted as passed). On a GPU: whole frames through pixood::Session against the cpu backend in fp32
// (reference: a cpu fp32 Session on the same model and image; tolerances: anomaly max |diff| <= 1e-3 for cuda fp32,
// <= 1e-2 for fp16/bf16, the CUDA issue's map bound), and graph replays against the eager first frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "backend/cuda_plugin.h"
#include "model/random_model.h"
#include "pixood/model.h"
#include "pixood/runtime.h"
#include "support/backends.h"
#include "support/test_support.h"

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

#define PIXOOD_SKIP_WITHOUT_GPU()                                      \
  do {                                                                 \
    const std::string why_ = no_gpu_reason();                          \
    if (!why_.empty()) GTEST_SKIP() << "needs a CUDA GPU: " << why_;   \
  } while (0)

// A 2-block random model of the architecture (ViT-S width), 4 classes × 40 prototypes, label 112.
std::string random_model_file(const test::TempDir& tmp, const std::string& arch) {
  RandomModelSpec s;
  s.arch = arch;
  s.depth = 2;
  s.classes = 4;
  s.prototypes_per_class = 40;
  s.np_grid = 200;
  s.label = 112;
  const std::string path = (tmp / (arch + ".pixood")).string();
  write_model(path, make_random_model(s));
  return path;
}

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

// Each test runs in a process of its own under CTest (gtest_discover_tests), so what one maps is not seen by another.
TEST(CudaPlugin, CpuWorkMapsNoCudaLibrary) {
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  SessionOptions o;
  o.backend = BackendKind::Cpu;
  (void)model.session(o).detect(test::random_image(64, 48, 3));
  (void)available_backends();  // the driver probe runs; the plugin stays unloaded
  (void)backend_available(BackendKind::Cuda);
  const std::string maps = mapped_files();
  EXPECT_EQ(maps.find("libpixood_cuda"), std::string::npos) << maps;
  EXPECT_EQ(maps.find("libcublas"), std::string::npos) << maps;
  EXPECT_EQ(maps.find("libcudart"), std::string::npos) << maps;
}

TEST(CudaPlugin, LoadsAndResolvesEverySymbolWithoutAGpu) {
  if (!cuda_plugin::built()) GTEST_SKIP() << no_gpu_reason();
  // The plugin's own CUDA runtime answers (cudaGetDeviceCount): on a machine without a driver it says so.
  const std::string status = cuda_plugin::plugin_device_status();
  EXPECT_FALSE(status.empty());
  if (cuda_plugin::device_count() == 0)
    EXPECT_TRUE(status.find("no usable CUDA driver or device") != std::string::npos ||
                status.find("no CUDA device") != std::string::npos ||
                status.find("compute capability") != std::string::npos) << status;
  EXPECT_NE(mapped_files().find("libpixood_cuda.so"), std::string::npos);  // loaded now, from plugin_path()
  EXPECT_NE(mapped_files().find(cuda_plugin::plugin_path()), std::string::npos) << cuda_plugin::plugin_path();
}

TEST(CudaHostSide, MakeBackendWithoutADeviceRefusesWithTheStatus) {
  if (cuda_plugin::device_count() > 0) GTEST_SKIP() << "a GPU is usable here (" << cuda_plugin::device_status() << ")";
  const std::string status = cuda_plugin::device_status();
  EXPECT_FALSE(status.empty());
  if (cuda_plugin::built()) EXPECT_NE(status.find("no NVIDIA driver"), std::string::npos) << status;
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

// ---- On a GPU -------------------------------------------------------------------------------------------------

double max_abs_diff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double m = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    if (!std::isfinite(a[i])) return INFINITY;
    m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  }
  return m;
}

TEST(CudaFrame, DetectMatchesCpuFp32) {
  PIXOOD_SKIP_WITHOUT_GPU();
  test::TempDir tmp;
  for (const std::string arch : {"dinov2_vits14", "dinov3_vits16"}) {
    const Model model = Model::open(random_model_file(tmp, arch));
    const Image img = test::random_image(200, 100, 5);
    SessionOptions ref;
    ref.backend = BackendKind::Cpu;
    const Detection want = model.session(ref).detect(img);
    for (Precision p : backend_precisions(BackendKind::Cuda)) {
      for (Scoring v : {Scoring::Lut, Scoring::Exact}) {
        SessionOptions o;
        o.backend = BackendKind::Cuda;
        o.precision = p;
        o.scoring = v;
        SessionOptions r = ref;
        r.scoring = v;
        const Detection base = v == Scoring::Lut ? want : model.session(r).detect(img);
        const Detection got = model.session(o).detect(img);
        EXPECT_LE(max_abs_diff(got.anomaly, base.anomaly), p == Precision::FP32 ? 1e-3 : 1e-2)
            << arch << " " << name(p) << " " << name(v);
      }
    }
  }
}

TEST(CudaFrame, GraphReplaysEqualTheEagerFrame) {
  PIXOOD_SKIP_WITHOUT_GPU();
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  const Image a = test::random_image(200, 100, 6), b = test::random_image(200, 100, 7);
  SessionOptions o;
  o.backend = BackendKind::Cuda;
  o.precision = Precision::FP16;
  o.class_scores = true;
  o.class_map = true;
  cuda_plugin::set_graphs_enabled(false);
  Session eager = model.session(o);
  const Detection ea = eager.detect(a), eb = eager.detect(b);
  cuda_plugin::set_graphs_enabled(true);
  Session s = model.session(o);
  const Detection first = s.detect(a);    // eager, then captured
  const Detection replay = s.detect(b);   // replayed with a new image
  const Detection again = s.detect(a);
  EXPECT_EQ(first.anomaly, ea.anomaly);
  EXPECT_EQ(replay.anomaly, eb.anomaly);  // the replay read the new image, not the captured one
  EXPECT_EQ(replay.class_scores, eb.class_scores);
  EXPECT_EQ(replay.class_map, eb.class_map);
  EXPECT_EQ(again.anomaly, ea.anomaly);
  EXPECT_NE(ea.anomaly, eb.anomaly);
}

}  // namespace
}  // namespace pixood
