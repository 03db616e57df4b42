// OpenMP thread control, usable where OpenMP is off (the clang fuzz build: clang 14 crashes compiling
// Highway kernels inside OpenMP regions, so that build runs everything on one thread).
#pragma once

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pixood {

inline void set_thread_count(int n) {
#ifdef _OPENMP
  if (n > 0) omp_set_num_threads(n);
#else
  (void)n;
#endif
}

inline int max_thread_count() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

// Inside a parallel region: how many threads share it, and which one this is.
inline int team_size() {
#ifdef _OPENMP
  return omp_get_num_threads();
#else
  return 1;
#endif
}

inline int team_rank() {
#ifdef _OPENMP
  return omp_get_thread_num();
#else
  return 0;
#endif
}

inline bool in_parallel_region() {
#ifdef _OPENMP
  return omp_in_parallel() != 0;
#else
  return false;
#endif
}

}  // namespace pixood
