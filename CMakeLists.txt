cmake_minimum_required(VERSION 3.25)
project(pixood VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PIXOOD_BUILD_TESTS "Build the GoogleTest suite" ON)
option(PIXOOD_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(PIXOOD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(PIXOOD_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(PIXOOD_SANITIZE_THREAD "Build with ThreadSanitizer (./run tsan)" OFF)
option(PIXOOD_OPENMP "Thread the kernels with OpenMP (off: one thread, as the fuzz and TSan builds)" ON)
option(PIXOOD_SHARED "Build pixood and pixood_tools as shared libraries" ON)
# Off: no FFmpeg (video inputs and synth --video are refused with a message): the GPU device bundle's build.
option(PIXOOD_VIDEO "Video files, streams and cameras through FFmpeg (src/video)" ON)
# The Python module (python/, nanobind) needs the project virtual environment's Python (./run venv); pip install .
# (scikit-build-core) turns it on with its own interpreter.
if((EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/.venv/bin/python OR SKBUILD) AND PIXOOD_VIDEO)
  set(PIXOOD_PYTHON_MODULE_DEFAULT ON)
else()
  set(PIXOOD_PYTHON_MODULE_DEFAULT OFF)
endif()
option(PIXOOD_PYTHON_MODULE "Build the Python module pixood (python/)" ${PIXOOD_PYTHON_MODULE_DEFAULT})
if(PIXOOD_PYTHON_MODULE AND NOT PIXOOD_VIDEO)
  message(FATAL_ERROR "PIXOOD_PYTHON_MODULE needs PIXOOD_VIDEO (Session.detect_video)")
endif()
if(PIXOOD_PYTHON_MODULE AND NOT SKBUILD AND NOT Python_EXECUTABLE)
  set(Python_EXECUTABLE ${CMAKE_CURRENT_SOURCE_DIR}/.venv/bin/python)
endif()
include(GNUInstallDirs)
# The host backends (src/backend/ref, src/backend/cpu), each a library of its own (src/CMakeLists.txt). One
# configured OFF stays registered as "not in this build", so that asking for it says so.
option(PIXOOD_BACKEND_REF "The ref backend (plain loops: the oracle the tests compare every backend with)" ON)
option(PIXOOD_BACKEND_CPU "The cpu backend (oneDNN and Highway; the default --backend)" ON)
if(PIXOOD_BUILD_TESTS AND NOT (PIXOOD_BACKEND_REF AND PIXOOD_BACKEND_CPU))
  message(FATAL_ERROR "the tests need the ref and cpu backends: configure with -DPIXOOD_BUILD_TESTS=OFF to leave one out")
endif()
# The CUDA backend (src/backend/cuda): AUTO builds it where nvcc is found, ON requires it, OFF leaves it out.
set(PIXOOD_CUDA AUTO CACHE STRING "CUDA backend: AUTO (where nvcc is found), ON or OFF")
set_property(CACHE PIXOOD_CUDA PROPERTY STRINGS AUTO ON OFF)

# Rebuilds of unchanged sources (other worktrees, the fuzz build, a fresh clone) come from ccache where it exists.
# Paths under the source tree are hashed relative to it (base_dir; no_hash_dir for -g builds), so every clone of
# the repository shares one cache whatever its absolute path.
find_program(PIXOOD_CCACHE ccache)
if(PIXOOD_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(PIXOOD_CCACHE_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_BASEDIR=${PROJECT_SOURCE_DIR} CCACHE_NOHASHDIR=1
      ${PIXOOD_CCACHE})
  set(CMAKE_C_COMPILER_LAUNCHER ${PIXOOD_CCACHE_LAUNCHER})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${PIXOOD_CCACHE_LAUNCHER})
endif()

include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)
include(cmake/Cuda.cmake)
if(PIXOOD_SHARED AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # Calls inside the shared libraries stay direct (no PLT), as in a static build.
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-fno-semantic-interposition>)
endif()

if(PIXOOD_SANITIZE)
  add_compile_options("$<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=address,undefined;-fno-omit-frame-pointer;-fno-sanitize-recover=undefined>")
  add_link_options(-fsanitize=address,undefined)
endif()

if(PIXOOD_SANITIZE_THREAD)
  add_compile_options("$<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=thread;-fno-omit-frame-pointer>")
  add_link_options(-fsanitize=thread)
endif()

if(PIXOOD_FUZZ)
  # Instrument the library for coverage-guided fuzzing; the targets link libFuzzer's main themselves.
  add_compile_options("$<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=fuzzer-no-link,address,undefined;-fno-omit-frame-pointer>")
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(src)
if(NOT PIXOOD_FUZZ)
  add_subdirectory(tools/pixood)
endif()
include(cmake/Install.cmake)
if(PIXOOD_PYTHON_MODULE AND NOT PIXOOD_FUZZ AND NOT PIXOOD_SANITIZE AND NOT PIXOOD_SANITIZE_THREAD)
  add_subdirectory(python)
endif()

if(PIXOOD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PIXOOD_BUILD_BENCHMARKS)
  # Sources in benchmarks/micro/, programs in build/benchmarks/ (the paths docs/BENCHMARKS.md's commands use).
  add_subdirectory(benchmarks/micro benchmarks)
endif()
if(PIXOOD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
