# The fuzz targets' entry points (fuzz/) as ordinary tests, built with the normal compiler: every
# file of tests/regression/<name>/ (inputs that once crashed, hung or blew memory) and of
# fuzz/corpus/<name>/ (the seeds) must pass target <name>'s properties. No clang needed.
include("${CMAKE_SOURCE_DIR}/fuzz/FuzzTargets.cmake")
foreach(name IN LISTS NBFLIP_FUZZ_TARGETS)
  add_executable(test_regression_${name} RegressionTest.cpp)
  nbflip_fuzz_entry_point(test_regression_${name} ${name})
  target_link_libraries(test_regression_${name} PRIVATE GTest::gtest_main)
  target_compile_definitions(test_regression_${name} PRIVATE
    NBFLIP_FUZZ_TARGET="${name}" NBFLIP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  gtest_discover_tests(test_regression_${name} TEST_PREFIX "regression.${name}."
                       DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 120)
endforeach()
