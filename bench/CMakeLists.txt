add_executable(bench-sim bench_sim.cpp)
target_link_libraries(bench-sim PRIVATE tumbler_sim CLI11::CLI11)

find_package(benchmark REQUIRED)
add_executable(bench-kernels bench_kernels.cpp)
target_link_libraries(bench-kernels PRIVATE tumbler_sim benchmark::benchmark)
