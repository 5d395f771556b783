add_executable(bench-sim bench_sim.cpp)
target_link_libraries(bench-sim PRIVATE tumbler_sim CLI11::CLI11)
