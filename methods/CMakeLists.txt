# methods/: the interface and registry (calibench_methods), then one folder per method, each
# its own target. calibench_methods_all (methods/all) links every method and registers them.
calibench_module(methods
  SOURCES src/method.cpp src/refined.cpp
  PUBLIC_LIBS calibench::core yaml-cpp)

foreach(sub ${CALIBENCH_METHOD_DIRS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
