// The .pixood file: write → read round trip, and every malformed file a clear error naming the file and key.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "io/safetensors.h"
#include "model/random_model.h"
#include "pixood/error.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using ::testing::HasSubstr;

RandomModelSpec small_spec() {
  RandomModelSpec s;
  s.arch = "dinov3_vits16";
  s.depth = 2;
  s.classes = 3;
  s.prototypes_per_class = 5;
  s.np_grid = 120;
  s.label = 128;
  return s;
}

void expect_read_error(const std::string& path, const std::string& needle) {
  try {
    read_model(path);
    ADD_FAILURE() << "expected an error containing: " << needle;
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(needle));
    EXPECT_THAT(e.what(), HasSubstr(path));
  }
}

TEST(PixoodFile, RoundTrip) {
  const PixoodFile m = make_random_model(small_spec());
  test::TempDir tmp;
  const std::string path = (tmp / "m.pixood").string();
  write_model(path, m);
  const PixoodFile r = read_model(path);
  EXPECT_EQ(r.classes, m.classes);
  EXPECT_EQ(r.eval_classes, m.eval_classes);
  EXPECT_EQ(r.backbone.taps, m.backbone.taps);
  EXPECT_EQ(r.backbone.embedded.size(), m.backbone.embedded.size());
  EXPECT_EQ(r.label, 128);
  ASSERT_EQ(r.decoder.size(), 2u);
  EXPECT_TRUE(r.decoder[0].gelu);
  EXPECT_FALSE(r.decoder[1].gelu);
  EXPECT_EQ(r.decoder[1].weight.to_f32_vector(), m.decoder[1].weight.to_f32_vector());
  EXPECT_EQ(r.prototypes[2].to_f32_vector(), m.prototypes[2].to_f32_vector());
  EXPECT_EQ(r.np.tables[1].x, m.np.tables[1].x);
  EXPECT_EQ(r.np.tables[1].y, m.np.tables[1].y);
  EXPECT_EQ(r.np.lut.values, m.np.lut.values);
  EXPECT_EQ(r.np.classes[2].cov[0][1], m.np.classes[2].cov[0][1]);
  EXPECT_EQ(r.np.ood.cov[1][1], m.np.ood.cov[1][1]);
}

// Rewrites a valid file with one change to its tensors or its JSON.
std::string variant(const test::TempDir& tmp, const std::string& name,
                    const std::function<void(TensorMap&, nlohmann::json&)>& edit) {
  const std::string good = (tmp / "good.pixood").string();
  if (!std::filesystem::exists(good)) write_model(good, make_random_model(small_spec()));
  SafetensorsFile f = read_safetensors(good);
  TensorMap t = f.tensors;
  nlohmann::json j = nlohmann::json::parse(f.metadata.at("pixood"));
  edit(t, j);
  const std::string path = (tmp / name).string();
  write_safetensors(path, t, {{"pixood", j.dump()}});
  return path;
}

TEST(PixoodFile, MalformedFilesAreClearErrors) {
  test::TempDir tmp;
  expect_read_error(variant(tmp, "missing.pixood", [](TensorMap& t, nlohmann::json&) { t.erase("prototypes.1"); }),
                    "missing tensor 'prototypes.1'");
  expect_read_error(variant(tmp, "shape.pixood",
                            [](TensorMap& t, nlohmann::json&) { t["np.class_mean"] = Tensor::zeros(DType::F64, {3, 3}); }),
                    "'np.class_mean' has shape [3, 3]");
  expect_read_error(variant(tmp, "dtype.pixood",
                            [](TensorMap& t, nlohmann::json&) { t["np.ood_cov"] = Tensor::zeros(DType::F32, {2, 2}); }),
                    "'np.ood_cov' has dtype F32");
  expect_read_error(variant(tmp, "version.pixood", [](TensorMap&, nlohmann::json& j) { j["schema_version"] = 99; }),
                    "unknown schema version 99");
  expect_read_error(variant(tmp, "eval.pixood", [](TensorMap&, nlohmann::json& j) { j["eval_classes"] = {0, 7}; }),
                    "eval class 7 out of range");
  expect_read_error(variant(tmp, "decoder.pixood",
                            [](TensorMap&, nlohmann::json& j) { j["decoder"][0]["activation"] = "relu"; }),
                    "activation 'relu'");
  // Not a model at all.
  write_safetensors((tmp / "plain.safetensors").string(), {{"a", Tensor::zeros(DType::F32, {2})}});
  expect_read_error((tmp / "plain.safetensors").string(), "not a pixood model");
}

TEST(PixoodFile, ReferencedBackboneMustExist) {
  PixoodFile m = make_random_model(small_spec());
  m.backbone.embedded.clear();
  m.backbone.path = "no_such_backbone.safetensors";
  test::TempDir tmp;
  const std::string path = (tmp / "ref.pixood").string();
  // The writer records the backbone's size and digest, so it must exist then; it is removed afterwards.
  write_safetensors((tmp / "no_such_backbone.safetensors").string(), {{"x", Tensor::zeros(DType::F32, {1})}});
  write_model(path, m);
  std::filesystem::remove(tmp / "no_such_backbone.safetensors");
  const PixoodFile r = read_model(path);
  try {
    resolve_backbone_path(path, r);
    ADD_FAILURE();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("no_such_backbone.safetensors"));
    EXPECT_THAT(e.what(), HasSubstr("does not exist"));
  }
}

}  // namespace
}  // namespace pixood
