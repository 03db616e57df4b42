# libFuzzer targets (clang only): fuzz_<what>, one per .cpp here; scripts/run_fuzzers.sh runs them.
file(GLOB FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# The CLI's commands without main(), for the option-parsing target.
file(GLOB CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tools/pixood/*.cpp)
list(FILTER CLI_SOURCES EXCLUDE REGEX "/main\\.cpp$")
if(PIXOOD_VIDEO)  # as in tools/pixood/CMakeLists.txt
  set_source_files_properties(${PROJECT_SOURCE_DIR}/tools/pixood/cmd_detect.cpp
                              ${PROJECT_SOURCE_DIR}/tools/pixood/cmd_synth.cpp PROPERTIES COMPILE_DEFINITIONS PIXOOD_HAVE_VIDEO)
endif()
foreach(src ${FUZZ_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  if(name STREQUAL "fuzz_cli")
    add_executable(${name} ${src} ${CLI_SOURCES})
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tools/pixood)
    target_link_libraries(${name} PRIVATE CLI11::CLI11)
  else()
    add_executable(${name} ${src})
  endif()
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE pixood_internal)
endforeach()
