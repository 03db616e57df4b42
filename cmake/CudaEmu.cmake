# cuda-emu: the CUDA backend's own sources (src/backend/cuda, the .cu kernels included) compiled with the host C++
# compiler against a CPU emulation of the CUDA execution model (src/backend/cuda_emu: the CUDA runtime, cuBLASLt,
# threads as fibers), as a second plugin, libpixood_cuda_emu.so, registered as the backend `cuda-emu`. It needs the
# CUDA toolkit's headers (not nvcc, not a GPU) and Boost.Context; the sanitizer build has it too (it is plain C++).
# Sets PIXOOD_HAVE_CUDA_EMU.
#
# PIXOOD_CUDA_EMU=AUTO builds it where both are found, ON fails without them, OFF leaves it out. The fuzz and TSan
# builds leave it out (fibers need TSan's own annotations; the fuzzers never reach the backends).
set(PIXOOD_HAVE_CUDA_EMU OFF)
set(PIXOOD_CUDA_EMU AUTO CACHE STRING "cuda-emu (the CUDA backend executed on the CPU): AUTO, ON or OFF")
set_property(CACHE PIXOOD_CUDA_EMU PROPERTY STRINGS AUTO ON OFF)
if(PIXOOD_CUDA_EMU STREQUAL "OFF" OR PIXOOD_FUZZ OR PIXOOD_SANITIZE_THREAD)
  message(STATUS "cuda-emu: off")
  return()
endif()
if(NOT PIXOOD_CUDA_EMU STREQUAL "AUTO" AND NOT PIXOOD_CUDA_EMU STREQUAL "ON")
  message(FATAL_ERROR "PIXOOD_CUDA_EMU must be AUTO, ON or OFF (got '${PIXOOD_CUDA_EMU}')")
endif()

set(PIXOOD_CUDA_ROOT /usr/local/cuda CACHE PATH "Where AUTO and ON look for the CUDA toolkit when nvcc is not on the PATH")
find_path(PIXOOD_CUDA_EMU_HEADERS cuda_runtime_api.h cublasLt.h mma.h
          HINTS ${PIXOOD_CUDA_ROOT}/include ENV CUDA_PATH PATH_SUFFIXES include NO_CACHE)
find_package(Boost 1.71 QUIET CONFIG COMPONENTS context)
if(NOT PIXOOD_CUDA_EMU_HEADERS OR NOT EXISTS ${PIXOOD_CUDA_EMU_HEADERS}/cublasLt.h OR NOT Boost_FOUND)
  if(PIXOOD_CUDA_EMU STREQUAL "ON")
    message(FATAL_ERROR "PIXOOD_CUDA_EMU=ON needs the CUDA toolkit's headers (cuda_runtime_api.h, cublasLt.h; "
                        "PIXOOD_CUDA_ROOT) and Boost.Context (libboost-context-dev)")
  endif()
  message(STATUS "cuda-emu: off (no CUDA headers or no Boost.Context; PIXOOD_CUDA_EMU=AUTO)")
  return()
endif()
set(PIXOOD_HAVE_CUDA_EMU ON)
message(STATUS "cuda-emu: on (CUDA headers ${PIXOOD_CUDA_EMU_HEADERS}, Boost.Context ${Boost_VERSION})")
