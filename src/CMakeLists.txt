# Two libraries (docs/architecture.md):
#   pixood        core, io, model, stages, backend, api — what an application that embeds detection links; its
#                 public API is include/pixood/ (find_package(pixood) → pixood::pixood);
#   pixood_tools  fit, eval, export, synth, bench, data, detect, inspect, video, robotlog — the CLI's workflows on
#                 top of it.
# Sources are globbed per folder (one concept per file). Of backend/, only the interface and the registry (its
# top-level files) are globbed into the core: each backend is a folder of its own, added below with
# pixood_backend() as a library of its own (built in) or a plugin, and registered through its descriptor
# (backend/plugin_abi.h). A folder under backend/ that no pixood_backend() call claims stops the configuration.
set(PIXOOD_CORE_FOLDERS core io model stages api)
set(PIXOOD_TOOLS_FOLDERS bench data eval export fit detect inspect synth video robotlog)
foreach(kind CORE TOOLS)
  set(PIXOOD_${kind}_SOURCES "")
  foreach(folder ${PIXOOD_${kind}_FOLDERS})
    file(GLOB_RECURSE found CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${folder}/*.cpp)
    list(APPEND PIXOOD_${kind}_SOURCES ${found})
  endforeach()
endforeach()
file(GLOB PIXOOD_BACKEND_INTERFACE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/*.cpp)
list(APPEND PIXOOD_CORE_SOURCES ${PIXOOD_BACKEND_INTERFACE})

if(PIXOOD_SHARED)
  set(PIXOOD_LIBRARY_TYPE SHARED)
else()
  set(PIXOOD_LIBRARY_TYPE STATIC)
endif()

# Without PIXOOD_VIDEO only the input classification (video/source.cpp: names, no FFmpeg) stays.
if(NOT PIXOOD_VIDEO)
  list(FILTER PIXOOD_TOOLS_SOURCES EXCLUDE REGEX "/video/")
  list(APPEND PIXOOD_TOOLS_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/video/source.cpp)
endif()

add_library(pixood ${PIXOOD_LIBRARY_TYPE} ${PIXOOD_CORE_SOURCES})
add_library(pixood::pixood ALIAS pixood)
target_include_directories(pixood
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(pixood
  PUBLIC Threads::Threads
  PRIVATE PNG::PNG JPEG::JPEG ZLIB::ZLIB PkgConfig::LIBZIP nlohmann_json::nlohmann_json fmt::fmt
          DNNL::dnnl hwy::hwy hwy::hwy_contrib OpenSSL::Crypto ${CMAKE_DL_LIBS})
# Versioned file names, except in a wheel (pip install .), which cannot hold the symlinks between them.
if(NOT SKBUILD)
  set_target_properties(pixood PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
endif()
# The backends. pixood_backend(NAME FOLDER ENTRY [OPTION VAR] [SOURCES ...] [DEFINITIONS ...]) compiles SOURCES
# (default: every .cpp of FOLDER) into the object library pixood_backend_NAME, linked into the core, and lists
# ENTRY — the C function that returns its descriptor — in the generated backend_list.cpp that the registry reads.
# A plugin backend's entry is its library-side descriptor (a probe, no device headers); its plugin file is built
# apart. With OPTION VAR and VAR off nothing is compiled: ENTRY is generated as a descriptor of no device whose
# status says so ("not in this build: configured with VAR=OFF"; cmake/backend_off.cpp.in), registered under NAME
# (_ → -).
set(PIXOOD_BACKEND_ENTRIES "")
set(PIXOOD_BACKEND_FOLDERS "")
function(pixood_backend name)
  cmake_parse_arguments(B "" "FOLDER;ENTRY;OPTION" "SOURCES;DEFINITIONS" ${ARGN})
  if(B_OPTION AND NOT ${B_OPTION})
    string(REPLACE "_" "-" PIXOOD_OFF_NAME ${name})
    set(PIXOOD_OFF_OPTION ${B_OPTION})
    set(PIXOOD_OFF_ENTRY ${B_ENTRY})
    set(off ${CMAKE_CURRENT_BINARY_DIR}/backend_off_${name}.cpp)
    configure_file(${PROJECT_SOURCE_DIR}/cmake/backend_off.cpp.in ${off} @ONLY)
    target_sources(pixood PRIVATE ${off})
    set(PIXOOD_BACKEND_ENTRIES ${PIXOOD_BACKEND_ENTRIES} ${B_ENTRY} PARENT_SCOPE)
    set(PIXOOD_BACKEND_FOLDERS ${PIXOOD_BACKEND_FOLDERS} ${B_FOLDER} PARENT_SCOPE)
    return()
  endif()
  if(NOT B_SOURCES)
    file(GLOB B_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/${B_FOLDER}/*.cpp)
  endif()
  set(target pixood_backend_${name})
  add_library(${target} OBJECT ${B_SOURCES})
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/include ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE PIXOOD_VERSION="${PROJECT_VERSION}" ${B_DEFINITIONS})
  # The core's private dependencies, for their headers (the objects land in libpixood, which links them).
  target_link_libraries(${target} PRIVATE Threads::Threads fmt::fmt nlohmann_json::nlohmann_json DNNL::dnnl hwy::hwy
                        hwy::hwy_contrib)
  if(PIXOOD_FUZZ OR NOT PIXOOD_OPENMP)
    target_compile_options(${target} PRIVATE -Wno-unknown-pragmas -Wno-unused-const-variable)
  else()
    target_link_libraries(${target} PRIVATE OpenMP::OpenMP_CXX)
  endif()
  pixood_warnings(${target})
  target_sources(pixood PRIVATE $<TARGET_OBJECTS:${target}>)
  set(PIXOOD_BACKEND_ENTRIES ${PIXOOD_BACKEND_ENTRIES} ${B_ENTRY} PARENT_SCOPE)
  set(PIXOOD_BACKEND_FOLDERS ${PIXOOD_BACKEND_FOLDERS} ${B_FOLDER} PARENT_SCOPE)
endfunction()

# Built in, in this order: the oracle, the CPU (each optional: the top-level CMakeLists.txt's options).
pixood_backend(ref FOLDER ref ENTRY pixood_backend_ref OPTION PIXOOD_BACKEND_REF)
pixood_backend(cpu FOLDER cpu ENTRY pixood_backend_cpu OPTION PIXOOD_BACKEND_CPU)
# cuda: the library-side descriptor (the driver probe) always, so that an absent GPU or a build without nvcc says
# why; the plugin libpixood_cuda.so only where the toolchain is (cmake/Cuda.cmake). The plugin holds the CUDA
# runtime and cuBLASLt (~255 MB RSS once mapped), loaded only when a cuda backend is made. Only the plugin's files
# see the CUDA headers, so every other object is the same in CUDA and non-CUDA builds (one ccache entry for both).
set(PIXOOD_CUDA_PROBE_DEFINITIONS PIXOOD_CUDA_PLUGIN_FILE="libpixood_cuda.so")
if(PIXOOD_HAVE_CUDA)
  list(APPEND PIXOOD_CUDA_PROBE_DEFINITIONS PIXOOD_HAVE_CUDA)
endif()
pixood_backend(cuda FOLDER cuda ENTRY pixood_backend_cuda SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/probe.cpp
               DEFINITIONS ${PIXOOD_CUDA_PROBE_DEFINITIONS})
set(PIXOOD_CUDA_EMU_PROBE_DEFINITIONS PIXOOD_CUDA_EMU_PLUGIN_FILE="libpixood_cuda_emu.so")
if(PIXOOD_HAVE_CUDA_EMU)
  list(APPEND PIXOOD_CUDA_EMU_PROBE_DEFINITIONS PIXOOD_HAVE_CUDA_EMU)
endif()
pixood_backend(cuda_emu FOLDER cuda_emu ENTRY pixood_backend_cuda_emu
               SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda_emu/probe.cpp
               DEFINITIONS ${PIXOOD_CUDA_EMU_PROBE_DEFINITIONS})

# Every folder under backend/ is a backend someone added above: none is compiled in silently.
file(GLOB PIXOOD_BACKEND_DIRS LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/backend/*)
foreach(dir ${PIXOOD_BACKEND_DIRS})
  if(IS_DIRECTORY ${dir})
    get_filename_component(folder ${dir} NAME)
    if(NOT folder IN_LIST PIXOOD_BACKEND_FOLDERS)
      message(FATAL_ERROR "src/backend/${folder}/ is no backend src/CMakeLists.txt adds: add it with pixood_backend() "
                          "(docs/architecture.md, \"Backends\")")
    endif()
  endif()
endforeach()

# The list the registry reads (backend/plugin_loader.h: builtin_backends()).
set(PIXOOD_BACKEND_LIST_DECLS "")
set(PIXOOD_BACKEND_LIST_ITEMS "")
foreach(entry ${PIXOOD_BACKEND_ENTRIES})
  string(APPEND PIXOOD_BACKEND_LIST_DECLS "extern \"C\" const PixoodBackendTable* ${entry}(void);\n")
  string(APPEND PIXOOD_BACKEND_LIST_ITEMS "&${entry}, ")
endforeach()
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/backend_list.cpp CONTENT "// Generated (src/CMakeLists.txt): the \
backends this build registers, in order.\n#include \"backend/plugin_loader.h\"\n\n${PIXOOD_BACKEND_LIST_DECLS}\n\
namespace pixood {\n\nstd::span<const PixoodBackendEntry> builtin_backends() {\n  static const PixoodBackendEntry \
entries[] = {${PIXOOD_BACKEND_LIST_ITEMS}};\n  return entries;\n}\n\n}  // namespace pixood\n")
target_sources(pixood PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/backend_list.cpp)

if(PIXOOD_HAVE_CUDA)
  file(GLOB PIXOOD_CUDA_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/*.cpp
       ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/*.cu)
  list(FILTER PIXOOD_CUDA_SOURCES EXCLUDE REGEX "/probe\\.cpp$")  # the library's side
  add_library(pixood_cuda MODULE ${PIXOOD_CUDA_SOURCES})
  target_include_directories(pixood_cuda PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # Linked against the shared libpixood (one copy of the library in the process); in a static build the plugin
  # carries its own copy of what it uses, hidden (--exclude-libs). Either way it exports one symbol (plugin.map).
  target_link_libraries(pixood_cuda PRIVATE pixood fmt::fmt nlohmann_json::nlohmann_json CUDA::cudart_static
                        CUDA::cublasLt)
  target_link_options(pixood_cuda PRIVATE -Wl,--exclude-libs,ALL
                      -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/plugin.map -Wl,-z,defs)
  # Installed, it still finds cuBLASLt where it was linked (/usr/local/cuda/lib64 is not always on the loader path).
  set_target_properties(pixood_cuda PROPERTIES PREFIX "lib" INSTALL_RPATH_USE_LINK_PATH TRUE
                        LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/plugin.map)
  if(PIXOOD_HAVE_CUDNN)  # the fused attention (backend/cuda/cudnn_attention.cpp)
    target_compile_definitions(pixood_cuda PRIVATE PIXOOD_HAVE_CUDNN)
    target_include_directories(pixood_cuda SYSTEM PRIVATE ${PIXOOD_CUDNN_INCLUDE})
    target_link_libraries(pixood_cuda PRIVATE ${PIXOOD_CUDNN_LIBRARY})
  endif()
  # Kernels in several .cu files call each other only through host launchers: no relocatable device code.
  target_compile_options(pixood_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -lineinfo>)
  pixood_warnings(pixood_cuda)
  # The loader looks beside the binary that holds it: libpixood.so in a shared build, the executable in a static
  # one (the Python extension's copy: python/CMakeLists.txt).
  if(PIXOOD_SHARED)
    set_target_properties(pixood_cuda PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  else()
    set_target_properties(pixood_cuda PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
  endif()
endif()

# cuda-emu (cmake/CudaEmu.cmake): the emulation runtime, and the backend's sources compiled with the host compiler
# against it into a second plugin, libpixood_cuda_emu.so, beside the first. Each .cu file is compiled through a
# generated one-line .cpp that includes it (the sources are the GPU's, never copied), with the emulation's device
# header force-included and its include folder (mma.h) ahead of the toolkit's.
if(PIXOOD_HAVE_CUDA_EMU)
  file(GLOB PIXOOD_CUDA_EMU_RT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda_emu/*.cpp)
  # control.cpp: the plugin's own (nothing references it); probe.cpp: the library's side.
  list(FILTER PIXOOD_CUDA_EMU_RT_SOURCES EXCLUDE REGEX "/(control|probe)\\.cpp$")
  add_library(pixood_cuda_emu_rt STATIC ${PIXOOD_CUDA_EMU_RT_SOURCES})
  target_include_directories(pixood_cuda_emu_rt BEFORE PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda_emu/include
                             PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda_emu)
  target_include_directories(pixood_cuda_emu_rt SYSTEM PUBLIC ${PIXOOD_CUDA_EMU_HEADERS})
  target_compile_definitions(pixood_cuda_emu_rt PUBLIC PIXOOD_CUDA_EMU=1)
  target_compile_options(pixood_cuda_emu_rt PUBLIC -ffp-contract=off -fno-strict-aliasing)
  target_link_libraries(pixood_cuda_emu_rt PUBLIC Boost::context Threads::Threads)
  pixood_warnings(pixood_cuda_emu_rt)

  file(GLOB PIXOOD_CUDA_EMU_KERNELS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/*.cu)
  set(PIXOOD_CUDA_EMU_WRAPPERS "")
  foreach(cu ${PIXOOD_CUDA_EMU_KERNELS})
    get_filename_component(stem ${cu} NAME_WE)
    set(wrapper ${CMAKE_CURRENT_BINARY_DIR}/cuda_emu_kernels/${stem}.cpp)
    file(CONFIGURE OUTPUT ${wrapper} CONTENT "// Generated (src/CMakeLists.txt): ${stem}.cu for cuda-emu.\n#include \"backend/cuda/${stem}.cu\"\n")
    list(APPEND PIXOOD_CUDA_EMU_WRAPPERS ${wrapper})
  endforeach()
  set_source_files_properties(${PIXOOD_CUDA_EMU_WRAPPERS} PROPERTIES
    COMPILE_OPTIONS "-include;pixood_cuda_emu.h;-Wno-unknown-pragmas")
  file(GLOB PIXOOD_CUDA_EMU_HOST CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda/*.cpp)
  list(FILTER PIXOOD_CUDA_EMU_HOST EXCLUDE REGEX "/probe\\.cpp$")
  add_library(pixood_cuda_emu MODULE ${PIXOOD_CUDA_EMU_HOST} ${PIXOOD_CUDA_EMU_WRAPPERS}
              ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda_emu/control.cpp)
  target_include_directories(pixood_cuda_emu PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(pixood_cuda_emu PRIVATE pixood_cuda_emu_rt pixood fmt::fmt nlohmann_json::nlohmann_json)
  target_link_options(pixood_cuda_emu PRIVATE -Wl,--exclude-libs,ALL
                      -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda_emu/plugin.map -Wl,-z,defs)
  set_target_properties(pixood_cuda_emu PROPERTIES PREFIX "lib"
                        LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/backend/cuda_emu/plugin.map)
  pixood_warnings(pixood_cuda_emu)
  if(PIXOOD_SHARED)
    set_target_properties(pixood_cuda_emu PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  else()
    set_target_properties(pixood_cuda_emu PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
  endif()
endif()

add_library(pixood_tools ${PIXOOD_LIBRARY_TYPE} ${PIXOOD_TOOLS_SOURCES})
target_include_directories(pixood_tools PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>)
target_link_libraries(pixood_tools
  PUBLIC pixood nlohmann_json::nlohmann_json fmt::fmt
  PRIVATE JPEG::JPEG ZLIB::ZLIB PkgConfig::ZSTD PkgConfig::LZ4 DNNL::dnnl hwy::hwy onnx onnx_proto ${CMAKE_DL_LIBS})
if(PIXOOD_VIDEO)
  target_link_libraries(pixood_tools PRIVATE PkgConfig::FFMPEG)
endif()
# The bench report names the cpu backend's bf16 / int8 paths where that backend is built (this file only, so that
# the option changes no other object).
if(PIXOOD_BACKEND_CPU)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/bench/report.cpp PROPERTIES COMPILE_DEFINITIONS
                              PIXOOD_BACKEND_CPU)
endif()
if(NOT SKBUILD)
  set_target_properties(pixood_tools PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
endif()

foreach(lib pixood pixood_tools)
  target_compile_definitions(${lib} PUBLIC PIXOOD_VERSION="${PROJECT_VERSION}")
  if(PIXOOD_FUZZ OR NOT PIXOOD_OPENMP)
    # clang 14 crashes compiling Highway kernels inside OpenMP regions: the fuzz (and TSan) builds run on one thread.
    target_compile_options(${lib} PRIVATE -Wno-unknown-pragmas -Wno-unused-const-variable)
  else()
    target_link_libraries(${lib} PRIVATE OpenMP::OpenMP_CXX)
  endif()
  pixood_warnings(${lib})
endforeach()

# Tests and benchmarks reach internal headers as "core/...", "io/...".
add_library(pixood_internal INTERFACE)
target_include_directories(pixood_internal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
# They may call the backends' libraries directly (Highway's target control, oneDNN's ISA query).
target_link_libraries(pixood_internal INTERFACE pixood pixood_tools nlohmann_json::nlohmann_json fmt::fmt hwy::hwy
                      DNNL::dnnl)
if(NOT PIXOOD_FUZZ AND PIXOOD_OPENMP)
  target_link_libraries(pixood_internal INTERFACE OpenMP::OpenMP_CXX)
endif()
