// `--backend cuda` on a machine (or build) without a usable GPU: a clear error in the work (exit 1) that says what
// is missing and why, in every command that takes --backend; an unknown backend name stays a usage error (exit 2).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "backend/cuda_emu/probe.h"
#include "pixood/image.h"
#include "pixood/runtime.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

// tmp/a.png: a 64x48 grey frame.
std::string grey_image(const test::TempDir& tmp) {
  const std::string image = (tmp / "a.png").string();
  write_png_rgb8(image, 64, 48, std::vector<uint8_t>(64 * 48 * 3, 90));
  return image;
}

TEST(CudaCli, BackendCudaWithoutAGpuIsAClearError) {
  if (backend_available(BackendKind::Cuda)) GTEST_SKIP() << "a GPU is usable here: this test covers machines without one";
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp), image = grey_image(tmp);
  const std::vector<std::vector<std::string>> commands = {
      {"detect", "--model", model, "--input", image, "--output", (tmp / "o").string(), "--backend", "cuda"},
      {"features", "--model", model, "--image", image, "--out", (tmp / "f.npy").string(), "--backend", "cuda"},
      {"bench", "--model", model, "--iters", "1", "--backend", "cuda"},
  };
  for (const auto& args : commands) {
    const test::CliResult r = test::run_cli(args);
    test::expect_error(r, "backend 'cuda' is not available (");
    EXPECT_THAT(r.out, HasSubstr("this build has: ref, cpu")) << args[0];
    EXPECT_THAT(r.out, ::testing::AnyOf(HasSubstr("built with CUDA, but no usable GPU: "),
                                        HasSubstr("this build has no CUDA: configure with -DPIXOOD_CUDA=ON")))
        << args[0];
  }
  const test::CliResult bad = test::run_cli({"detect", "--model", model, "--input", image, "--backend", "gpu9000"});
  EXPECT_EQ(bad.exit_code, 2) << bad.out;
  EXPECT_THAT(bad.out, HasSubstr("--backend: 'gpu9000' is not one of ref, cpu"));
}

// The registry takes any backend from a plugin file ($PIXOOD_BACKEND_PLUGINS), under the name its descriptor
// gives: here the cuda-emu plugin, which the library otherwise offers only with PIXOOD_CUDA_EMU=1.
TEST(CudaCli, AnyBackendLoadsFromAPluginFile) {
  if (!cuda_plugin::emu_present()) GTEST_SKIP() << "this build has no cuda-emu plugin: " << cuda_plugin::emu_status();
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp), image = grey_image(tmp);
  const std::vector<std::string> detect = {"detect", "--model", model, "--input", image, "--out",
                                           (tmp / "o").string(), "--backend", "cuda-emu"};
  test::expect_error(test::run_cli(detect, {"PIXOOD_CUDA_EMU=0"}),
                     "backend 'cuda-emu' is not available (cuda-emu is offered only with PIXOOD_CUDA_EMU=1");
  const test::CliResult r =
      test::run_cli(detect, {"PIXOOD_CUDA_EMU=0", "PIXOOD_BACKEND_PLUGINS=" + cuda_plugin::emu_plugin_path()});
  EXPECT_EQ(r.exit_code, 0) << r.out;
}

#ifdef PIXOOD_FAKE_DRIVER_DIR
// The driver probe and the plugin loader against a stand-in libcuda.so.1 (tests/fake_driver/): what a machine with
// an NVIDIA driver but an unusable GPU, or a broken install, is told.
TEST(CudaCli, DriverProbeAndPluginLoaderErrors) {
  if (backend_available(BackendKind::Cuda)) GTEST_SKIP() << "a real GPU is usable here";
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp), image = grey_image(tmp);
  const std::string fake_dir = PIXOOD_FAKE_DRIVER_DIR;
  const std::vector<std::string> detect = {"detect", "--model", model, "--input", image, "--output",
                                           (tmp / "o").string(), "--backend", "cuda"};
  const auto run = [&](const std::string& gpu, const std::string& plugin = "") {
    std::vector<std::string> env = {"LD_LIBRARY_PATH=" + fake_dir, "PIXOOD_FAKE_GPU=" + gpu};
    if (!plugin.empty()) env.push_back("PIXOOD_CUDA_PLUGIN=" + plugin);
    return test::run_cli(detect, env);
  };
  test::expect_error(run("7.5"), "no usable GPU: GPU 0: Fake GPU, compute capability 7.5, 81920 MiB (this build "
                                 "needs compute capability 8.0 or newer)");
  test::expect_error(run("none"), "no usable GPU: no CUDA device is visible");
  test::expect_error(run("init-error"),
                     "no usable GPU: no usable CUDA driver or device (cuInit: no CUDA-capable device is detected)");
  test::expect_error(run("9.0", "/nonexistent/libpixood_cuda.so"),
                     "GPU 0: Fake GPU, compute capability 9.0, 81920 MiB, but the CUDA plugin "
                     "/nonexistent/libpixood_cuda.so is missing");
  // A file that is not a pixood plugin (the fake driver itself).
  test::expect_error(run("9.0", fake_dir + "/libcuda.so.1"), "has no pixood_backend_table (not a pixood plugin?)");
  // The real plugin loads; its CUDA runtime finds no real driver behind the stand-in and refuses with its reason.
  const test::CliResult real = run("9.0");
  test::expect_error(real, "the cuda backend has no device: ");
  EXPECT_THAT(real.out, HasSubstr("cudaGetDeviceCount")) << real.out;
}
#endif

}  // namespace
}  // namespace pixood
