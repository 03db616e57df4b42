// Integrity of .pixood files: SHA-256 digests of the settings (the "pixood" metadata string) and of every tensor,
// written beside them in the safetensors metadata, and the size and SHA-256 of a referenced backbone file, kept
// in the settings. Checked on every open; docs/model-format.md "Integrity".
#pragma once
#include <cstdint>
#include <string>

#include "core/tensor.h"
#include "io/safetensors.h"

namespace pixood {

struct BackboneRef;

// The safetensors metadata key of the digests.
inline constexpr const char* kIntegrityKey = "pixood_integrity";

// SHA-256 over a tensor's name, dtype, shape and bytes (so a renamed, re-typed or re-shaped tensor differs too).
std::string tensor_sha256(const std::string& name, const Tensor& t);
// The JSON text stored under kIntegrityKey for these settings and tensors.
std::string integrity_metadata(const std::string& settings, const TensorMap& tensors);

struct IntegrityCheck {
  bool has_digest = false;  // false: a file written before digests were recorded (a warning, not an error)
  std::string settings_sha256;
  size_t tensors = 0;
  uint64_t tensor_bytes = 0;
};
// Compares the recorded digests with the file's settings and tensors. A mismatch is an Error naming the file and
// what differs (the settings, a tensor by name, a tensor added or missing).
IntegrityCheck check_integrity(const SafetensorsFile& file, const std::string& path);

// Every writer of digests records a referenced backbone's size and SHA-256 too, so a model with digests but without
// them had them removed and its digests recomputed: any file would then pass as its backbone. Refused (an Error
// naming the model); a model without digests at all opens with the warning read_model gives.
void check_backbone_recorded(bool has_digest, const BackboneRef& ref, const std::string& model_path);

// How much of a referenced backbone file to check: its size and SHA-256, or its size only (for very large files;
// environment variable PIXOOD_BACKBONE_DIGEST=skip, `pixood verify --skip-backbone-digest`).
enum class BackboneDigest { Check, Skip };
BackboneDigest backbone_digest_from_env();

struct BackboneFileCheck {
  std::string path;          // resolved
  uint64_t size = 0;         // of the file now
  bool recorded = false;     // the model records the size and digest (false: written before digests)
  bool digest_checked = false;
  std::string sha256;        // computed (when checked)
};
// Checks `resolved` (the backbone file of a referenced model) against what the model recorded. Errors name the
// model, the backbone file and what differs. A file once verified in this process (same path, size, inode and
// modification time) is not hashed again.
BackboneFileCheck check_backbone_file(const std::string& resolved, const BackboneRef& ref, const std::string& model_path,
                                      BackboneDigest mode);

}  // namespace pixood
