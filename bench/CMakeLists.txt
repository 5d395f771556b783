add_executable(bench-sim bench_sim.cpp)
target_link_libraries(bench-sim PRIVATE tumbler_sim CLI11::CLI11)

# The benchmark suite's simulator sections (issue 6): drums of any size from a cached fill, and
# the time step's error in collisions and elastic gases.
add_executable(bench-drum bench_drum.cpp)
target_link_libraries(bench-drum PRIVATE tumbler_sim CLI11::CLI11 tomlplusplus::tomlplusplus)
add_executable(bench-timestep bench_timestep.cpp)
target_link_libraries(bench-timestep PRIVATE tumbler_sim CLI11::CLI11)
# the physics tests' model builders (header only)
target_include_directories(bench-timestep PRIVATE ${PROJECT_SOURCE_DIR}/tests/simulator)
# The storage section: a full-precision trajectory written again with other output keys.
add_executable(recode-trajectory recode_trajectory.cpp)
target_link_libraries(recode-trajectory PRIVATE tumbler_sim CLI11::CLI11 nlohmann_json::nlohmann_json)
add_executable(bench-solver bench_solver.cpp)
target_link_libraries(bench-solver PRIVATE tumbler_sim CLI11::CLI11)

find_package(benchmark REQUIRED)
add_executable(bench-kernels bench_kernels.cpp)
target_link_libraries(bench-kernels PRIVATE tumbler_sim benchmark::benchmark)

add_executable(bench-cg bench_cg.cpp)
target_link_libraries(bench-cg PRIVATE tumbler_cg CLI11::CLI11)
target_compile_definitions(bench-cg PRIVATE TUMBLER_BINARY_DIR="${PROJECT_BINARY_DIR}")
add_dependencies(bench-cg tumbler-sim)

# The benchmark suite (make bench) is Python; its metric test is registered here.
add_subdirectory(suite)
