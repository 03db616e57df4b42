# Every dependency comes from Debian packages; ./run installs them.
find_package(Threads REQUIRED)
# The clang fuzz and TSan builds run without OpenMP (src/CMakeLists.txt): they must not need clang's runtime
# (libomp-dev, not in ./run's list).
if(PIXOOD_OPENMP AND NOT PIXOOD_FUZZ)
  find_package(OpenMP REQUIRED)
endif()
find_package(PNG REQUIRED)
find_package(JPEG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
# libzip's CMake config in Debian wants the zipcmp/zipmerge tools; its pkg-config file does not.
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET libzip)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(dnnl REQUIRED)
find_package(hwy REQUIRED)
# pixood export: the ONNX C++ library (checker, shape inference) over protobuf.
find_package(Protobuf REQUIRED)
find_package(ONNX REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
# Robot logs (src/robotlog): MCAP chunk compression.
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
# Video files and streams (src/video): FFmpeg's libraries through their pkg-config files.
if(PIXOOD_VIDEO)
  pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET libavformat libavcodec libswscale libavdevice libavutil)
endif()
if(PIXOOD_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(PIXOOD_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
