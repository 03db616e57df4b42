// The backend descriptor: the one C table through which every backend — built in (ref, cpu) or a plugin file
// (cuda, cuda-emu, anyone's) — is registered (backend/registry.cpp). Plain C types only across it: no
// std::string, no shared_ptr, no exception. A table says its own size and ABI version; the registry takes any
// table of its ABI whose size covers the fields it reads (fields are only ever appended), so a plugin need not be
// of the exact pixood version. What a backend implements and must pass: docs/architecture.md ("Backends").
#pragma once
#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

// Raised when a field changes meaning or the pixood::Backend class (backend/backend.h) changes its layout: the
// object `make` returns is a pixood::Backend*, so its virtual table is part of this ABI.
#define PIXOOD_BACKEND_ABI 3
// The symbol a plugin file exports: `const PixoodBackendTable* pixood_backend_table(void)`.
#define PIXOOD_BACKEND_ENTRY "pixood_backend_table"

typedef struct PixoodBackendTable {
  uint32_t size;  // sizeof(PixoodBackendTable) where the table was compiled
  uint32_t abi;   // PIXOOD_BACKEND_ABI
  const char* name;     // the registered name (--backend NAME): lower case, digits, '-'
  const char* version;  // the pixood version it was built from (shown in errors, not compared)
  // Bit (1 << p) for each pixood::Precision p the backend computes, known without making it (listing test cases
  // or `pixood backends` makes nothing). A backend may still refuse one at make time (a CPU without the ISA).
  uint32_t precisions;
  // Devices usable now; 0 = absent here (the registry then reports `status`). Cheap: a driver probe, not a load.
  int (*devices)(void);
  // What device 0 is, or why devices() is 0: written NUL-terminated into buf (at most size bytes), returns the
  // full length.
  size_t (*status)(char* buf, size_t size);
  // A new pixood::Backend (as void*), or null with the reason written into error.
  void* (*make)(char* error, size_t error_size);
  // Destroys what make returned.
  void (*destroy)(void* backend);
  // Optional (null where the backend has none): whether frames are captured and replayed as graphs.
  int (*graphs_enabled)(void);
  void (*set_graphs_enabled)(int enabled);
} PixoodBackendTable;

typedef const PixoodBackendTable* (*PixoodBackendEntry)(void);

#ifdef __cplusplus
}
#endif
