# `cmake --install`: the libraries, the CLI, the public headers and a CMake package, so that another project's
# find_package(pixood CONFIG) gives pixood::pixood (docs/architecture.md#using-pixood-from-another-project).
include(CMakePackageConfigHelpers)
set(PIXOOD_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/pixood)
if(NOT PIXOOD_FUZZ)
  # Installed binaries find the libraries beside them.
  set_target_properties(pixood_cli pixood_tools PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR};$ORIGIN")
  install(TARGETS pixood_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(TARGETS pixood EXPORT pixoodTargets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# The CLI's workflows: installed for the CLI, not a public API (no headers).
install(TARGETS pixood_tools LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/pixood DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT pixoodTargets NAMESPACE pixood:: DESTINATION ${PIXOOD_CMAKE_DIR})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/pixoodConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/pixoodConfig.cmake INSTALL_DESTINATION ${PIXOOD_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/pixoodConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/pixoodConfig.cmake ${PROJECT_BINARY_DIR}/pixoodConfigVersion.cmake
        DESTINATION ${PIXOOD_CMAKE_DIR})
if(TARGET pixood_cuda)
  # The CUDA plugin beside libpixood.so, where the loader looks (backend/cuda/probe.h).
  install(TARGETS pixood_cuda LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()
