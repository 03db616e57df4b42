// The plugin loader (plugin_loader.h).
#include "backend/plugin_loader.h"

#include <dlfcn.h>

#include <cstddef>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>

#include "backend/backend.h"
#include "core/check.h"

namespace pixood {

namespace {

struct Loaded {
  void* lib = nullptr;
  const PixoodBackendTable* table = nullptr;
  std::string error;  // a failure is remembered and rethrown with the same message
};

// Never destroyed: a backend held by another static (the registry's) is destroyed at exit through its plugin's
// table, which looks the plugin up here; a map destroyed first was a use after free (found by ./run asan).
std::mutex& loader_mutex() {
  static auto* m = new std::mutex;
  return *m;
}

Loaded& load(const std::string& path) {
  static auto& loaded = *new std::map<std::string, Loaded>;
  std::lock_guard<std::mutex> lock(loader_mutex());
  auto [it, fresh] = loaded.try_emplace(path);
  Loaded& l = it->second;
  if (!fresh) return l;
  if (!std::filesystem::exists(path)) {
    l.error = "the backend plugin " + path + " does not exist";
    return l;
  }
  l.lib = dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (l.lib == nullptr) {
    const char* why = dlerror();
    l.error = "the backend plugin " + path + " could not be loaded: " + (why ? why : "?");
    return l;
  }
  const auto entry = reinterpret_cast<PixoodBackendEntry>(dlsym(l.lib, PIXOOD_BACKEND_ENTRY));
  l.table = entry ? entry() : nullptr;
  if (l.table == nullptr)
    l.error = "the backend plugin " + path + " has no " + PIXOOD_BACKEND_ENTRY + " (not a pixood plugin?)";
  return l;
}

}  // namespace

const PixoodBackendTable& load_backend_plugin(const std::string& path) {
  const Loaded& l = load(path);
  if (l.table == nullptr) fail("{}", l.error);
  check_backend_table(*l.table, "plugin " + path);
  return *l.table;
}

void check_backend_table(const PixoodBackendTable& t, std::string_view origin) {
  // The fields read unconditionally end at destroy (the graph switches are optional); a larger table is fine.
  constexpr size_t kNeeded = offsetof(PixoodBackendTable, destroy) + sizeof(t.destroy);
  const bool has_version = t.size >= offsetof(PixoodBackendTable, version) + sizeof(t.version) && t.version;
  PIXOOD_CHECK(t.abi == PIXOOD_BACKEND_ABI && t.size >= kNeeded,
               "the backend {} is of backend ABI {} (pixood {}, a table of {} bytes); this library is of ABI {} "
               "(pixood {}): install a plugin built for it",
               origin, t.abi, has_version ? t.version : "?", t.size, PIXOOD_BACKEND_ABI, PIXOOD_VERSION);
  PIXOOD_CHECK(t.name != nullptr && *t.name != '\0' && t.make != nullptr && t.destroy != nullptr,
               "the backend {} has a descriptor without a name, make or destroy", origin);
}

void* backend_plugin_symbol(const std::string& path, const char* symbol) {
  const Loaded& l = load(path);
  return l.lib == nullptr ? nullptr : dlsym(l.lib, symbol);
}

std::string beside_library(std::string_view file) {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&beside_library), &info) != 0 && info.dli_fname != nullptr) {
    const std::filesystem::path self = std::filesystem::absolute(info.dli_fname);
    return (self.parent_path() / file).string();
  }
  return std::string(file);
}

std::shared_ptr<Backend> make_with(const PixoodBackendTable& t) {
  char error[2048] = {};
  void* b = t.make(error, sizeof error);
  PIXOOD_CHECK(b != nullptr, "{}", *error ? error : "the backend could not be made (no reason given)");
  const PixoodBackendTable* table = &t;  // static in a binary that is never unloaded
  std::shared_ptr<Backend> backend(static_cast<Backend*>(b), [table](Backend* p) { table->destroy(p); });
  set_backend_name(*backend, t.name);
  return backend;
}

bool plugin_graphs_enabled(const PixoodBackendTable& t, const std::string& path) {
  PIXOOD_CHECK(t.graphs_enabled != nullptr, "the backend plugin {} has no graph switch", path);
  return t.graphs_enabled() != 0;
}

void set_plugin_graphs_enabled(const PixoodBackendTable& t, bool enabled, const std::string& path) {
  PIXOOD_CHECK(t.set_graphs_enabled != nullptr, "the backend plugin {} has no graph switch", path);
  t.set_graphs_enabled(enabled ? 1 : 0);
}

std::string plugin_file(const char* env, std::string_view file) {
  if (const char* v = std::getenv(env); v != nullptr && *v != '\0') return v;
  return beside_library(file);
}

}  // namespace pixood
