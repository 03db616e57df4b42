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
# The CUDA backend (src/backend/cuda): AUTO builds it where nvcc is found, ON requires it, OFF leaves it out.
set(PIXOOD_CUDA AUTO CACHE STRING "CUDA backend: AUTO (where nvcc is found), ON or OFF")
set_property(CACHE PIXOOD_CUDA PROPERTY STRINGS AUTO ON OFF)

# Rebuilds of unchanged sources (other worktrees, the fuzz build, a fresh clone) come from ccache where it exists.
find_program(PIXOOD_CCACHE ccache)
if(PIXOOD_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${PIXOOD_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${PIXOOD_CCACHE})
endif()

include(cmake/Dependencies.cmake)
include(cmake/Warnings.cmake)
include(cmake/Cuda.cmake)

if(PIXOOD_SANITIZE)
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined>)
  add_link_options(-fsanitize=address,undefined)
endif()

if(PIXOOD_FUZZ)
  # Instrument the library for coverage-guided fuzzing; the targets link libFuzzer's main themselves.
  add_compile_options($<$<COMPILE_LANGUAGE:C,CXX>:-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer>)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(src)
if(NOT PIXOOD_FUZZ)
  add_subdirectory(tools/pixood)
endif()

if(PIXOOD_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PIXOOD_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(PIXOOD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
