# The pixood library: every .cpp under src/ (one concept per file, see docs/architecture.md).
file(GLOB_RECURSE PIXOOD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# The CUDA backend (backend/cuda: .cpp host code and .cu kernels) only where the toolchain is (cmake/Cuda.cmake).
if(PIXOOD_HAVE_CUDA)
  file(GLOB PIXOOD_CUDA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/*.cu)
  list(APPEND PIXOOD_SOURCES ${PIXOOD_CUDA_SOURCES})
else()
  list(FILTER PIXOOD_SOURCES EXCLUDE REGEX "/backend/cuda/")
endif()
add_library(pixood STATIC ${PIXOOD_SOURCES})
target_include_directories(pixood
  PUBLIC ${PROJECT_SOURCE_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pixood
  PUBLIC Threads::Threads
  PRIVATE PNG::PNG JPEG::JPEG ZLIB::ZLIB PkgConfig::LIBZIP nlohmann_json::nlohmann_json fmt::fmt
          DNNL::dnnl hwy::hwy hwy::hwy_contrib ${CMAKE_DL_LIBS})
if(PIXOOD_FUZZ)
  # clang 14 crashes compiling Highway kernels inside OpenMP regions; the fuzz build runs on one thread.
  target_compile_options(pixood PUBLIC -Wno-unknown-pragmas -Wno-unused-const-variable)
else()
  target_link_libraries(pixood PUBLIC OpenMP::OpenMP_CXX)
endif()
target_compile_definitions(pixood PUBLIC PIXOOD_VERSION="${PROJECT_VERSION}")
if(PIXOOD_HAVE_CUDA)
  target_compile_definitions(pixood PUBLIC PIXOOD_HAVE_CUDA)
  target_link_libraries(pixood PRIVATE CUDA::cudart_static CUDA::cublasLt)
  # Kernels in several .cu files call each other only through host launchers: no relocatable device code.
  target_compile_options(pixood PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -lineinfo>)
endif()
pixood_warnings(pixood)
# Tests and tools reach internal headers as "core/...", "io/...".
add_library(pixood_internal INTERFACE)
target_include_directories(pixood_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pixood_internal INTERFACE pixood nlohmann_json::nlohmann_json fmt::fmt)
