# The Python package whvs in the build tree: BUILD/python/whvs/ holds the pure-Python modules
# (copied from python/whvs/) and, with WHVS_BUILD_PYTHON, the extension _whvs*.so, so that
# PYTHONPATH=BUILD/python imports it without pip. `whvs report` runs it from there.
set(WHVS_PY_OUT ${CMAKE_BINARY_DIR}/python/whvs)
file(GLOB WHVS_PY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/whvs/*.py)
set(WHVS_PY_COPIES)
foreach(f ${WHVS_PY_SOURCES})
  get_filename_component(name ${f} NAME)
  add_custom_command(OUTPUT ${WHVS_PY_OUT}/${name}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${WHVS_PY_OUT}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${f} ${WHVS_PY_OUT}/${name}
    DEPENDS ${f} VERBATIM)
  list(APPEND WHVS_PY_COPIES ${WHVS_PY_OUT}/${name})
endforeach()
add_custom_target(whvs_python_files ALL DEPENDS ${WHVS_PY_COPIES})
# whvs.__version__ (whvs/_version.py): the project version, as WHVS_VERSION of core/version.h
# and `whvs --version` (setup.py writes the same file into a pip install).
file(CONFIGURE OUTPUT ${WHVS_PY_OUT}/_version.py
  CONTENT "# The project version (CMakeLists.txt project(whvs VERSION ...)), written by the build.\n__version__ = \"@PROJECT_VERSION@\"\n"
  @ONLY)

if(WHVS_BUILD_PYTHON)
  pybind11_add_module(_whvs NO_EXTRAS src/bindings.cc)
  target_link_libraries(_whvs PRIVATE whvs_pipeline whvs_io whvs_camera whvs_core)
  target_compile_options(_whvs PRIVATE -Wall -Wextra)
  set_target_properties(_whvs PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${WHVS_PY_OUT})
  add_dependencies(_whvs whvs_python_files)
  message(STATUS "whvs: Python module for ${Python_EXECUTABLE} (pybind11 ${pybind11_VERSION})")
else()
  message(STATUS "whvs: Python module not built (pybind11 or the Python headers not found)")
endif()
