# tumbler_add_test(<name> SOURCES <files...> [LIBS <targets...>] [LABELS <unit|integration|slow>])
# One GoogleTest executable; its tests are discovered and labelled, so `ctest -L unit` or
# `ctest -LE slow` pick them. Tests run with the source tree's data/ reachable through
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
  gtest_discover_tests(${name} PROPERTIES LABELS "${T_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()
