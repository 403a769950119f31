# Every method calibench ships, registered by register_builtin_methods().
calibench_module(methods_all SOURCES src/builtin.cpp PUBLIC_LIBS calibench::methods)
foreach(m reference learning lccnet regnet calibnet calib_anything edges mutual_info external)
  if(TARGET calibench_${m})
    target_link_libraries(calibench_methods_all PUBLIC calibench::${m})
    string(TOUPPER ${m} M)
    target_compile_definitions(calibench_methods_all PRIVATE CALIBENCH_HAVE_${M}=1)
  endif()
endforeach()
