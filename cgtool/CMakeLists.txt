# cgtool: the coarse-graining library tumbler_cg and the executable tumbler-cg (issue 4).
# It reads trajectory files (docs/trajectory-format.md) with its own HDF5 code: nothing from
# simulator/ is linked.
file(GLOB TUMBLER_CG_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
list(FILTER TUMBLER_CG_SOURCES EXCLUDE REGEX ".*/main\\.cpp$")

add_library(tumbler_cg STATIC ${TUMBLER_CG_SOURCES})
target_include_directories(tumbler_cg PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src ${HDF5_INCLUDE_DIRS})
target_link_libraries(tumbler_cg PUBLIC OpenMP::OpenMP_CXX ${HDF5_C_LIBRARIES}
                      tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json)
target_compile_definitions(tumbler_cg PUBLIC ${HDF5_C_DEFINITIONS}
                           TUMBLER_VERSION="${PROJECT_VERSION}")

# The contact-stress loops are vectorised (lucy_simd.hpp): sqrt vectorises only without errno,
# and selects between values only without trapping math (cgtool never reads FP exceptions).
target_compile_options(tumbler_cg PRIVATE -fno-math-errno -fno-trapping-math)

add_executable(tumbler-cg src/main.cpp)
target_link_libraries(tumbler-cg PRIVATE tumbler_cg CLI11::CLI11)
