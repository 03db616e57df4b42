// `pixood features` end to end on generated and fixture files, bad input included: every failure is a clear
// message naming the problem and exit code 1, never a crash.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstring>

#include "io/npy.h"
#include "io/safetensors.h"
#include "model/random_weights.h"
#include "pixood/image.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using test::expect_error;

using ::testing::HasSubstr;

const std::string kBackbone = test::fixture("backbones/dinov2/model.safetensors").string();

std::string write_image(const test::TempDir& dir, const std::string& name, int w, int h) {
  std::vector<uint8_t> rgb(static_cast<size_t>(w * h * 3));
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<uint8_t>(i * 37 % 251);
  const std::string path = (dir / name).string();
  write_png_rgb8(path, w, h, rgb);
  return path;
}

test::CliResult features(const std::vector<std::string>& extra) {
  std::vector<std::string> args = {"features"};
  args.insert(args.end(), extra.begin(), extra.end());
  return test::run_cli(args);
}


TEST(FeaturesCli, WritesFeaturesAndTiming) {
  test::TempDir tmp;
  const std::string img = write_image(tmp, "in.png", 200, 100);
  const auto r = features({"--backbone", kBackbone, "--image", img, "--size", "140", "--taps", "2,0", "--out",
                           (tmp / "f.npy").string(), "--repeat", "2", "--dump-input", (tmp / "x.npy").string()});
  ASSERT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("grid: 5 10"));  // 140×70 → 10×5 patches
  EXPECT_THAT(r.out, HasSubstr("backbone_ms: "));
  EXPECT_EQ(read_npy((tmp / "f.npy").string()).shape(), (Shape{2, 5, 10, 64}));
  EXPECT_EQ(read_npy((tmp / "x.npy").string()).shape(), (Shape{3, 70, 140}));
}

TEST(FeaturesCli, HelpExitsZero) {
  const auto r = features({"--help"});
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.out, HasSubstr("--backbone"));
  EXPECT_THAT(r.out, HasSubstr("--rounding"));
}

TEST(FeaturesCli, BadImages) {
  test::TempDir tmp;
  const std::string out = (tmp / "f.npy").string();
  expect_error(features({"--backbone", kBackbone, "--image", test::fixture("images/truncated.png"), "--size", "140",
                         "--out", out}),
               "truncated.png");
  expect_error(features({"--backbone", kBackbone, "--image", test::fixture("images/corrupt_zlib.png"), "--size",
                         "140", "--out", out}),
               "corrupt_zlib.png");
  expect_error(features({"--backbone", kBackbone, "--image", write_image(tmp, "tiny.png", 10, 10), "--size", "10",
                         "--out", out}),
               "smaller than one");
}

TEST(FeaturesCli, BadArchAndOptions) {
  test::TempDir tmp;
  const std::string img = write_image(tmp, "in.png", 56, 56);
  const std::string out = (tmp / "f.npy").string();
  expect_error(features({"--backbone", kBackbone, "--arch", "dinov2_vitx99", "--image", img, "--size", "56", "--out", out}),
               "unknown architecture 'dinov2_vitx99'");
  expect_error(features({"--backbone", kBackbone, "--arch", "dinov3_vits16", "--image", img, "--size", "56", "--out", out}),
               "holds a dinov2 backbone");
  expect_error(features({"--backbone", kBackbone, "--image", img, "--size", "56", "--taps", "1,x", "--out", out}),
               "--taps");
  expect_error(features({"--backbone", kBackbone, "--image", img, "--size", "56", "--taps", "7", "--out", out}),
               "tap 7 is out of range");
  expect_error(features({"--backbone", kBackbone, "--image", img, "--size", "60", "--rounding", "original", "--out", out}),
               "multiple of");
  expect_error(features({"--backbone", img, "--image", img, "--size", "56", "--out", out}), "not a backbone checkpoint");
}

TEST(FeaturesCli, RefusesUnsafePickles) {
  test::TempDir tmp;
  const std::string img = write_image(tmp, "in.png", 56, 56);
  for (const char* evil : {"io/evil_os_system.pth", "io/evil_eval.pth", "io/evil_opcode.pth"}) {
    const auto r = features({"--backbone", test::fixture(evil).string(), "--image", img, "--size", "56", "--out",
                             (tmp / "f.npy").string()});
    EXPECT_EQ(r.exit_code, 1) << evil << ": " << r.out;
    EXPECT_THAT(r.out, HasSubstr(evil + 3)) << r.out;  // the file is named
  }
  EXPECT_FALSE(std::filesystem::exists(tmp / "f.npy"));
}

