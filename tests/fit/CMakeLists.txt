# fit tests (issue 5). Unit: the fit on synthetic fields with a known c. Integration: the
# tumbler-fit executable (exit codes, fit.json, residuals.h5) and the report script on a
# synthetic fields file.
add_library(tumbler_fit_synthetic STATIC synthetic_fields.cpp)
target_link_libraries(tumbler_fit_synthetic PUBLIC tumbler_fit)

tumbler_add_test(test_fit SOURCES test_fit.cpp LIBS tumbler_fit_synthetic)
tumbler_add_test(test_fit_cli SOURCES test_fit_cli.cpp LIBS tumbler_fit_synthetic LABELS integration)
add_dependencies(test_fit_cli tumbler-fit)
