# Google Benchmark programs: bench_<what>, one per .cpp here.
file(GLOB BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE pixood_internal benchmark::benchmark hwy::hwy)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  pixood_warnings(${name})
endforeach()