// A raw safetensors file: header JSON as given, then `data` bytes.
std::string raw_safetensors(const test::TempDir& dir, const std::string& name, const std::string& header,
                            size_t data_bytes, uint64_t claimed_header_len = 0) {
  std::vector<unsigned char> bytes(8);
  const uint64_t n = claimed_header_len ? claimed_header_len : header.size();
  std::memcpy(bytes.data(), &n, 8);
  bytes.insert(bytes.end(), header.begin(), header.end());
  bytes.resize(bytes.size() + data_bytes, 0);
  const auto path = dir / name;
  test::write_file(path, bytes);
  return path.string();
}

TEST(FeaturesCli, CorruptSafetensors) {
  test::TempDir tmp;
  const std::string img = write_image(tmp, "in.png", 56, 56);
  const std::string out = (tmp / "f.npy").string();
  auto run = [&](const std::string& file) {
    return features({"--backbone", file, "--image", img, "--size", "56", "--out", out});
  };
  const std::string ok_tensor = R"("cls_token":{"dtype":"F32","shape":[1,1,4],"data_offsets":[0,16]})";
  expect_error(run(raw_safetensors(tmp, "big_header.safetensors", "{" + ok_tensor + "}", 16, 1u << 20)), "header");
  expect_error(run(raw_safetensors(tmp, "past_end.safetensors",
                                   R"({"cls_token":{"dtype":"F32","shape":[1,1,4],"data_offsets":[0,64]}})", 16)),
               "cls_token");
  expect_error(run(raw_safetensors(tmp, "overlap.safetensors",
                                   R"({"a":{"dtype":"F32","shape":[4],"data_offsets":[0,16]},)"
                                   R"("b":{"dtype":"F32","shape":[4],"data_offsets":[8,24]}})", 24)),
               "overlap");
  expect_error(run(raw_safetensors(tmp, "size_mismatch.safetensors",
                                   R"({"cls_token":{"dtype":"F32","shape":[1,1,5],"data_offsets":[0,16]}})", 16)),
               "cls_token");
}

// Checkpoints that parse but do not fit the architecture.
TEST(FeaturesCli, WrongKeysShapesAndDtypes) {
  test::TempDir tmp;
  const std::string img = write_image(tmp, "in.png", 56, 56);
  const std::string out = (tmp / "f.npy").string();
  ArchConfig a = find_arch("dinov2_vits14");
  a.embed_dim = 64;
  a.heads = 1;
  a.depth = 2;
  a.ffn_hidden = 128;
  const TensorMap good = make_random_checkpoint(a, CheckpointLayout::Original, 5);
  auto run_with = [&](TensorMap m, const std::string& name) {
    const std::string path = (tmp / name).string();
    write_safetensors(path, m);
    // A width no named architecture has, and no metadata: the head count must be given.
    return features({"--backbone", path, "--image", img, "--size", "56", "--out", out, "--heads", "1"});
  };
  ASSERT_EQ(run_with(good, "good.safetensors").exit_code, 0);

  TensorMap missing = good;
  missing.erase("blocks.1.mlp.fc2.bias");
  expect_error(run_with(missing, "missing.safetensors"), "missing key 'blocks.1.mlp.fc2.bias'");

  TensorMap extra = good;
  extra.emplace("blocks.1.attn.extra_thing", Tensor::zeros(DType::F32, {4}));
  expect_error(run_with(extra, "extra.safetensors"), "unexpected key 'blocks.1.attn.extra_thing'");

  TensorMap shape = good;
  shape["blocks.0.attn.proj.weight"] = Tensor::zeros(DType::F32, {64, 63});
  expect_error(run_with(shape, "shape.safetensors"), "'blocks.0.attn.proj.weight' has shape [64, 63]");

  TensorMap dtype = good;
  dtype["blocks.0.ls1.gamma"] = Tensor::zeros(DType::I32, {64});
  expect_error(run_with(dtype, "dtype.safetensors"), "'blocks.0.ls1.gamma' has dtype I32");
}

}  // namespace
}  // namespace pixood
