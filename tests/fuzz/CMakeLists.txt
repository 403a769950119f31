# Fuzz harnesses of calibench's readers (tests/fuzz/README.md). Each is built twice over:
#  * always, as a replay program over its corpus folder (seeds and every past finding), run by
#    ctest with the label `fuzz` (fast; part of the default suite);
#  * with -DCALIBENCH_FUZZ=ON and clang++-14, as a libFuzzer binary fuzz_NAME.
set(fuzz_harnesses kitti_calib scan_bin sweep_spec records scene_yaml generate_settings
    method_config torch_file side_files external_reply)
set(fuzz_libs_kitti_calib calibench::core)
set(fuzz_libs_scan_bin calibench::core)
set(fuzz_libs_sweep_spec calibench::validate yaml-cpp)
set(fuzz_libs_records calibench::validate)
set(fuzz_libs_scene_yaml calibench::scenes)
set(fuzz_libs_generate_settings calibench::render)
set(fuzz_libs_method_config calibench::calib_anything calibench::edges calibench::mutual_info
    calibench::external calibench::learning yaml-cpp)
set(fuzz_libs_torch_file calibench::learning)
set(fuzz_libs_side_files calibench::core)
set(fuzz_libs_external_reply calibench::external)
set(learning_src ${CMAKE_SOURCE_DIR}/methods/learning/src)
set(learning_inc ${CMAKE_SOURCE_DIR}/methods/learning/include)
set(fuzz_sources_torch_file ${learning_src}/torch_file.cpp ${learning_src}/pickle.cpp)
set(fuzz_fuzzlibs_torch_file calibench::core calibench_torch)
set(fuzz_sources_method_config ${learning_src}/options.cpp)
set(fuzz_fuzzlibs_method_config calibench::calib_anything calibench::edges calibench::mutual_info
    calibench::external nlohmann_json::nlohmann_json yaml-cpp)
# Replayed beside the corpus: the full-size torch.save fixtures of tests/learning.
set(fuzz_extra_torch_file ${CMAKE_SOURCE_DIR}/tests/data/torch/lccnet_official_tiny_legacy.tar
    ${CMAKE_SOURCE_DIR}/tests/data/torch/lccnet_official_tiny_zip.pth)
foreach(h ${fuzz_harnesses})
  set(libs ${fuzz_libs_${h}})
  set(missing FALSE)
  foreach(lib ${libs})
    if(lib MATCHES "^calibench::" AND NOT TARGET ${lib})
      set(missing TRUE)
    endif()
  endforeach()
  if(missing)
    continue()
  endif()
  add_executable(replay_${h} fuzz_${h}.cpp replay_main.cpp)
  target_link_libraries(replay_${h} PRIVATE calibench_warnings ${libs})
  set_target_properties(replay_${h} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME fuzz.${h} COMMAND replay_${h} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${h} ${fuzz_extra_${h}})
  # Readers of calibench_core alone also carry `core` (CI's ASan + UBSan batch).
  set(labels fuzz)
  if("${fuzz_libs_${h}}" STREQUAL "calibench::core")
    list(APPEND labels core)
  endif()
  set_tests_properties(fuzz.${h} PROPERTIES LABELS "${labels}" TIMEOUT 120)
  if(CALIBENCH_FUZZ)
    # The fuzz build compiles only the reader of methods/learning it needs (torch_file.cpp,
    # options.cpp), not the whole learning library with its LibTorch-heavy sources, so the
    # instrumented build stays a few minutes; the replay programs link the libraries.
    if(DEFINED fuzz_fuzzlibs_${h})
      set(libs ${fuzz_fuzzlibs_${h}})
    endif()
    add_executable(fuzz_${h} fuzz_${h}.cpp ${fuzz_sources_${h}})
    target_compile_definitions(fuzz_${h} PRIVATE CALIBENCH_FUZZ_BUILD=1)
    if(DEFINED fuzz_sources_${h})
      target_include_directories(fuzz_${h} PRIVATE ${learning_inc})
    endif()
    target_link_libraries(fuzz_${h} PRIVATE ${libs})
    target_link_options(fuzz_${h} PRIVATE -fsanitize=fuzzer)
    set_target_properties(fuzz_${h} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  endif()
endforeach()
