# Unit tests: pure functions and small scenes, seconds. Integration: the tumbler-sim executable on
# small scenes. Slow: long physics checks, run by `make test-all` only.
tumbler_add_test(test_scene SOURCES simulator/test_scene.cpp LIBS tumbler_sim)
tumbler_add_test(test_trajectory SOURCES simulator/test_trajectory.cpp LIBS tumbler_sim)
tumbler_add_test(test_checkpoint SOURCES simulator/test_checkpoint.cpp LIBS tumbler_sim)
tumbler_add_test(test_contact SOURCES simulator/test_contact.cpp LIBS tumbler_sim)
tumbler_add_test(test_dynamics SOURCES simulator/test_dynamics.cpp LIBS tumbler_sim)
tumbler_add_test(test_cli SOURCES simulator/test_cli.cpp LIBS tumbler_sim LABELS integration)
add_dependencies(test_cli tumbler-sim)
tumbler_add_test(test_drum SOURCES simulator/test_drum.cpp LIBS tumbler_sim)
tumbler_add_test(test_reorder SOURCES simulator/test_reorder.cpp LIBS tumbler_sim)
tumbler_add_test(test_neighbor SOURCES simulator/test_neighbor.cpp LIBS tumbler_sim)
tumbler_add_test(test_work_sharing SOURCES simulator/test_work_sharing.cpp LIBS tumbler_sim)
tumbler_add_test(test_rigid_body SOURCES simulator/test_rigid_body.cpp LIBS tumbler_sim)
tumbler_add_test(test_kernel_sphere_ellipsoid SOURCES simulator/test_kernel_sphere_ellipsoid.cpp LIBS tumbler_sim)
tumbler_add_test(test_kernel_ellipsoid_ellipsoid SOURCES simulator/test_kernel_ellipsoid_ellipsoid.cpp LIBS tumbler_sim)
tumbler_add_test(test_spheroid_dynamics SOURCES simulator/test_spheroid_dynamics.cpp LIBS tumbler_sim)
tumbler_add_test(test_stress_spheroid_drum SOURCES simulator/test_stress_spheroid_drum.cpp LIBS tumbler_sim LABELS slow)
add_subdirectory(cgtool)
add_subdirectory(fit)
# Stress tests (issue 6): one executable, the NaN guard's tests as unit, the stress scenarios slow.
add_executable(test_stress simulator/test_stress.cpp)
target_link_libraries(test_stress PRIVATE tumbler_sim GTest::gtest GTest::gtest_main)
target_compile_definitions(test_stress PRIVATE
  TUMBLER_SOURCE_DIR="${PROJECT_SOURCE_DIR}" TUMBLER_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(test_stress tumbler-sim)
gtest_discover_tests(test_stress TEST_FILTER "NanGuard.*" PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)
gtest_discover_tests(test_stress TEST_FILTER "Stress.*" PROPERTIES LABELS slow ENVIRONMENT "OMP_NUM_THREADS=1"
                     DISCOVERY_TIMEOUT 60)
