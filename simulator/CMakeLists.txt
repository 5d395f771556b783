file(GLOB TUMBLER_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER TUMBLER_SIM_SOURCES EXCLUDE REGEX ".*/main\\.cpp$")

add_library(tumbler_sim STATIC ${TUMBLER_SIM_SOURCES})
target_include_directories(tumbler_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src ${HDF5_INCLUDE_DIRS})
target_link_libraries(tumbler_sim PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX ${HDF5_C_LIBRARIES}
                      tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
target_compile_definitions(tumbler_sim PUBLIC ${HDF5_C_DEFINITIONS}
                           TUMBLER_VERSION="${PROJECT_VERSION}")

add_executable(tumbler-sim src/main.cpp)
target_link_libraries(tumbler-sim PRIVATE tumbler_sim CLI11::CLI11)

# The batched spheroid kernels (SpheroidPoints, SpheroidPairs) are vectorised only where std::sqrt
# need not set errno (it never does here: its arguments are sums of squares); the roots are the same.
set_source_files_properties(src/kernel_sphere_ellipsoid.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
set_source_files_properties(src/kernel_ellipsoid_ellipsoid.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
