# Reports: report generation from a small sweep made in the test, the headless-browser check,
# bad input, and (test_demo) the quick demo end to end through the built `calibench` binary.
if(TARGET calibench_reports AND TARGET calibench_validate AND TARGET calibench_reference)
  # test_reports: the published numbers, the report's contents, the results folders it reads
  # and its Table 2 (helpers shared by these files: reports_fixtures.hpp).
  calibench_test(test_reports SOURCES test_published.cpp test_report_contents.cpp
    test_results_folders.cpp test_table2.cpp
    LIBS calibench::reports calibench::validate calibench::reference)
endif()
if(TARGET calibench)
  calibench_test(test_demo SOURCES test_demo.cpp TIMEOUT 900)
  add_dependencies(test_demo calibench)
endif()
