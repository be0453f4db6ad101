# ceres_arap: ARAP deformer (local/global with a prefactored CHOLMOD LDLᵀ, optional robust Ceres refinement).
find_package(Ceres 2.1 REQUIRED)  # Ceres::ceres
find_library(CHOLMOD_LIB cholmod REQUIRED)  # Eigen::CholmodSimplicialLDLT (SuiteSparse, also behind Ceres)
find_path(CHOLMOD_INC cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_package(OpenMP REQUIRED)     # the local step
twosq_add_plugin(ceres_arap SOURCES ceres_arap.cpp arap_system.cpp ceres_refinement.cpp
                 LINK Ceres::ceres ${CHOLMOD_LIB} twosquared::spatial OpenMP::OpenMP_CXX)
target_include_directories(ceres_arap PRIVATE ${CHOLMOD_INC})

if(TWOSQ_BUILD_TESTS)
  add_executable(ceres_arap_test tests/ceres_arap_test.cpp)
  target_link_libraries(ceres_arap_test PRIVATE twosquared::testing GTest::gtest_main)
  add_dependencies(ceres_arap_test ceres_arap)
  include(GoogleTest)
  gtest_discover_tests(ceres_arap_test DISCOVERY_TIMEOUT 60)
endif()
