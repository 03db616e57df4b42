// The CUDA backend. Without a GPU: the registration rule (cuda registers only where a usable device is) and the
// errors a machine without one gives, tested for real; every test that needs a GPU is SKIPPED with the reason
// printed (never counted as passed). On a GPU: whole frames through pixood::Session against the cpu backend in fp32
// (reference: a cpu fp32 Session on the same model and image; tolerances: anomaly max |diff| <= 1e-3 for cuda fp32,
// <= 1e-2 for fp16/bf16, the CUDA issue's map bound), and graph replays against the eager first frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "model/random_model.h"
#include "pixood/model.h"
#include "pixood/runtime.h"
#include "support/backends.h"
#include "support/test_support.h"

#ifdef PIXOOD_HAVE_CUDA
#include "backend/cuda/cuda_backend.h"
#endif

namespace pixood {
namespace {

// Why the GPU tests cannot run here ("" where they can).
std::string no_gpu_reason() {
#ifdef PIXOOD_HAVE_CUDA
  if (cuda::device_count() == 0) return "no usable GPU (" + cuda::device_status() + ")";
  return "";
#else
  return "this build has no CUDA backend (PIXOOD_CUDA=OFF, or no nvcc at configure time)";
#endif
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
#ifdef PIXOOD_HAVE_CUDA
  EXPECT_NE(e.find("built with CUDA, but no usable GPU: " + cuda::device_status()), std::string::npos) << e;
#else
  EXPECT_NE(e.find("this build has no CUDA: configure with -DPIXOOD_CUDA=ON"), std::string::npos) << e;
#endif
  test::expect_error([] { backend_precisions(BackendKind::Cuda); }, "backend 'cuda' is not available");
  // A Session asking for it fails the same way, naming the backend.
  test::TempDir tmp;
  const Model model = Model::open(random_model_file(tmp, "dinov2_vits14"));
  SessionOptions o;
  o.backend = BackendKind::Cuda;
  test::expect_error([&] { (void)model.session(o); }, "backend 'cuda' is not available");
}

#ifdef PIXOOD_HAVE_CUDA
TEST(CudaHostSide, MakeBackendWithoutADeviceRefusesWithTheStatus) {
  if (cuda::device_count() > 0) GTEST_SKIP() << "a GPU is usable here (" << cuda::device_status() << ")";
  const std::string status = cuda::device_status();
  EXPECT_FALSE(status.empty());
  EXPECT_EQ(cuda::device_count(), 0);  // asked twice: the probe is cached and stays 0
  test::expect_error([] { (void)cuda::make_backend(); }, "the cuda backend has no device: " + status);
}

TEST(CudaHostSide, GraphSwitch) {
  const bool before = cuda::graphs_enabled();
  cuda::set_graphs_enabled(false);
  EXPECT_FALSE(cuda::graphs_enabled());
  cuda::set_graphs_enabled(true);
  EXPECT_TRUE(cuda::graphs_enabled());
  cuda::set_graphs_enabled(before);
}
#else
TEST(CudaHostSide, BuiltWithoutCuda) {
  GTEST_SKIP() << "this build has no CUDA backend (PIXOOD_CUDA=OFF, or no nvcc at configure time): nothing of "
                  "src/backend/cuda is compiled";
}
#endif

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
#ifdef PIXOOD_HAVE_CUDA
  cuda::set_graphs_enabled(false);
  Session eager = model.session(o);
  const Detection ea = eager.detect(a), eb = eager.detect(b);
  cuda::set_graphs_enabled(true);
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
#endif
}

}  // namespace
}  // namespace pixood
