// `pixood verify` as a library call: checks a .pixood file step by step (format, digests, values, backbone file,
// a full open) and reports each step as it passes; --rewrite re-saves it with digests.
#pragma once
#include <functional>
#include <string>

namespace pixood::inspect {

struct VerifyOptions {
  std::string model;
  std::string rewrite;                // non-empty: also write the model here with fresh digests (after all checks)
  bool skip_backbone_digest = false;  // check only the size of a referenced backbone file
};

// One line of the report: a step's name, "ok", "NONE" (nothing recorded to check) or "FAILED", and what was
// checked. A failing step is reported as FAILED, then its Error propagates (naming the file and what is wrong).
struct VerifyStep {
  std::string name, status, detail;
};

// Returns true when the file carries digests (false: valid, but written before pixood recorded them).
bool verify_model(const VerifyOptions& options, const std::function<void(const VerifyStep&)>& report);

}  // namespace pixood::inspect
