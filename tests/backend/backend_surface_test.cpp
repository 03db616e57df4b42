// The backend surface: what a backend makes knows it (another backend's buffer, prepared weights or context is a
// clear error, never a wrong cast), supports(kernel, precision) agrees with the precisions the registry lists, and
// the registry takes any backend through its C descriptor (backend/plugin_abi.h) and names none itself.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstddef>
#include <fstream>
#include <stdexcept>
#include <vector>

#include "backend/backend.h"
#include "backend/descriptor.h"
#include "backend/plugin_loader.h"
#include "pixood/runtime.h"
#include "support/backends.h"
#include "support/test_support.h"

namespace pixood {
namespace {

using test::BackendCase;

class ForeignObjects : public test::OnBackend<BackendCase> {
 protected:
  // The backend under test and another one (ref, or cpu when testing ref).
  void SetUp() override {
    test::OnBackend<BackendCase>::SetUp();
    if (IsSkipped()) return;
    self_ = get_backend(GetParam().kind);
    other_ = get_backend(GetParam().kind == BackendKind::Ref ? BackendKind::Cpu : BackendKind::Ref);
  }
  std::shared_ptr<Backend> self_, other_;
};

TEST_P(ForeignObjects, AnotherBackendsBufferIsRefused) {
  Buffer foreign = other_->allocate(64);
  EXPECT_EQ(foreign.owner(), other_.get());
  std::vector<float> host(16, 1.0f);
  const std::string expected =
      fmt::format("the {} backend was given a buffer of the {} backend", self_->name(), other_->name());
  test::expect_error([&] { self_->upload(foreign, 0, host.data(), 64); }, "upload: " + expected);
  test::expect_error([&] { self_->download(host.data(), foreign, 0, 64); }, "download: " + expected);
  // Its own buffer goes through.
  Buffer own = self_->allocate(64);
  self_->upload(own, 0, host.data(), 64);
}

TEST_P(ForeignObjects, AnotherBackendsPreparedWeightsAndContextAreRefused) {
  const Precision p = Precision::FP32;
  const Tensor w = Tensor::from_f32({4, 8}, std::vector<float>(32, 0.5f));
  const std::unique_ptr<PreparedLinear> foreign = other_->prepare_linear(w, Tensor(), p);
  const std::unique_ptr<PreparedLinear> own = self_->prepare_linear(w, Tensor(), p);
  EXPECT_EQ(foreign->owner(), other_.get());
  EXPECT_EQ(own->owner(), self_.get());
  const std::unique_ptr<ExecContext> ctx = self_->create_context();
  const std::unique_ptr<ExecContext> foreign_ctx = other_->create_context();
  EXPECT_EQ(ctx->owner(), self_.get());
  test::DeviceArray x(*self_, std::vector<float>(16, 1.0f)), y(*self_, size_t{8});
  const std::string by = fmt::format("made by the {} backend", other_->name());
  test::expect_error([&] { self_->linear(*ctx, *foreign, x.get(), 2, y.get(), Epilogue{}); },
                     fmt::format("the {} backend was given a", self_->name()));
  test::expect_error([&] { self_->linear(*ctx, *foreign, x.get(), 2, y.get(), Epilogue{}); }, by);
  const std::vector<Tensor> classes = {Tensor::from_f32({2, 8}, std::vector<float>(16, 0.25f))};
  const std::unique_ptr<PreparedPrototypes> protos = other_->prepare_prototypes(classes, p);
  test::expect_error(
      [&] { self_->min_sq_distance(*ctx, *protos, {.e = x.get(), .rows = 2, .e_stride = 8, .out = y.get()}); }, by);
  // ref computes without a context of its own, so only the others check theirs.
  if (GetParam().kind != BackendKind::Ref)
    test::expect_error([&] { self_->linear(*foreign_ctx, *own, x.get(), 2, y.get(), Epilogue{}); },
                       "was given a context " + by);
}

TEST_P(ForeignObjects, SupportsPerKernelAgreesWithTheListedPrecisions) {
  const std::vector<Precision> listed = backend_precisions(GetParam().kind);
  for (Precision p : all_precisions()) {
    const bool in_list = std::find(listed.begin(), listed.end(), p) != listed.end();
    EXPECT_EQ(self_->supports(p), in_list) << name(p);
    bool every = true;
    for (int k = 0; k < static_cast<int>(Kernel::kCount); ++k) every &= self_->supports(static_cast<Kernel>(k), p);
    EXPECT_EQ(every, self_->supports(p)) << name(p);
  }
}

INSTANTIATE_TEST_SUITE_P(Backends, ForeignObjects, ::testing::ValuesIn(test::backend_params(true, true)),
                         test::backend_param_name);

// The built-in descriptor named `name`.
const PixoodBackendTable& builtin(std::string_view name) {
  for (PixoodBackendEntry e : builtin_backends())
    if (name == e()->name) return *e();
  throw std::runtime_error("no built-in backend " + std::string(name));
}

// A descriptor table written here in C terms: ref under another name, with a device switch.
int g_devices = 1;
const PixoodBackendTable& test_table() {
  static const PixoodBackendTable t{
      sizeof(PixoodBackendTable), PIXOOD_BACKEND_ABI, "test-ref", "0", precision_bits({Precision::FP32}),
      [] { return g_devices; },
      [](char* buf, size_t size) { return copy_c_string(g_devices ? "one test device" : "unplugged", buf, size); },
      [](char* error, size_t size) { return builtin("ref").make(error, size); },
      [](void* b) { builtin("ref").destroy(b); }, nullptr, nullptr};
  return t;
}

TEST(BackendRegistry, BuiltInsComeThroughTheirDescriptors) {
  std::vector<std::string> names;
  for (PixoodBackendEntry e : builtin_backends()) names.emplace_back(e()->name);
  // ref and cpu always; the plugin backends' library-side descriptors always too (they say why they are absent).
  ASSERT_GE(names.size(), 4u);
  EXPECT_EQ(names[0], "ref");
  EXPECT_EQ(names[1], "cpu");
  for (const std::string& n : names) {
    EXPECT_NE(std::find(known_backends().begin(), known_backends().end(), n), known_backends().end()) << n;
    if (!backend_available(n)) {
      EXPECT_FALSE(backend_status(n).empty()) << n;
    }
  }
  EXPECT_EQ(get_backend("cpu")->name(), "cpu");
  EXPECT_EQ(get_backend(BackendKind::Ref)->name(), "ref");
}

TEST(BackendRegistry, AnyDescriptorRegistersByName) {
  register_backend(describe_backend(test_table(), "this test"));
  EXPECT_TRUE(backend_available("test-ref"));
  // Before it is made, the descriptor's precisions; once made, what the backend itself says (ref: fp32, int8).
  EXPECT_EQ(backend_precisions("test-ref"), std::vector<Precision>{Precision::FP32});
  const std::shared_ptr<Backend> b = get_backend("test-ref");
  EXPECT_EQ(b->name(), "test-ref");  // the descriptor's name, not the implementation's
  EXPECT_EQ(backend_precisions("test-ref"), (std::vector<Precision>{Precision::FP32, Precision::INT8}));
  const std::vector<std::string> names = available_backend_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "test-ref"), names.end());
  // Absent: the registry says why in the descriptor's own words.
  g_devices = 0;
  register_backend(describe_backend(test_table(), "this test"));
  test::expect_error([] { get_backend("test-ref"); }, "backend 'test-ref' is not available (unplugged); this build has: ref, cpu");
  EXPECT_EQ(backend_status("test-ref"), "unplugged");
  g_devices = 1;
  test::expect_error([] { get_backend("no-such"); }, "backend 'no-such' is not registered; this build has: ref, cpu");
}

