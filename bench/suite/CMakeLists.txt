# The error metrics of the benchmark suite (make bench), tested against closed-form differences.
# Debian's python3 has numpy (the python3 first on PATH may not).
find_program(TUMBLER_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT TUMBLER_SYSTEM_PYTHON)
  find_program(TUMBLER_SYSTEM_PYTHON NAMES python3 REQUIRED)
endif()
add_test(NAME bench_suite_metrics COMMAND ${TUMBLER_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_metrics.py)
set_tests_properties(bench_suite_metrics PROPERTIES LABELS unit TIMEOUT 60)

# The whole chain on quick inputs (simulates two tiny drums once and fills five tinier ones for the
# simulator sections, cached in the build folder's bench-cache/suite-quick; about a minute the
# first time, 30 s after). Needs tumbler-sim, tumbler-cg, bench-drum, bench-timestep and bench-solver built.
add_test(NAME bench_suite_quick_run
         COMMAND ${TUMBLER_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_quick_run.py ${PROJECT_BINARY_DIR})
# (Under the sanitizers the simulations run some 20 times slower: 600 s was not enough there.)
if(CMAKE_BUILD_TYPE STREQUAL "Sanitize")
  set(TUMBLER_QUICK_RUN_TIMEOUT 3600)
else()
  set(TUMBLER_QUICK_RUN_TIMEOUT 600)
endif()
set_tests_properties(bench_suite_quick_run PROPERTIES LABELS integration TIMEOUT ${TUMBLER_QUICK_RUN_TIMEOUT})
