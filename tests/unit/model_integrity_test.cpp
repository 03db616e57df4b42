// .pixood integrity and load-time validation: digests written and checked (a flipped bit, an edited setting, a
// tensor added or removed, a truncated file: each an error naming the file and what differs), files without
// digests open with a warning, a referenced backbone's size and digest, and every value range checked at load.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "backend/scoring.h"
#include "core/finite.h"
#include "core/warn.h"
#include "io/safetensors.h"
#include "io/sha256.h"
#include "model/backbone_loader.h"
#include "model/model_integrity.h"
#include "model/np_synthetic.h"
#include "model/pixood_file.h"
#include "model/random_model.h"
#include "model/random_weights.h"
#include "support/test_support.h"

namespace pixood {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

Tensor f32(Shape shape, std::vector<float> values) { return Tensor::from_f32(std::move(shape), values); }

// The smallest complete model: 2 classes, D = 4, one tap, a 1-layer decoder, a 3x3 LUT, a referenced backbone.
PixoodFile tiny_model(const std::string& backbone) {
  PixoodFile m;
  m.backbone.arch = "custom";
  m.backbone.path = backbone;
  m.backbone.taps = {0};
  m.label = 28;
  m.classes = {"road", "other"};
  m.eval_classes = {0};
  Tensor w = Tensor::zeros(DType::F32, {2, 4});
  for (int i = 0; i < 8; ++i) w.mutable_data_as<float>()[i] = 0.25f * static_cast<float>(i % 3);
  m.decoder.push_back({w, f32({2}, {0.5f, -0.5f}), false});
  m.prototypes = {f32({1, 4}, {1, 0, 0, 0}), f32({2, 4}, {0, 1, 0, 0, 0, 0, 1, 0})};
  const NpTrainingData z = make_synthetic_np_training(2, 50, 3);
  m.np = fit_np_model(z.logits.data(), z.sims.data(), z.labels.data(), z.n, 2, 3, 20, std::nullopt, 1e-3);
  m.np.lut = build_lut(m.np, m.np.lut.logit_min, m.np.lut.logit_max, 3);
  m.table_max_error = 1e-3;
  return m;
}

// A written tiny model beside a small backbone file.
struct Files {
  test::TempDir tmp;
  std::string model = (tmp / "m.pixood").string();
  std::string backbone = (tmp / "bb.safetensors").string();
  Files() {
    write_safetensors(backbone, {{"x", f32({3}, {1, 2, 3})}});
    write_model(model, tiny_model("bb.safetensors"));
  }
};

std::vector<unsigned char> bytes_of(const std::string& p) { return test::read_file(p); }
void put(const std::string& p, const std::vector<unsigned char>& b) { test::write_file(p, b); }

// Offset of the first byte of tensor `name`'s data in a safetensors file.
size_t data_offset(const std::string& path, const std::string& name) {
  const auto b = bytes_of(path);
  uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | b[static_cast<size_t>(i)];
  const auto j = nlohmann::json::parse(std::string(b.begin() + 8, b.begin() + 8 + static_cast<long>(n)));
  return 8 + n + j.at(name).at("data_offsets")[0].get<size_t>();
}

// Captures the warnings given while it lives.
struct Warnings {
  std::vector<std::string> got;
  WarningSink old;
  Warnings() { old = set_warning_sink([this](const std::string& m) { got.push_back(m); }); }
  ~Warnings() { set_warning_sink(std::move(old)); }
};

TEST(ModelIntegrity, TinyModelRoundTripsWithDigestsAndNoWarning) {
  Files f;
  Warnings w;
  const PixoodFile m = read_model(f.model);
  EXPECT_TRUE(w.got.empty());
  EXPECT_EQ(m.backbone.file_size, static_cast<int64_t>(fs::file_size(f.backbone)));
  EXPECT_EQ(m.backbone.file_sha256, sha256_file(f.backbone));
  const IntegrityCheck ic = check_integrity(read_safetensors(f.model), f.model);
  EXPECT_TRUE(ic.has_digest);
  EXPECT_EQ(ic.tensors, read_safetensors(f.model).tensors.size());
  EXPECT_EQ(resolve_backbone_path(f.model, m), fs::absolute(f.backbone).lexically_normal().string());
  // The fuzz_model seed corpus holds this file (tests/fuzz/corpus/README.md).
  if (const char* seed = std::getenv("PIXOOD_WRITE_FUZZ_SEED")) fs::copy_file(f.model, seed, fs::copy_options::overwrite_existing);
}

TEST(ModelIntegrity, Sha256MatchesTheStandardVectors) {
  EXPECT_EQ(sha256_hex({}), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  const std::string abc = "abc";
  EXPECT_EQ(sha256_hex(std::as_bytes(std::span(abc))),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
}

TEST(ModelIntegrity, AFlippedBitInATensorNamesTheTensor) {
  Files f;
  auto b = bytes_of(f.model);
  b[data_offset(f.model, "decoder.0.weight") + 5] ^= 0x10;
  put(f.model, b);
  test::expect_error([&] { read_model(f.model); }, "tensor 'decoder.0.weight' (F32 [2, 4]) differs from what was written");
  test::expect_error([&] { read_model(f.model); }, f.model);
}

TEST(ModelIntegrity, EditedSettingsAreCaught) {
  Files f;
  SafetensorsFile s = read_safetensors(f.model);
  auto meta = s.metadata;
  nlohmann::json j = nlohmann::json::parse(meta.at("pixood"));
  j["threshold"] = 0.75;  // a valid value: only the digest can tell
  meta["pixood"] = j.dump();
  const TensorMap t = s.tensors;
  write_safetensors(f.model + ".edit", t, meta);
  test::expect_error([&] { read_model(f.model + ".edit"); }, "the settings (the 'pixood' metadata) differ");
}

TEST(ModelIntegrity, AddedOrRemovedTensorsAreCaught) {
  Files f;
  SafetensorsFile s = read_safetensors(f.model);
  TensorMap more = s.tensors;
  more["extra"] = f32({1}, {0});
  write_safetensors(f.model + ".more", more, s.metadata);
  test::expect_error([&] { read_model(f.model + ".more"); }, "tensor 'extra' was not in the file as written");
  TensorMap fewer = s.tensors;
  fewer.erase("np.lut");
  write_safetensors(f.model + ".fewer", fewer, s.metadata);
  test::expect_error([&] { read_model(f.model + ".fewer"); }, "tensor 'np.lut' was written but is missing");
}

TEST(ModelIntegrity, ATruncatedFileIsAClearError) {
  Files f;
  auto b = bytes_of(f.model);
  b.resize(b.size() - 7);
  put(f.model, b);
  test::expect_error([&] { read_model(f.model); }, "truncated or corrupt");
  b.resize(20);
  put(f.model, b);
  test::expect_error([&] { read_model(f.model); }, "truncated or corrupt");
}

TEST(ModelIntegrity, FilesWithoutDigestsOpenWithAWarning) {
  Files f;
  SafetensorsFile s = read_safetensors(f.model);
  auto meta = s.metadata;
  meta.erase(kIntegrityKey);
  const TensorMap t = s.tensors;
  write_safetensors(f.model + ".old", t, meta);
  Warnings w;
  const PixoodFile m = read_model(f.model + ".old");
  EXPECT_EQ(m.classes.size(), 2u);
  ASSERT_EQ(w.got.size(), 1u);
  EXPECT_THAT(w.got[0], HasSubstr("written before pixood recorded digests"));
  EXPECT_THAT(w.got[0], HasSubstr(f.model + ".old"));
}

TEST(ModelIntegrity, ABackboneOfAnotherSizeOrContentIsRefused) {
  Files f;
  const PixoodFile m = read_model(f.model);
  write_safetensors(f.backbone, {{"x", f32({4}, {1, 2, 3, 4})}});
  test::expect_error([&] { resolve_backbone_path(f.model, m); }, "but the model was fitted with one of");
  write_safetensors(f.backbone, {{"x", f32({3}, {1, 2, 4})}});  // same size, other bytes
  test::expect_error([&] { resolve_backbone_path(f.model, m); }, "same size, different contents");
  // Skipping the digest checks the size only, and says so.
  ::setenv("PIXOOD_BACKBONE_DIGEST", "skip", 1);
  Warnings w;
  EXPECT_NO_THROW(resolve_backbone_path(f.model, m));
  ::unsetenv("PIXOOD_BACKBONE_DIGEST");
  ASSERT_EQ(w.got.size(), 1u);
  EXPECT_THAT(w.got[0], HasSubstr("digest not checked (PIXOOD_BACKBONE_DIGEST=skip)"));
  fs::remove(f.backbone);
  test::expect_error([&] { resolve_backbone_path(f.model, m); }, "does not exist");
}

TEST(ModelIntegrity, WritingNeedsTheReferencedBackbone) {
  test::TempDir tmp;
  test::expect_error([&] { write_model((tmp / "m.pixood").string(), tiny_model("missing.safetensors")); },
                     "its backbone file 'missing.safetensors'");
}

// Values a file can carry that would give a silent wrong answer: refused at load (and by the writer).
TEST(ModelValues, OutOfRangeValuesAreRefused) {
  const auto refused = [](const std::function<void(PixoodFile&)>& edit, const std::string& needle) {
    PixoodFile m = tiny_model("bb.safetensors");
    edit(m);
    test::expect_error([&] { validate_model(m, "m.pixood"); }, needle);
  };
  refused([](PixoodFile& m) { std::fill(m.np.lut.values.begin(), m.np.lut.values.end(), 7.0f); },
          "np.lut value 7 at class 0, node 0 is outside [0, 1]");
  refused([](PixoodFile& m) { m.decoder[0].weight.mutable_data_as<float>()[3] = NAN; },
          "tensor 'decoder.0.weight' holds NaN or Inf (element 3");
  refused([](PixoodFile& m) { m.prototypes[1].mutable_data_as<float>()[0] = INFINITY; },
          "tensor 'prototypes.1' holds NaN or Inf");
  refused([](PixoodFile& m) { m.threshold = 1.5f; }, "threshold 1.5 is outside [0, 1]");
  refused([](PixoodFile& m) { m.label = 1000000; }, "resolution label 1000000 is out of range");
  refused([](PixoodFile& m) { m.std[1] = 0; }, "preprocess.std[1] = 0 is outside [0.0001, 10000]");
  // Finite values that pass a NaN check but turn every map into NaN (issue 24): refused with the key and the range.
  refused([](PixoodFile& m) { m.std[0] = 1e-44f; }, "preprocess.std[0] = 9.80909e-45 is outside [0.0001, 10000]");
  refused([](PixoodFile& m) { m.mean[2] = 3e38f; }, "preprocess.mean[2] = 3e+38 is outside [-100, 100]");
  refused([](PixoodFile& m) { m.decoder[0].weight.mutable_data_as<float>()[2] = 3e38f; },
          "tensor 'decoder.0.weight' holds 3e+38 (element 2 of F32");
  refused([](PixoodFile& m) { m.decoder[0].bias.mutable_data_as<float>()[1] = 1e7f; },
          "tensor 'decoder.0.bias' holds 1e+07 (element 1");
  refused([](PixoodFile& m) { m.prototypes[0].mutable_data_as<float>()[1] = -2e6f; },
          "tensor 'prototypes.0' holds -2e+06 (element 1");
  refused([](PixoodFile& m) { m.sim_slope = 1e300; }, "similarity.slope 1e+300 is outside (0, 1e+06]");
  refused([](PixoodFile& m) { m.np.lut.logit_max = 1e300; }, "beyond ±1e9");
  refused([](PixoodFile& m) { m.backbone.taps = {0, 100000}; }, "backbone tap 100000 is outside 0..127");
  refused([](PixoodFile& m) { m.sim_slope = NAN; }, "similarity slope");
  refused([](PixoodFile& m) { m.classes[1] = "road"; }, "class name 'road' appears twice");
  refused([](PixoodFile& m) { m.prototypes[1] = Tensor::zeros(DType::F32, {1, 5}); }, "prototypes.1 has width 5");
  refused([](PixoodFile& m) { m.backbone.taps = {0, 1}; }, "the decoder takes 4 inputs, but 2 taps");
  refused([](PixoodFile& m) { m.np.lut.logit_max = m.np.lut.logit_min; }, "LUT range");
  refused([](PixoodFile& m) { m.backbone.pos_interp = "cubic"; }, "pos_interp 'cubic'");
}

TEST(ModelValues, EmbeddedBackboneTapsMustExist) {
  RandomModelSpec s;
  s.arch = "dinov3_vits16";
  s.depth = 2;
  s.embed_dim = 32;
  s.heads = 2;
  s.mlp = 64;
  s.classes = 2;
  s.prototypes_per_class = 2;
  s.np_grid = 40;
  s.taps = {3};
  test::expect_error([&] { check_random_model_spec(s); }, "option taps: block 3 is out of range for a 2-block backbone");
  s.taps = {1};
  PixoodFile m = make_random_model(s);
  m.backbone.taps = {3};
  test::expect_error([&] { validate_model(m, "m"); }, "tap 3 is out of range for the embedded 2-block backbone");
}

TEST(ModelValues, NonFiniteBackboneWeightsAreRefusedAtLoad) {
  TensorMap ckpt = make_random_checkpoint([] {
    ArchConfig a = find_arch("dinov3_vits16");
    a.depth = 1;
    a.embed_dim = 32;
    a.heads = 2;
    a.ffn_hidden = 64;
    a.rope_periods = default_rope_periods(a.rope_base, a.head_dim());
    return a;
  }(), CheckpointLayout::Original, 1);
  Tensor& w = ckpt.at("blocks.0.attn.qkv.weight");
  Tensor copy = w.to_f32();
  copy.mutable_data_as<float>()[7] = NAN;
  w = copy;
  test::TempDir tmp;
  write_safetensors((tmp / "bb.safetensors").string(), ckpt);
  test::expect_error([&] { load_backbone_tensors(ckpt, "bb.safetensors", "safetensors"); },
                     "tensor 'blocks.0.attn.qkv.weight' holds NaN or Inf (element 7");
}

TEST(Finite, EveryFloatWidth) {
  EXPECT_FALSE(first_non_finite(f32({3}, {1, 2, 3})).has_value());
  EXPECT_EQ(first_non_finite(f32({3}, {1, -INFINITY, NAN})), 1);
  Tensor h = Tensor::zeros(DType::F16, {4});
  h.mutable_data_as<uint16_t>()[2] = 0x7e00;  // NaN
  EXPECT_EQ(first_non_finite(h), 2);
  Tensor b = Tensor::zeros(DType::BF16, {4});
  b.mutable_data_as<uint16_t>()[3] = 0xff80;  // -Inf
  EXPECT_EQ(first_non_finite(b), 3);
  Tensor d = Tensor::zeros(DType::F64, {2});
  d.mutable_data_as<double>()[0] = NAN;
  EXPECT_EQ(first_non_finite(d), 0);
}

}  // namespace
}  // namespace pixood
