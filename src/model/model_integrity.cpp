// .pixood digests: per-tensor SHA-256 (so a mismatch names the tensor), one for the settings text.
#include "model/model_integrity.h"

#include <fmt/format.h>
#include <sys/stat.h>

#include <cstdlib>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <string_view>
#include <tuple>

#include "core/check.h"
#include "io/json_file.h"
#include "io/sha256.h"
#include "model/pixood_file.h"

namespace pixood {

namespace {

using json = nlohmann::json;
constexpr const char* kAlgorithm = "sha256";

std::string short_hex(const std::string& h) { return h.substr(0, 16); }

// Backbone files verified in this process: (path, size, inode, mtime ns, digest).
using Verified = std::tuple<std::string, uint64_t, uint64_t, int64_t, std::string>;
std::mutex verified_mutex;
std::set<Verified> verified;

}  // namespace

std::string tensor_sha256(const std::string& name, const Tensor& t) {
  Sha256 h;
  h.update(name);
  h.update(std::string_view("\0", 1));
  h.update(dtype_name(t.dtype()));
  h.update(std::string_view("\0", 1));
  h.update(shape_str(t.shape()));
  h.update(std::string_view("\0", 1));
  h.update(t.data(), t.nbytes());
  return h.hex();
}

std::string integrity_metadata(const std::string& settings, const TensorMap& tensors) {
  json per = json::object();
  for (const auto& [name, t] : tensors) per[name] = tensor_sha256(name, t);
  Sha256 s;
  s.update(settings);
  const json j = {{"algorithm", kAlgorithm}, {"settings", s.hex()}, {"tensors", per}};
  return j.dump();
}

IntegrityCheck check_integrity(const SafetensorsFile& f, const std::string& path) {
  IntegrityCheck out;
  for (const auto& [name, t] : f.tensors) {
    out.tensors += 1;
    out.tensor_bytes += t.nbytes();
  }
  const auto it = f.metadata.find(kIntegrityKey);
  if (it == f.metadata.end()) return out;
  const json j = parse_json(it->second, fmt::format("{}: the '{}' metadata", path, kIntegrityKey));
  PIXOOD_CHECK(j.is_object() && j.value("algorithm", "") == kAlgorithm && j.contains("settings") &&
                   j["settings"].is_string() && j.contains("tensors") && j["tensors"].is_object(),
               "{}: the '{}' metadata is malformed (expected {{\"algorithm\": \"sha256\", \"settings\": hex, "
               "\"tensors\": {{name: hex}}}})",
               path, kIntegrityKey);
  const auto settings = f.metadata.find("pixood");
  PIXOOD_CHECK(settings != f.metadata.end(), "{}: not a pixood model (no 'pixood' entry in the safetensors metadata)",
               path);
  Sha256 s;
  s.update(settings->second);
  out.settings_sha256 = s.hex();
  const std::string recorded = j["settings"].get<std::string>();
  PIXOOD_CHECK(out.settings_sha256 == recorded,
               "{}: integrity check failed: the settings (the 'pixood' metadata) differ from what was written "
               "(sha256 {}..., recorded {}...): the file was edited or corrupted",
               path, short_hex(out.settings_sha256), short_hex(recorded));
  const json& per = j["tensors"];
  for (const auto& [name, t] : f.tensors) {
    const auto r = per.find(name);
    PIXOOD_CHECK(r != per.end(), "{}: integrity check failed: tensor '{}' was not in the file as written", path, name);
    PIXOOD_CHECK(r->is_string(), "{}: the '{}' metadata is malformed (tensor '{}')", path, kIntegrityKey, name);
    const std::string got = tensor_sha256(name, t);
    PIXOOD_CHECK(got == r->get<std::string>(),
                 "{}: integrity check failed: tensor '{}' ({} {}) differs from what was written (sha256 {}..., "
                 "recorded {}...): the file was edited or corrupted",
                 path, name, dtype_name(t.dtype()), shape_str(t.shape()), short_hex(got),
                 short_hex(r->get<std::string>()));
  }
  for (const auto& [name, v] : per.items()) {
    PIXOOD_CHECK(f.tensors.count(name) != 0, "{}: integrity check failed: tensor '{}' was written but is missing", path,
                 name);
  }
  out.has_digest = true;
  return out;
}

void check_backbone_recorded(bool has_digest, const BackboneRef& ref, const std::string& model_path) {
  if (!has_digest || ref.path.empty()) return;
  PIXOOD_CHECK(ref.file_size >= 0 && !ref.file_sha256.empty(),
               "{}: the model has digests but records no size and SHA-256 of its backbone file '{}' (every pixood "
               "version that writes digests records them): they were removed and the digests recomputed, so any file "
               "would pass as its backbone. Refit the model or use an unaltered copy",
               model_path, ref.path);
}

BackboneDigest backbone_digest_from_env() {
  const char* v = std::getenv("PIXOOD_BACKBONE_DIGEST");
  if (v == nullptr || *v == '\0' || std::string_view(v) == "check") return BackboneDigest::Check;
  PIXOOD_CHECK(std::string_view(v) == "skip", "PIXOOD_BACKBONE_DIGEST='{}' must be 'check' or 'skip'", v);
  return BackboneDigest::Skip;
}

BackboneFileCheck check_backbone_file(const std::string& resolved, const BackboneRef& ref, const std::string& model_path,
                                      BackboneDigest mode) {
  BackboneFileCheck out;
  out.path = resolved;
  struct stat st {};
  PIXOOD_CHECK(::stat(resolved.c_str(), &st) == 0, "{}: cannot stat the backbone file '{}'", model_path, resolved);
  out.size = static_cast<uint64_t>(st.st_size);
  out.recorded = ref.file_size >= 0 && !ref.file_sha256.empty();
  if (!out.recorded) return out;
  PIXOOD_CHECK(out.size == static_cast<uint64_t>(ref.file_size),
               "{}: the backbone file '{}' is {} bytes, but the model was fitted with one of {} bytes (a different or "
               "truncated file)",
               model_path, resolved, out.size, ref.file_size);
  if (mode == BackboneDigest::Skip) return out;
  const Verified key{resolved, out.size, static_cast<uint64_t>(st.st_ino),
                     static_cast<int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec, ref.file_sha256};
  {
    std::lock_guard<std::mutex> lock(verified_mutex);
    if (verified.count(key) != 0) {
      out.digest_checked = true;
      out.sha256 = ref.file_sha256;
      return out;
    }
  }
  out.sha256 = sha256_file(resolved);
  out.digest_checked = true;
  PIXOOD_CHECK(out.sha256 == ref.file_sha256,
               "{}: the backbone file '{}' has sha256 {}..., but the model was fitted with one of sha256 {}... (same "
               "size, different contents: not the backbone this model was fitted with, or a corrupted copy)",
               model_path, resolved, short_hex(out.sha256), short_hex(ref.file_sha256));
  std::lock_guard<std::mutex> lock(verified_mutex);
  verified.insert(key);
  return out;
}

}  // namespace pixood
