# The pixood CLI: parse, call the libraries, print. It includes only public headers (include/pixood/) and
# pixood_tools' headers (src/{bench,data,eval,export,fit,robotlog,run,synth,video}/); scripts/check_includes.py
# (CTest lint.includes) checks it.
file(GLOB PIXOOD_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(pixood_cli ${PIXOOD_CLI_SOURCES})
set_target_properties(pixood_cli PROPERTIES OUTPUT_NAME pixood RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
target_link_libraries(pixood_cli PRIVATE pixood_tools CLI11::CLI11 fmt::fmt)
pixood_warnings(pixood_cli)
if(PIXOOD_VIDEO)  # the two commands with video paths (detect --input VIDEO, synth --video)
  set_source_files_properties(cmd_detect.cpp cmd_synth.cpp PROPERTIES COMPILE_DEFINITIONS PIXOOD_HAVE_VIDEO)
endif()
