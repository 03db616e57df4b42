# Test programs: one GoogleTest binary per folder; every test is registered with CTest.
include(GoogleTest)
file(GLOB SUPPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
# Without PIXOOD_VIDEO: no FFmpeg, so no synthetic-video helper and no video tests.
if(NOT PIXOOD_VIDEO)
  list(FILTER SUPPORT_SOURCES EXCLUDE REGEX "/video_support\\.cpp$")
endif()
add_library(pixood_test_support STATIC ${SUPPORT_SOURCES})
target_include_directories(pixood_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pixood_test_support PUBLIC pixood_internal GTest::gtest GTest::gmock)
if(PIXOOD_VIDEO)
  target_link_libraries(pixood_test_support PUBLIC PkgConfig::FFMPEG)
endif()
target_compile_definitions(pixood_test_support PUBLIC
  PIXOOD_FIXTURES_DIR="${CMAKE_CURRENT_SOURCE_DIR}/fixtures"
  PIXOOD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  PIXOOD_CLI_PATH="$<TARGET_FILE:pixood_cli>")

# A stand-in libcuda.so.1 (tests/fake_driver/) for the driver probe's and plugin loader's tests without a GPU.
if(PIXOOD_HAVE_CUDA)
  add_library(pixood_fake_libcuda SHARED fake_driver/fake_libcuda.c)
  set_target_properties(pixood_fake_libcuda PROPERTIES OUTPUT_NAME cuda SUFFIX ".so.1" NO_SONAME ON
                        LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fake_driver)
  target_compile_definitions(pixood_test_support PUBLIC
    PIXOOD_FAKE_DRIVER_DIR="${CMAKE_CURRENT_BINARY_DIR}/fake_driver")
endif()
# cuda-emu's scheduling seeds: three in a normal build, one under the sanitizers (where a run costs several times as
# much: the orders are the same, the checks ASan's).
if(PIXOOD_SANITIZE)
  set(PIXOOD_CUDA_EMU_SEEDS 1 CACHE STRING "cuda-emu scheduling seeds the suites run under")
else()
  set(PIXOOD_CUDA_EMU_SEEDS 1 2 3 CACHE STRING "cuda-emu scheduling seeds the suites run under")
endif()
# A backend plugin file for the tests: ref's descriptor under the name ref-alias (tests/plugin/), chosen by name.
add_library(pixood_test_backend_plugin MODULE plugin/ref_alias_plugin.cpp)
target_link_libraries(pixood_test_backend_plugin PRIVATE pixood_internal)
set_target_properties(pixood_test_backend_plugin PROPERTIES PREFIX "lib")
target_compile_definitions(pixood_test_support PUBLIC
  PIXOOD_TEST_BACKEND_PLUGIN="$<TARGET_FILE:pixood_test_backend_plugin>")

foreach(suite unit backend parity cli)
  file(GLOB SUITE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/*.cpp)
  if(NOT PIXOOD_VIDEO)
    list(FILTER SUITE_SOURCES EXCLUDE REGEX "/(video|video_cli|errors_table)_test\\.cpp$")  # errors.md has video rows
  endif()
  if(SUITE_SOURCES)
    add_executable(${suite}_tests ${SUITE_SOURCES})
    target_link_libraries(${suite}_tests PRIVATE pixood_test_support GTest::gtest_main)
    add_dependencies(${suite}_tests pixood_test_backend_plugin)
    pixood_warnings(${suite}_tests)
    if(suite STREQUAL "cli")
      add_dependencies(${suite}_tests pixood_cli)
    endif()
    if(TARGET pixood_cuda)  # loaded at run time (backend/cuda/probe.h), so built before the tests run
      add_dependencies(${suite}_tests pixood_cuda pixood_fake_libcuda)
    endif()
    if(TARGET pixood_cuda_emu AND (suite STREQUAL "backend" OR suite STREQUAL "parity"))
      # cuda-emu's cases (the CUDA backend's kernels on the CPU, tests/support/backends.h) run apart, once per
      # scheduling seed (PIXOOD_CUDA_EMU_SEED): label cuda-emu, `ctest -L cuda-emu`.
      add_dependencies(${suite}_tests pixood_cuda_emu)
      gtest_discover_tests(${suite}_tests TEST_PREFIX "${suite}." DISCOVERY_TIMEOUT 60
        TEST_FILTER "-*cuda_emu*:*CudaEmu*" PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")
      foreach(seed ${PIXOOD_CUDA_EMU_SEEDS})
        gtest_discover_tests(${suite}_tests TEST_PREFIX "cuda-emu.seed${seed}.${suite}." DISCOVERY_TIMEOUT 60
          TEST_FILTER "*cuda_emu*:*CudaEmu*"
          PROPERTIES ENVIRONMENT "PIXOOD_CUDA_EMU_SEED=${seed}" LABELS cuda-emu)  # one variable: a list breaks
      endforeach()
    else()
      gtest_discover_tests(${suite}_tests TEST_PREFIX "${suite}." DISCOVERY_TIMEOUT 60
        PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")
    endif()
  endif()
endforeach()

# The int8 kernels under each oneDNN ISA cap (tests/backend/cpu_int8_test.cpp): the int8 path chosen at run time and
# its exact int32 products on AVX2 and AVX-512 without VNNI (7-bit weights) and with VNNI (8-bit); a cap above what
# the CPU has runs the CPU's own ISA (the test names what ran).
foreach(isa AVX2 AVX2_VNNI AVX512_CORE AVX512_CORE_VNNI)
  string(TOLOWER ${isa} isa_name)
  add_test(NAME backend.int8_isa_${isa_name} COMMAND backend_tests "--gtest_filter=*Int8*:*LinearKernel*int8*")
  set_tests_properties(backend.int8_isa_${isa_name} PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2;ONEDNN_MAX_CPU_ISA=${isa}")
endforeach()

if(TARGET pixood_cuda_emu)
  add_test(NAME scripts.device_check.emulated
    COMMAND ${PROJECT_SOURCE_DIR}/tests/cuda_emu/device_check_emulated.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  set_tests_properties(scripts.device_check.emulated PROPERTIES LABELS cuda-emu TIMEOUT 400
                       ENVIRONMENT "OMP_NUM_THREADS=2;PYTHON=${Python3_EXECUTABLE}")
endif()

# The CPU emulation of the CUDA execution model itself (src/backend/cuda_emu): its own kernels, compiled as the
# backend's .cu files are, against the emulated runtime and cuBLASLt.
if(TARGET pixood_cuda_emu_rt)
  add_executable(cuda_emu_tests cuda_emu/emulation_test.cpp)
  target_compile_options(cuda_emu_tests PRIVATE -include pixood_cuda_emu.h -Wno-unknown-pragmas)
  target_include_directories(cuda_emu_tests PRIVATE ${PROJECT_SOURCE_DIR}/src/backend/cuda_emu)
  target_link_libraries(cuda_emu_tests PRIVATE pixood_cuda_emu_rt GTest::gtest_main)
  pixood_warnings(cuda_emu_tests)
  gtest_discover_tests(cuda_emu_tests TEST_PREFIX "cuda-emu.emulation." DISCOVERY_TIMEOUT 60 PROPERTIES LABELS cuda-emu)
endif()

# Every command shown in README.md and docs/ runs (or is excluded with a reason), and every --help matches
# docs/commands.md: tests/docs/doc_commands.py (Python standard library only).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
if(PIXOOD_VIDEO)  # the docs show video commands; a PIXOOD_VIDEO=OFF build (the GPU device bundle) skips it
  add_test(NAME docs.commands
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/docs/doc_commands.py
            --pixood $<TARGET_FILE:pixood_cli> --source ${PROJECT_SOURCE_DIR})
  set_tests_properties(docs.commands PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2" TIMEOUT 400)
endif()

# Every relative link in README.md and docs/ resolves (file and #anchor), every repository path a doc or a comment
# cites exists, no file cites the external design notes by name; the self-test shows planted breaks are caught.
add_test(NAME docs.links COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_links.py
         --source ${PROJECT_SOURCE_DIR})
add_test(NAME docs.links_selftest
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/docs/check_links.py --self-test)

# benchmarks/scripts/thread_scaling.py runs (a tiny model, one short round, idle and one busy process; its times
# mean nothing).
add_test(NAME bench.thread_scaling_smoke
  COMMAND sh -c "d=$(mktemp -d) && '${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/benchmarks/scripts/thread_scaling.py' --pixood '$<TARGET_FILE:pixood_cli>' --smoke --conditions idle,load1 --policies cli --out \"$d\" >/dev/null && grep -q 'speed-up 2 vs 1' \"$d/thread_scaling.md\" && rm -rf \"$d\"")
set_tests_properties(bench.thread_scaling_smoke PROPERTIES TIMEOUT 300)
# benchmarks/scripts/thread_profile.py runs and finds the pool's profile lines (PIXOOD_POOL_PROFILE) on pixood's stderr.
add_test(NAME bench.thread_profile_smoke
  COMMAND sh -c "d=$(mktemp -d) && '${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/benchmarks/scripts/thread_profile.py' --pixood '$<TARGET_FILE:pixood_cli>' --smoke --out \"$d\" >/dev/null && grep -q 'pool profile of' \"$d/thread_profile.md\" && grep -q caller_cpu_ns \"$d/thread_profile.json\" && rm -rf \"$d\"")
set_tests_properties(bench.thread_profile_smoke PROPERTIES TIMEOUT 300)

# One direction of dependence: each src/ folder includes only its own and lower layers (core → io → model →
# backend → stages → api → the tools in their order); the CLI only public and pixood_tools headers. The self-test
# shows the lint refuses a wrong include of each kind.
add_test(NAME lint.includes COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_includes.py)
add_test(NAME lint.includes_selftest
  COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_includes.py --self-test)

# An outside project builds against the installed tree (find_package(pixood)) and runs on a model.
if(NOT PIXOOD_SANITIZE AND NOT PIXOOD_SANITIZE_THREAD)
  add_test(NAME install.consumer
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/consumer_test.sh ${PROJECT_BINARY_DIR}
            ${PROJECT_BINARY_DIR}/consumer-test)
  set_tests_properties(install.consumer PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1" TIMEOUT 600)
endif()

# Python tests: pytest under tests/python/ in the project virtual environment (`./run venv`), e.g. the ONNX export
# run by ONNX Runtime against pixood.
set(PIXOOD_VENV_PYTHON ${PROJECT_SOURCE_DIR}/.venv/bin/python)
add_test(NAME python.pytest
  COMMAND sh -c "test -x '${PIXOOD_VENV_PYTHON}' || { echo 'no ${PIXOOD_VENV_PYTHON}: run ./run venv first'; exit 1; }; exec '${PIXOOD_VENV_PYTHON}' -m pytest -p no:cacheprovider -q '${CMAKE_CURRENT_SOURCE_DIR}/python'")
set_tests_properties(python.pytest PROPERTIES TIMEOUT 1500
  ENVIRONMENT "PIXOOD_CLI=$<TARGET_FILE:pixood_cli>;OMP_NUM_THREADS=2")

# `pip install .` into a fresh venv with build isolation, offline from .venv/wheelhouse/ (./run venv), bounded in
# time; the wheel's objects come from ccache after the main build (tests/packaging/pip_install_check.py).
if(TARGET _pixood)
  add_test(NAME python.pip_install
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/packaging/pip_install_check.py
            --source ${PROJECT_SOURCE_DIR} --wheelhouse ${PROJECT_SOURCE_DIR}/.venv/wheelhouse
            --cli $<TARGET_FILE:pixood_cli> --timeout 1200)
  set_tests_properties(python.pip_install PROPERTIES TIMEOUT 1500 RUN_SERIAL TRUE)
endif()

# The GPU device check's logic without a GPU: its shell syntax, its plans (--dry-run), the Python half's argument
# parsing and its report on an empty run folder (every input reported missing); and (label cuda-emu) a whole run
# against cuda-emu, its GPU-only steps skipped and its times marked as the emulation's.
add_test(NAME scripts.device_check
  COMMAND sh -c "bash -n '${PROJECT_SOURCE_DIR}/scripts/device_check.sh' && '${PROJECT_SOURCE_DIR}/scripts/device_check.sh' run --dry-run && '${PROJECT_SOURCE_DIR}/scripts/device_check.sh' pack --dry-run && d=$(mktemp -d) && '${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/scripts/gpu_peers.py' report --dir \"$d\" && grep -q '\"steps\"' \"$d/device_check.json\" && '${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/scripts/gpu_peers.py' frame --out \"$d/f.png\" --width 64 --height 32 && rm -rf \"$d\"")

# The Python module (python/, built with PIXOOD_PYTHON_MODULE): pytest under tests/python_module/, importing the
# build tree's package (build/python/pixood). Its threads test measures no speed (it holds on a loaded machine), so
# it needs no core to itself.
if(TARGET _pixood)
  set(PIXOOD_PY_ENV "PIXOOD_CLI=$<TARGET_FILE:pixood_cli>;PYTHONPATH=${PROJECT_BINARY_DIR}/python;OMP_NUM_THREADS=2;PIXOOD_TEST_BACKEND_PLUGIN=$<TARGET_FILE:pixood_test_backend_plugin>")
  add_test(NAME python.module
    COMMAND ${PIXOOD_VENV_PYTHON} -m pytest -p no:cacheprovider -q ${CMAKE_CURRENT_SOURCE_DIR}/python_module)
  set_tests_properties(python.module PROPERTIES TIMEOUT 900 ENVIRONMENT "${PIXOOD_PY_ENV}")
endif()
