# fit: the drag coefficient c of the percolation model from a fields file (issue 5, docs/fit.md).
# Library tumbler_fit (fields reader, Ceres fit, bootstrap, outputs) and the executable tumbler-fit.
find_package(Ceres 2.0 REQUIRED)

add_library(tumbler_fit STATIC src/h5file.cpp src/fields.cpp src/drag_fit.cpp src/output.cpp)
target_include_directories(tumbler_fit PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src ${HDF5_INCLUDE_DIRS})
target_link_libraries(tumbler_fit PUBLIC Ceres::ceres ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json)
target_compile_definitions(tumbler_fit PUBLIC ${HDF5_C_DEFINITIONS} TUMBLER_VERSION="${PROJECT_VERSION}")

add_executable(tumbler-fit src/main.cpp)
target_link_libraries(tumbler-fit PRIVATE tumbler_fit CLI11::CLI11)
