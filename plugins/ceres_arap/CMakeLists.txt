# ceres_arap: ARAP deformer (local/global with a prefactored CHOLMOD LDLᵀ, optional robust Ceres refinement).
find_package(Ceres 2.1 REQUIRED)  # Ceres::ceres
find_package(OpenMP REQUIRED)
twosq_use_library(arap)  # the solver and the interpolation
twosq_add_plugin(ceres_arap SOURCES ceres_arap.cpp ceres_refinement.cpp
                 LINK twosquared::arap Ceres::ceres twosquared::spatial OpenMP::OpenMP_CXX)

if(TWOSQ_BUILD_TESTS)
  add_executable(ceres_arap_test tests/ceres_arap_test.cpp)
  target_link_libraries(ceres_arap_test PRIVATE twosquared::testing GTest::gtest_main)
  add_dependencies(ceres_arap_test ceres_arap)
  include(GoogleTest)
  gtest_discover_tests(ceres_arap_test DISCOVERY_TIMEOUT 60)
endif()
