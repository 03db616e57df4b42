// A backend plugin file for the tests ($PIXOOD_BACKEND_PLUGINS): the built-in ref backend's descriptor under another
// name, "ref-alias". It shows that a plugin no BackendKind constant names is chosen by its registered name, like the
// shipped backends (SessionOptions, `pixood --backend`, Python), and gives the same maps as ref.
#include <cstring>

#include "backend/plugin_abi.h"
#include "backend/plugin_loader.h"

namespace {

const PixoodBackendTable* ref_table() {
  for (PixoodBackendEntry entry : pixood::builtin_backends()) {
    const PixoodBackendTable* t = entry();
    if (std::strcmp(t->name, "ref") == 0) return t;
  }
  return nullptr;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) const PixoodBackendTable* pixood_backend_table(void) {
  static const PixoodBackendTable table = [] {
    PixoodBackendTable t = *ref_table();  // ref is always built in (src/CMakeLists.txt)
    t.name = "ref-alias";
    return t;
  }();
  return &table;
}
