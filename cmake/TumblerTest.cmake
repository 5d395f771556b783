# tumbler_add_test(<name> SOURCES <files...> [LIBS <targets...>] [LABELS <unit|integration|slow>])
# One GoogleTest executable; its tests are discovered and labelled, so `ctest -L unit` or
# `ctest -LE slow` pick them; slow tests run on one OpenMP thread. Tests run with the source tree's data/ reachable through
# TUMBLER_SOURCE_DIR and the built binaries through TUMBLER_BINARY_DIR.
include(GoogleTest)
function(tumbler_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    TUMBLER_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TUMBLER_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT T_LABELS)
    set(T_LABELS unit)
  endif()
  # Slow tests are long single simulations that ctest -j runs side by side: one OpenMP thread
  # each, or two 2-thread processes on two cores spin against each other (the stress drums took
  # over 30 min instead of 12-17).
  set(T_ENV "")
  if(T_LABELS STREQUAL "slow")
    set(T_ENV ENVIRONMENT "OMP_NUM_THREADS=1")
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${T_LABELS}" ${T_ENV} DISCOVERY_TIMEOUT 60)
endfunction()
