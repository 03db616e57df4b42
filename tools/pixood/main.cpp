// pixood: the command-line program. Thin: parse options, call the library, print results.
#include <cstdlib>

#include "app.h"

namespace {

// The program's OpenMP wait policy (the library sets none: docs/threads.md). GNU OpenMP reads OMP_WAIT_POLICY once,
// when libgomp is initialised, before main; an executable's .preinit_array runs before any shared library's
// initialisers, so this is the one place a program can choose it for itself. PASSIVE: a thread that waits at a
// barrier sleeps at once instead of spinning up to GOMP_SPINCOUNT (300 000 pauses by default, milliseconds),
// which on a machine shared with other work keeps 2 threads from running slower than 1 (docs/BENCHMARKS.md). A
// policy the user gave (OMP_WAIT_POLICY or GOMP_SPINCOUNT in the environment) is left as it is.
void choose_wait_policy(int, char**, char**) {
  if (std::getenv("OMP_WAIT_POLICY") == nullptr && std::getenv("GOMP_SPINCOUNT") == nullptr)
    setenv("OMP_WAIT_POLICY", "PASSIVE", 0);
}

__attribute__((section(".preinit_array"), used)) void (*const preinit_wait_policy)(int, char**, char**) =
    &choose_wait_policy;

}  // namespace

int main(int argc, char** argv) { return pixood::cli::run_app(argc, argv); }
