// Where backends come from: the descriptors built into this library (a list src/CMakeLists.txt generates from the
// backends it was configured with) and plugin files (dlopen'ed once per path, never closed, through the one entry
// symbol of backend/plugin_abi.h). Nothing here knows a backend by name.
#pragma once
#include <exception>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "backend/plugin_abi.h"

namespace pixood {

class Backend;

// The built-in descriptors, in the order configured (generated: backend_list.cpp in the build folder).
std::span<const PixoodBackendEntry> builtin_backends();
// A plugin file's descriptor table, checked; throws naming the file (missing, not loadable, not a pixood backend
// plugin, another ABI).
const PixoodBackendTable& load_backend_plugin(const std::string& path);
// Throws unless `table` is of this library's ABI, covers the fields it reads and has a name, make and destroy;
// `origin` names it ("built in", a file).
void check_backend_table(const PixoodBackendTable& table, std::string_view origin);
// Another symbol of a plugin file (loading it if needed), or null where it has none: a backend's own extra table.
void* backend_plugin_symbol(const std::string& path, const char* symbol);
// `file` in the folder of the binary that holds this library (libpixood.so, or a static executable / extension).
std::string beside_library(std::string_view file);
// $env when set and not empty, else beside_library(file): where a backend's descriptor looks for its plugin.
std::string plugin_file(const char* env, std::string_view file);
// The backend `table` makes, destroyed by it; throws with the table's reason.
std::shared_ptr<Backend> make_with(const PixoodBackendTable& table);

// A library-side descriptor's make and destroy that forward to its plugin file's table (Plugin() loads it and
// may throw): the plugin loads when the backend is made, not when it is registered.
template <const PixoodBackendTable& (*Plugin)()>
void* forward_make(char* error, size_t size) noexcept {
  try {
    return Plugin().make(error, size);
  } catch (const std::exception& e) {
    if (size > 0) {
      const std::string_view what = e.what();
      const size_t n = what.size() < size - 1 ? what.size() : size - 1;
      what.copy(error, n);
      error[n] = '\0';
    }
    return nullptr;
  }
}
template <const PixoodBackendTable& (*Plugin)()>
void forward_destroy(void* backend) {
  Plugin().destroy(backend);
}
// That descriptor: its own cheap devices() and status(), make and destroy forwarded.
template <const PixoodBackendTable& (*Plugin)()>
PixoodBackendTable forwarding_table(const char* name, uint32_t precisions, int (*devices)(),
                                    size_t (*status)(char*, size_t)) {
  return {sizeof(PixoodBackendTable), PIXOOD_BACKEND_ABI, name, PIXOOD_VERSION, precisions, devices, status,
          &forward_make<Plugin>, &forward_destroy<Plugin>, nullptr, nullptr};
}
// A plugin's graph switch (throws naming `path` where its table has none).
bool plugin_graphs_enabled(const PixoodBackendTable& table, const std::string& path);
void set_plugin_graphs_enabled(const PixoodBackendTable& table, bool enabled, const std::string& path);

}  // namespace pixood