TEST(BackendRegistry, TablesOfAnotherAbiOrIncompleteAreRefused) {
  PixoodBackendTable t = test_table();
  t.abi = PIXOOD_BACKEND_ABI + 1;
  test::expect_error([&] { describe_backend(t, "plugin x.so"); },
                     fmt::format("the backend plugin x.so is of backend ABI {}", PIXOOD_BACKEND_ABI + 1));
  t = test_table();
  t.size = offsetof(PixoodBackendTable, make);  // an older, shorter table: no make, no destroy
  test::expect_error([&] { describe_backend(t, "plugin x.so"); }, "is of backend ABI");
  t = test_table();
  t.make = nullptr;
  test::expect_error([&] { describe_backend(t, "plugin x.so"); }, "a descriptor without a name, make or destroy");
  // A larger table (a later pixood's, fields appended) is read as far as this library knows.
  t = test_table();
  t.size += 64;
  EXPECT_EQ(describe_backend(t, "plugin x.so").name, "test-ref");
}

TEST(BackendRegistry, PluginLoaderErrorsNameTheFile) {
  test::expect_error([] { load_backend_plugin("/nonexistent/libx.so"); },
                     "the backend plugin /nonexistent/libx.so does not exist");
  test::TempDir tmp;
  const std::string junk = (tmp / "libjunk.so").string();
  std::ofstream(junk) << "not an ELF file";
  test::expect_error([&] { load_backend_plugin(junk); }, "the backend plugin " + junk + " could not be loaded: ");
}

}  // namespace
}  // namespace pixood
