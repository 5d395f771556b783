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
tumbler_add_test(test_rigid_body SOURCES simulator/test_rigid_body.cpp LIBS tumbler_sim)
tumbler_add_test(test_kernel_sphere_ellipsoid SOURCES simulator/test_kernel_sphere_ellipsoid.cpp LIBS tumbler_sim)
tumbler_add_test(test_kernel_ellipsoid_ellipsoid SOURCES simulator/test_kernel_ellipsoid_ellipsoid.cpp LIBS tumbler_sim)
