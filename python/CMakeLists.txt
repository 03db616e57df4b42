# The Python module pixood (nanobind): python/pixood/ (pure Python) + the extension pixood._pixood.
# In a normal build (PIXOOD_PYTHON_MODULE) the package is assembled in build/python/pixood/ for the tests
# (PYTHONPATH=build/python);
# `pip install .` (scikit-build-core, pyproject.toml) builds the same targets with the same flags and installs the
# "python" component.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
                OUTPUT_VARIABLE nb_cmake_dir OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE nb_found)
if(NOT nb_found EQUAL 0)
  message(FATAL_ERROR "PIXOOD_PYTHON_MODULE: ${Python_EXECUTABLE} has no nanobind (./run venv installs it)")
endif()
# nanobind's sources and headers are compiled from a copy in the build tree: pip's isolated build environment
# lives at a random /tmp path, which would give every object of the extension a new ccache key on every
# `pip install .`; below the build tree they hash like the main build's (CCACHE_BASEDIR, CMakeLists.txt).
get_filename_component(nb_package_dir ${nb_cmake_dir} DIRECTORY)
set(nb_copy ${PROJECT_BINARY_DIR}/nanobind)
file(COPY ${nb_package_dir}/ DESTINATION ${nb_copy} PATTERN "__pycache__" EXCLUDE PATTERN "*.pyc" EXCLUDE)
set(nanobind_DIR ${nb_copy}/cmake CACHE PATH "nanobind's CMake package: the build tree's copy" FORCE)
find_package(nanobind CONFIG REQUIRED)

set(PIXOOD_PY_DIR ${PROJECT_BINARY_DIR}/python/pixood)
nanobind_add_module(_pixood NB_STATIC src/pixood_ext.cpp src/metrics_ext.cpp src/tools_ext.cpp src/video_ext.cpp
                    src/mcap_ext.cpp)
target_link_libraries(_pixood PRIVATE pixood pixood_tools)
set_target_properties(_pixood PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PIXOOD_PY_DIR})
if(SKBUILD)
  set_target_properties(_pixood PROPERTIES INSTALL_RPATH "$ORIGIN")
endif()

# The pure-Python files beside the extension in the build tree (copied when they change).
file(GLOB_RECURSE PIXOOD_PY_SOURCES CONFIGURE_DEPENDS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR}/pixood
     ${CMAKE_CURRENT_SOURCE_DIR}/pixood/*.py ${CMAKE_CURRENT_SOURCE_DIR}/pixood/*.pyi
     ${CMAKE_CURRENT_SOURCE_DIR}/pixood/py.typed)
set(copied "")
foreach(f ${PIXOOD_PY_SOURCES})
  add_custom_command(OUTPUT ${PIXOOD_PY_DIR}/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/pixood/${f} ${PIXOOD_PY_DIR}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/pixood/${f})
  list(APPEND copied ${PIXOOD_PY_DIR}/${f})
endforeach()
add_custom_target(pixood_python_files ALL DEPENDS ${copied})

# Type stubs of the extension, generated from its signatures and docstrings (nanobind's stubgen).
nanobind_add_stub(pixood_stub MODULE pixood._pixood OUTPUT ${PIXOOD_PY_DIR}/_pixood.pyi
                  PYTHON_PATH ${PROJECT_BINARY_DIR}/python DEPENDS _pixood pixood_python_files)
add_custom_target(pixood_python ALL DEPENDS _pixood pixood_python_files pixood_stub)
# Statically linked, the extension looks for the CUDA plugin beside itself (src/CMakeLists.txt); with the shared
# libraries, beside libpixood.so.
if(TARGET pixood_cuda AND NOT PIXOOD_SHARED)
  set_target_properties(pixood_cuda PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PIXOOD_PY_DIR})
  add_dependencies(pixood_python pixood_cuda)
  install(TARGETS pixood_cuda LIBRARY DESTINATION pixood COMPONENT python)
endif()
# pip install . (pyproject.toml: PIXOOD_SHARED=ON): the shared libraries (and the CUDA plugin) go into the package
# folder beside the extension, which finds them through its $ORIGIN run path.
if(SKBUILD AND PIXOOD_SHARED)
  set_target_properties(pixood pixood_tools PROPERTIES INSTALL_RPATH "$ORIGIN")
  install(TARGETS pixood pixood_tools LIBRARY DESTINATION pixood COMPONENT python NAMELINK_SKIP)
  if(TARGET pixood_cuda)
    set_target_properties(pixood_cuda PROPERTIES INSTALL_RPATH "$ORIGIN")
    add_dependencies(pixood_python pixood_cuda)
    install(TARGETS pixood_cuda LIBRARY DESTINATION pixood COMPONENT python)
  endif()
endif()

install(TARGETS _pixood LIBRARY DESTINATION pixood COMPONENT python)
install(FILES ${PIXOOD_PY_DIR}/_pixood.pyi DESTINATION pixood COMPONENT python)
