// What this build of pixood can run on, and the one process-wide setting.
#pragma once
#include <string>
#include <string_view>
#include <vector>

#include "pixood/options.h"

namespace pixood {

// Backends are registered by name (the built-in ones, the plugins found, $PIXOOD_BACKEND_PLUGINS): BackendKind
// names the shipped ones. The usable ones, in registration order (ref and cpu always; cuda with a usable GPU):
std::vector<std::string> available_backend_names();
bool backend_available(std::string_view name);
// The shipped backends among them, in BackendKind order.
std::vector<BackendKind> available_backends();
bool backend_available(BackendKind kind);
// The precisions a usable backend computes on this machine (throws saying why for one that is absent).
std::vector<Precision> backend_precisions(std::string_view name);
std::vector<Precision> backend_precisions(BackendKind kind);

// The default OpenMP thread count of the process (what a Session with threads = 0 uses). The only process-wide
// setter pixood has: opening models and sessions never changes it.
void set_default_threads(int threads);
int default_threads();
// The most threads any call takes (threads options, set_default_threads): 4 per hardware thread, at least 64.
// More is refused with an Error naming the bound.
int max_threads();

// Parses every PIXOOD_* environment override now (the size limits, PIXOOD_BACKBONE_DIGEST); they are otherwise read
// where used, so a bad value would pass unnoticed by a run that never needs it. Throws pixood::Error naming the
// variable and the valid values.
void check_environment();

}  // namespace pixood
