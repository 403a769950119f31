# Kill anywhere: `calibench sweep` and `calibench generate` killed with SIGKILL at random points
# and resumed give what an uninterrupted run gives, and never show a torn file.
if(TARGET calibench)
  calibench_test(test_kill_anywhere SOURCES test_kill_anywhere.cpp
    LIBS nlohmann_json::nlohmann_json TIMEOUT 900)
  add_dependencies(test_kill_anywhere calibench)
  if(TARGET calibench_lccnet)
    # `calibench train` too: the resumed weights are compared with an uninterrupted run's.
    target_link_libraries(test_kill_anywhere PRIVATE calibench::lccnet)
    target_compile_definitions(test_kill_anywhere PRIVATE CALIBENCH_HAVE_LEARNING=1)
  endif()
endif()

# Hostile environments: a full disk, a read-only folder, a file deleted mid-run, a folder of
# another run's data.
if(TARGET calibench)
  calibench_test(test_hostile_env SOURCES test_hostile_env.cpp LIBS nlohmann_json::nlohmann_json)
  add_dependencies(test_hostile_env calibench)
endif()
