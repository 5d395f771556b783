# cgtool tests (issue 4). Unit: kernels, accumulation, derived fields on synthetic data.
# Integration: tumbler-cg and tumbler-sim executables on small scenes (seconds).
tumbler_add_test(test_cg_kernel SOURCES test_kernel.cpp LIBS tumbler_cg)
tumbler_add_test(test_cg_fields SOURCES test_fields.cpp synthetic.cpp LIBS tumbler_cg)
tumbler_add_test(test_cg_streams SOURCES test_streams.cpp synthetic.cpp LIBS tumbler_cg)
tumbler_add_test(test_cg_derived SOURCES test_derived.cpp LIBS tumbler_cg)
tumbler_add_test(test_cg_h5io SOURCES test_h5io.cpp synthetic.cpp LIBS tumbler_cg)
tumbler_add_test(test_cg_cli SOURCES test_cli.cpp synthetic.cpp LIBS tumbler_cg LABELS integration)
add_dependencies(test_cg_cli tumbler-cg)
# Stored trajectories and the fields the tool made of them (tests/data/README.md).
target_compile_definitions(test_cg_cli PRIVATE TUMBLER_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
tumbler_add_test(test_cg_static_bed SOURCES test_static_bed.cpp LIBS tumbler_cg LABELS integration)
add_dependencies(test_cg_static_bed tumbler-sim)
