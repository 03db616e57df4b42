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
foreach(suite unit backend parity cli)
  file(GLOB SUITE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${suite}/*.cpp)
  if(NOT PIXOOD_VIDEO)
    list(FILTER SUITE_SOURCES EXCLUDE REGEX "/(video|video_cli|errors_table)_test\\.cpp$")  # errors.md has video rows
  endif()
  if(SUITE_SOURCES)
    add_executable(${suite}_tests ${SUITE_SOURCES})
    target_link_libraries(${suite}_tests PRIVATE pixood_test_support GTest::gtest_main)
    pixood_warnings(${suite}_tests)
    if(suite STREQUAL "cli")
      add_dependencies(${suite}_tests pixood_cli)
    endif()
    if(TARGET pixood_cuda)  # loaded at run time (backend/cuda_plugin.h), so built before the tests run
      add_dependencies(${suite}_tests pixood_cuda pixood_fake_libcuda)
    endif()
    gtest_discover_tests(${suite}_tests TEST_PREFIX "${suite}." DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")
  endif()
endforeach()

# Every command shown in README.md and docs/ runs (or is excluded with a reason), and every --help matches
# docs/commands.md: tests/docs/doc_commands.py (Python standard library only).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
if(PIXOOD_VIDEO)  # the docs show video commands; a PIXOOD_VIDEO=OFF build (the GPU device bundle) skips it
  add_test(NAME docs.commands
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/docs/doc_commands.py
            --pixood $<TARGET_FILE:pixood_cli> --source ${PROJECT_SOURCE_DIR})
  set_tests_properties(docs.commands PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2" TIMEOUT 400)
endif()

# The library split: the CLI includes only public and pixood_tools headers; the core never includes tools.
add_test(NAME lint.includes COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/check_includes.py)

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

# The GPU device check cannot run here: its shell syntax, its plan (--dry-run), the Python half's argument parsing
# and its report on an empty run folder (every input reported missing) can.
add_test(NAME scripts.device_check
  COMMAND sh -c "bash -n '${PROJECT_SOURCE_DIR}/scripts/device_check.sh' && '${PROJECT_SOURCE_DIR}/scripts/device_check.sh' run --dry-run && '${PROJECT_SOURCE_DIR}/scripts/device_check.sh' pack --dry-run && d=$(mktemp -d) && '${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/scripts/gpu_peers.py' report --dir \"$d\" && grep -q 'gtest_backend.json' \"$d/device_check.json\" && '${Python3_EXECUTABLE}' '${PROJECT_SOURCE_DIR}/scripts/gpu_peers.py' frame --out \"$d/f.png\" --width 64 --height 32 && rm -rf \"$d\"")

# The Python module (python/, built with PIXOOD_PYTHON_MODULE): pytest under tests/python_module/, importing the
# build tree's package (build/python/pixood). Its threads test measures no speed (it holds on a loaded machine), so
# it needs no core to itself.
if(TARGET _pixood)
  set(PIXOOD_PY_ENV "PIXOOD_CLI=$<TARGET_FILE:pixood_cli>;PYTHONPATH=${PROJECT_BINARY_DIR}/python;OMP_NUM_THREADS=2")
  add_test(NAME python.module
    COMMAND ${PIXOOD_VENV_PYTHON} -m pytest -p no:cacheprovider -q ${CMAKE_CURRENT_SOURCE_DIR}/python_module)
  set_tests_properties(python.module PROPERTIES TIMEOUT 900 ENVIRONMENT "${PIXOOD_PY_ENV}")
endif()
