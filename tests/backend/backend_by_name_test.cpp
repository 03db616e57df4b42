// BackendKind is backed by registered names: a backend registered under any name — here ref's descriptor as
// "ref-by-name", as a plugin would register it — is chosen through SessionOptions and Backbone options like the
// shipped ones and gives ref's maps; an unknown name is a clear error naming the registered backends.
#include <gtest/gtest.h>

#include <cstring>
#include <stdexcept>

#include "backend/backend.h"
#include "backend/plugin_loader.h"
#include "pixood/backbone.h"
#include "pixood/model.h"
#include "pixood/runtime.h"
#include "support/test_support.h"
#include "support/varied.h"

namespace pixood {
namespace {

// ref's built-in descriptor under another name (static: the registry keeps a pointer to it).
void register_ref_as_by_name() {
  static const PixoodBackendTable table = [] {
    for (PixoodBackendEntry entry : builtin_backends()) {
      PixoodBackendTable t = *entry();
      if (std::strcmp(t.name, "ref") != 0) continue;
      t.name = "ref-by-name";
      return t;
    }
    throw std::runtime_error("no ref backend built in");
  }();
  register_backend(describe_backend(table, "backend_by_name_test"));
}

TEST(BackendByName, TheShippedConstantsAreTheirNames) {
  EXPECT_EQ(BackendKind().name(), "cpu");
  EXPECT_EQ(SessionOptions().backend, BackendKind::Cpu);
  for (BackendKind k : all_backend_kinds()) {
    EXPECT_EQ(parse_backend(name(k)), k);
    EXPECT_EQ(BackendKind::named(k.name()), k);
  }
  EXPECT_EQ(BackendKind::CudaEmu.name(), "cuda-emu");
  EXPECT_NE(BackendKind::Ref, BackendKind::Cpu);
}

TEST(BackendByName, ARegisteredBackendIsChosenByItsNameThroughSessionOptions) {
  test::expect_error([] { parse_backend("ref-by-name"); }, "unknown backend 'ref-by-name'");
  register_ref_as_by_name();
  const BackendKind kind = parse_backend("ref-by-name");
  EXPECT_EQ(kind.name(), "ref-by-name");
  EXPECT_EQ(kind, BackendKind::named(std::string("ref-by-") + "name"));  // by content, not by address
  EXPECT_NE(kind, BackendKind::Ref);
  EXPECT_TRUE(backend_available(name(kind)));

  test::TempDir tmp;
  const Model model = Model::open(test::write_varied_model(tmp, "m.pixood", test::small_varied_spec()));
  SessionOptions o;
  o.backend = kind;
  o.threads = 1;
  Session s = model.session(o);
  EXPECT_EQ(s.options().backend, kind);
  EXPECT_EQ(get_backend(kind)->name(), "ref-by-name");
  SessionOptions r = o;
  r.backend = BackendKind::Ref;
  const Image img = test::random_image(72, 40, 5);
  const std::vector<float> got = s.detect(img).anomaly, want = model.session(r).detect(img).anomaly;
  ASSERT_FALSE(got.empty());
  EXPECT_EQ(got, want);  // ref's kernels under another name: bit for bit
}

TEST(BackendByName, AnUnknownNameIsAClearError) {
  test::expect_error([] { parse_backend("gpu9000"); },
                     "unknown backend 'gpu9000' (expected ref, cpu");
  test::TempDir tmp;
  const Model model = Model::open(test::write_varied_model(tmp, "m.pixood", test::small_varied_spec()));
  SessionOptions o;
  o.backend = BackendKind::named("gpu9000");  // unchecked until used
  test::expect_error([&] { (void)model.session(o); }, "backend 'gpu9000' is not registered; this build has: ref, cpu");
  BackboneOptions b;
  b.backend = BackendKind::named("gpu9000");
  test::expect_error([&] { (void)Backbone::load("no-such-file.pth", b); }, "backend 'gpu9000' is not registered");
}

}  // namespace
}  // namespace pixood
