# The pixood library: every .cpp under src/ (one concept per file, see docs/architecture.md).
file(GLOB_RECURSE PIXOOD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(pixood STATIC ${PIXOOD_SOURCES})
target_include_directories(pixood
  PUBLIC ${PROJECT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pixood
  PUBLIC Threads::Threads
  PRIVATE PNG::PNG JPEG::JPEG ZLIB::ZLIB PkgConfig::LIBZIP nlohmann_json::nlohmann_json fmt::fmt
          DNNL::dnnl hwy::hwy hwy::hwy_contrib onnx onnx_proto ${CMAKE_DL_LIBS})
if(PIXOOD_FUZZ)
  # clang 14 crashes compiling Highway kernels inside OpenMP regions; the fuzz build runs on one thread.
  target_compile_options(pixood PUBLIC -Wno-unknown-pragmas -Wno-unused-const-variable)
else()
  target_link_libraries(pixood PUBLIC OpenMP::OpenMP_CXX)
endif()
target_compile_definitions(pixood PUBLIC PIXOOD_VERSION="${PROJECT_VERSION}")
pixood_warnings(pixood)
# Tests and tools reach internal headers as "core/...", "io/...".
add_library(pixood_internal INTERFACE)
target_include_directories(pixood_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pixood_internal INTERFACE pixood nlohmann_json::nlohmann_json fmt::fmt)
