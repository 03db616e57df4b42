// What this build of pixood can run on, and the one process-wide setting.
#pragma once
#include <vector>

#include "pixood/options.h"

namespace pixood {

// The backends registered in this build, in BackendKind order (ref and cpu always; cuda where built with it).
std::vector<BackendKind> available_backends();
bool backend_available(BackendKind kind);
// The precisions a registered backend computes on this machine (throws for a backend this build lacks).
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
