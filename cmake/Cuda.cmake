# The CUDA backend's toolchain: nvcc, the five architectures of the fatbin, cuBLASLt. Sets PIXOOD_HAVE_CUDA.
#
# PIXOOD_CUDA=AUTO enables it where nvcc is found (PATH, CUDACXX, or PIXOOD_CUDA_ROOT: /usr/local/cuda), ON fails
# without it, OFF never looks. The sanitizer and fuzz builds leave it out (nvcc takes no -fsanitize; compute-sanitizer checks the
# device code instead). Architectures: sm_80 (A100), sm_86 (RTX 30xx, A10), sm_87 (Jetson Orin), sm_89 (RTX 40xx,
# L4), sm_90 (H100/H200) as machine code, plus compute_90 PTX for later GPUs.
include(${CMAKE_CURRENT_LIST_DIR}/CudaEmu.cmake)  # cuda-emu, the same sources on the CPU
set(PIXOOD_HAVE_CUDA OFF)
if(PIXOOD_FUZZ OR PIXOOD_SANITIZE OR PIXOOD_SANITIZE_THREAD)
  if(PIXOOD_CUDA STREQUAL "ON")
    message(FATAL_ERROR "PIXOOD_CUDA=ON cannot be combined with PIXOOD_FUZZ, PIXOOD_SANITIZE or PIXOOD_SANITIZE_THREAD")
  endif()
  return()
endif()
if(PIXOOD_CUDA STREQUAL "OFF")
  message(STATUS "CUDA backend: off (PIXOOD_CUDA=OFF)")
  return()
endif()
if(NOT PIXOOD_CUDA STREQUAL "AUTO" AND NOT PIXOOD_CUDA STREQUAL "ON")
  message(FATAL_ERROR "PIXOOD_CUDA must be AUTO, ON or OFF (got '${PIXOOD_CUDA}')")
endif()

set(PIXOOD_CUDA_ROOT /usr/local/cuda CACHE PATH "Where AUTO and ON look for the CUDA toolkit when nvcc is not on the PATH")
if(NOT CMAKE_CUDA_COMPILER AND NOT DEFINED ENV{CUDACXX} AND EXISTS ${PIXOOD_CUDA_ROOT}/bin/nvcc)
  find_program(PIXOOD_NVCC_ON_PATH nvcc)
  if(NOT PIXOOD_NVCC_ON_PATH)
    set(CMAKE_CUDA_COMPILER ${PIXOOD_CUDA_ROOT}/bin/nvcc)
  endif()
endif()
include(CheckLanguage)
check_language(CUDA)
if(NOT CMAKE_CUDA_COMPILER)
  if(PIXOOD_CUDA STREQUAL "ON")
    message(FATAL_ERROR "PIXOOD_CUDA=ON but no CUDA compiler (nvcc) was found: install the CUDA toolkit or set CUDACXX")
  endif()
  message(STATUS "CUDA backend: off (no nvcc found; PIXOOD_CUDA=AUTO)")
  return()
endif()

if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
  set(CMAKE_CUDA_ARCHITECTURES "80-real;86-real;87-real;89-real;90")
endif()
set(CMAKE_CUDA_STANDARD 17)  # the .cu files include only kernels.h; CMake 3.25 knows no CUDA20 for nvcc 13
set(CMAKE_CUDA_STANDARD_REQUIRED ON)
if(PIXOOD_CCACHE AND NOT CMAKE_CUDA_COMPILER_LAUNCHER)
  set(CMAKE_CUDA_COMPILER_LAUNCHER ${PIXOOD_CCACHE_LAUNCHER})
endif()
enable_language(CUDA)
# A dependency's -isystem /usr/include would reorder nvcc's host includes (breaking <cmath>'s #include_next).
list(APPEND CMAKE_CUDA_IMPLICIT_INCLUDE_DIRECTORIES /usr/include)
find_package(CUDAToolkit REQUIRED)
# cuBLASLt from the toolkit, or from a directory given as PIXOOD_CUBLASLT_ROOT (e.g. the pip package nvidia-cublas).
if(NOT TARGET CUDA::cublasLt)
  find_library(PIXOOD_CUBLASLT_LIBRARY NAMES cublasLt libcublasLt.so.13 libcublasLt.so.12
               HINTS ${PIXOOD_CUBLASLT_ROOT} PATH_SUFFIXES lib lib64 REQUIRED)
  add_library(CUDA::cublasLt SHARED IMPORTED)
  set_target_properties(CUDA::cublasLt PROPERTIES IMPORTED_LOCATION ${PIXOOD_CUBLASLT_LIBRARY})
endif()
# cuDNN 9 (the fused attention of SessionOptions::attention = cudnn): the toolkit's, or PIXOOD_CUDNN_ROOT.
find_library(PIXOOD_CUDNN_LIBRARY NAMES cudnn libcudnn.so.9 HINTS ${PIXOOD_CUDNN_ROOT} ${CUDAToolkit_LIBRARY_DIR}
             PATH_SUFFIXES lib lib64)
find_path(PIXOOD_CUDNN_INCLUDE cudnn_graph.h HINTS ${PIXOOD_CUDNN_ROOT}/include ${CUDAToolkit_INCLUDE_DIRS})
set(PIXOOD_HAVE_CUDNN OFF)
if(PIXOOD_CUDNN_LIBRARY AND PIXOOD_CUDNN_INCLUDE)
  set(PIXOOD_HAVE_CUDNN ON)
endif()
set(PIXOOD_HAVE_CUDA ON)
message(STATUS "CUDA backend: on (nvcc ${CMAKE_CUDA_COMPILER_VERSION}, architectures ${CMAKE_CUDA_ARCHITECTURES}, cuDNN ${PIXOOD_HAVE_CUDNN})")
