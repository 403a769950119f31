# Warnings are set once, here, on an INTERFACE target that every calibench target links.
# Third-party headers come in as SYSTEM includes through their imported targets, so -Werror
# applies to our code only.
add_library(calibench_warnings INTERFACE)
target_compile_options(calibench_warnings INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor
  -Wno-unused-parameter>)
if(CALIBENCH_WERROR)
  target_compile_options(calibench_warnings INTERFACE $<$<COMPILE_LANGUAGE:CXX>:-Werror>)
endif()
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  message(STATUS "calibench: no CMAKE_BUILD_TYPE given; pass -DCMAKE_BUILD_TYPE=Release for speed")
endif()

# calibench_module(name SOURCES ... PUBLIC_LIBS ... PRIVATE_LIBS ...)
# Declares one module library with its public headers under <module>/include.
function(calibench_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  add_library(calibench_${name} ${ARG_SOURCES})
  add_library(calibench::${name} ALIAS calibench_${name})
  target_include_directories(calibench_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(calibench_${name} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE calibench_warnings ${ARG_PRIVATE_LIBS})
  set_target_properties(calibench_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()
