# python/: the `calibench` Python package (pybind11 module _calibench plus pure-Python files),
# assembled in <build>/python/calibench so that `PYTHONPATH=<build>/python` makes it
# importable. An adapter like cli/: it may link validate and core.
#
# Debian's python3 is preferred: python3-numpy, python3-pytest and pybind11-dev install into
# it, and a pyenv or conda python first on the PATH usually lacks them.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(pybind11 2.6 CONFIG REQUIRED)

set(CALIBENCH_PYTHON_DIR ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "")
set(CALIBENCH_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL "")

# NO_EXTRAS: no LTO (a serial LTO link of validate and core costs minutes on 2 cores).
pybind11_add_module(calibench_python MODULE NO_EXTRAS src/module.cpp)
set_target_properties(calibench_python PROPERTIES
  OUTPUT_NAME _calibench
  LIBRARY_OUTPUT_DIRECTORY ${CALIBENCH_PYTHON_DIR}/calibench)
target_link_libraries(calibench_python PRIVATE calibench_warnings calibench::validate calibench::core)

# The pure-Python files, copied beside the module at every build.
set(CALIBENCH_PY_FILES __init__.py worker.py)
set(copied "")
foreach(f ${CALIBENCH_PY_FILES})
  add_custom_command(OUTPUT ${CALIBENCH_PYTHON_DIR}/calibench/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/calibench/${f}
            ${CALIBENCH_PYTHON_DIR}/calibench/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/calibench/${f})
  list(APPEND copied ${CALIBENCH_PYTHON_DIR}/calibench/${f})
endforeach()
add_custom_target(calibench_python_files ALL DEPENDS ${copied})
add_dependencies(calibench_python calibench_python_files)
