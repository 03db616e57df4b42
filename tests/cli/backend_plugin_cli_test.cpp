// `--backend NAME` takes any backend registered by name, a plugin's too: the test plugin file (tests/plugin/:
// ref's descriptor as "ref-alias"), loaded from $PIXOOD_BACKEND_PLUGINS, runs `pixood detect` and gives ref's maps
// byte for byte; without the plugin, or with an unknown name, a usage error that lists the registered backends.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

TEST(BackendPluginCli, APluginBackendIsChosenByItsRegisteredName) {
  test::TempDir tmp;
  const std::string model = test::make_cli_model(tmp), image = (tmp / "a.png").string();
  write_png_rgb8(image, 64, 48, std::vector<uint8_t>(64 * 48 * 3, 120));
  const std::string plugin = std::string("PIXOOD_BACKEND_PLUGINS=") + PIXOOD_TEST_BACKEND_PLUGIN;
  const auto detect = [&](const std::string& backend, const std::string& out) {
    return std::vector<std::string>{"detect", "--model", model, "--input", image, "--out", (tmp / out).string(),
                                    "--backend", backend, "--threads", "1"};
  };

  const test::CliResult alias = test::run_cli(detect("ref-alias", "alias"), {plugin});
  ASSERT_EQ(alias.exit_code, 0) << alias.out;
  const test::CliResult ref = test::run_cli(detect("ref", "ref"), {plugin});
  ASSERT_EQ(ref.exit_code, 0) << ref.out;
  const std::vector<unsigned char> a = test::read_file(tmp / "alias" / "a.anomaly.npy");
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, test::read_file(tmp / "ref" / "a.anomaly.npy"));

  const test::CliResult help = test::run_cli({"detect", "--help"}, {plugin});
  EXPECT_THAT(help.out, HasSubstr("--backend ref|cpu|ref-alias"));

  // Not loaded: not a backend of this run.
  const test::CliResult absent = test::run_cli(detect("ref-alias", "absent"));
  EXPECT_EQ(absent.exit_code, 2) << absent.out;
  EXPECT_THAT(absent.out, HasSubstr("--backend: 'ref-alias' is not one of ref, cpu"));
  // Unknown with the plugin loaded: the list names it.
  const test::CliResult unknown = test::run_cli(detect("gpu9000", "unknown"), {plugin});
  EXPECT_EQ(unknown.exit_code, 2) << unknown.out;
  EXPECT_THAT(unknown.out, HasSubstr("--backend: 'gpu9000' is not one of ref, cpu"));
  EXPECT_THAT(unknown.out, HasSubstr("ref-alias"));
}

}  // namespace
}  // namespace pixood
