// `pixood synth` end to end: both kinds with anomalies, files readable by the dataset readers, --help, and bad
// input (frames < 1, unknown kind, unwritable or foreign output) as clear errors.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "data/training_dataset.h"
#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using test::expect_error;

namespace fs = std::filesystem;
using ::testing::HasSubstr;

TEST(SynthCli, CityWithAnomalies) {
  test::TempDir tmp;
  const std::string out = (tmp / "city").string();
  const auto r = test::run_cli({"synth", "--out", out, "--kind", "city", "--frames", "3", "--val-frames", "1",
                                "--anomalies", "--anomaly-frames", "2", "--width", "128", "--height", "64", "--seed", "9"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("3 train, 1 val frames"));
  EXPECT_THAT(r.out, HasSubstr("(2 anomaly frames)"));
  EXPECT_THAT(r.out, HasSubstr("synth ["));  // the progress bar
  auto ds = TrainingDataset::open(DatasetKind::Cityscapes, out);
  EXPECT_EQ(ds->size(), 3u);
  EXPECT_EQ(ds->load(0).image.width, 128);
  const RawImage ids = read_image(out + "/anomalies/gtCoarse/test/01_Synth_Street/01_Synth_Street_000000_000001_gtCoarse_labelIds.png");
  EXPECT_EQ(ids.height, 64);
  // Same seed again (into the same folder): the same bytes.
  const auto before = test::read_file(out + "/leftImg8bit/train/synth/synth_000002_000019_leftImg8bit.png");
  const auto again = test::run_cli({"synth", "--out", out, "--kind", "city", "--frames", "3", "--width", "128",
                                    "--height", "64", "--seed", "9"});
  ASSERT_EQ(again.exit_code, 0) << again.out;
  EXPECT_EQ(test::read_file(out + "/leftImg8bit/train/synth/synth_000002_000019_leftImg8bit.png"), before);
  EXPECT_FALSE(fs::exists(out + "/anomalies"));
}

TEST(SynthCli, RailDefaults) {
  test::TempDir tmp;
  const std::string out = (tmp / "rail").string();
  const auto r = test::run_cli({"synth", "--out", out, "--kind", "rail", "--frames", "2", "--anomalies", "--width", "96",
                                "--height", "54"});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("rail 96x54: 2 train, 1 val frames"));
  TrainingDatasetOptions val;
  val.split = "val";
  EXPECT_EQ(TrainingDataset::open(DatasetKind::RailSem19, out, val)->size(), 1u);
  EXPECT_TRUE(fs::exists(out + "/anomalies/masks/01_synth_track/000000.png"));
  EXPECT_TRUE(fs::exists(out + "/README.md"));
}

TEST(SynthCli, BadInput) {
  test::TempDir tmp;
  const std::string out = (tmp / "o").string();
  {
    const test::CliResult r = test::run_cli({"synth", "--out", out, "--frames", "0"});
    EXPECT_EQ(r.exit_code, 2) << r.out;  // refused by the option's parse, with its range
    EXPECT_THAT(r.out, ::testing::HasSubstr("--frames: 0 is outside 1..99999"));
  }
  expect_error(test::run_cli({"synth", "--out", out, "--kind", "boat"}), "unknown synth kind 'boat'");
  expect_error(test::run_cli({"synth", "--out", out, "--width", "8"}), "outside 32..8192");
  test::write_file(tmp / "plain", std::vector<unsigned char>{'x'});
  expect_error(test::run_cli({"synth", "--out", (tmp / "plain" / "sub").string(), "--frames", "1"}),
               "is not a folder");
  fs::create_directories(tmp / "busy");
  test::write_file(tmp / "busy" / "keep.txt", std::vector<unsigned char>{'x'});
  expect_error(test::run_cli({"synth", "--out", (tmp / "busy").string(), "--frames", "1"}), "is not empty");
  const auto missing = test::run_cli({"synth", "--frames", "1"});
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_THAT(missing.out, HasSubstr("--out is required"));
  const auto help = test::run_cli({"synth", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  for (const char* flag : {"--anomalies", "--kind", "--frames", "--val-frames", "--seed", "--width", "--height"}) {
    EXPECT_THAT(help.out, HasSubstr(flag));
  }
}

}  // namespace
}  // namespace pixood
