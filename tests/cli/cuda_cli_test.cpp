// `--backend cuda` on a machine (or build) without a usable GPU: a clear error in the work (exit 1) that says what
// is missing and why, in every command that takes --backend; an unknown backend name stays a usage error (exit 2).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "pixood/image.h"
#include "pixood/runtime.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

TEST(CudaCli, BackendCudaWithoutAGpuIsAClearError) {
  if (backend_available(BackendKind::Cuda)) GTEST_SKIP() << "a GPU is usable here: this test covers machines without one";
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp);
  const std::string image = (tmp / "a.png").string();
  write_png_rgb8(image, 64, 48, std::vector<uint8_t>(64 * 48 * 3, 90));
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

}  // namespace
}  // namespace pixood
