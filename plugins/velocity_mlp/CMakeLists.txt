# velocity_mlp: the paper's deformer. LibTorch (Debian's libtorch-dev 1.13.1, CPU) in two targets: the
# numerical core (twosq_velocity_core: network, losses, training; core.cmake, with its unit tests) and the
# plugin around it (parameters, presets, sampling, the Deformation).
find_package(Torch REQUIRED)
include(${CMAKE_CURRENT_SOURCE_DIR}/core.cmake)
twosq_use_library(arap)  # init: arap_interpolation
twosq_add_plugin(velocity_mlp SOURCES velocity_mlp.cpp LINK twosq_velocity_core twosquared::arap ${CMAKE_DL_LIBS})

if(TWOSQ_BUILD_TESTS)
  add_executable(velocity_mlp_test tests/velocity_mlp_test.cpp)
  target_link_libraries(velocity_mlp_test PRIVATE twosquared::testing GTest::gtest_main)
  add_dependencies(velocity_mlp_test velocity_mlp)
  include(GoogleTest)
  gtest_discover_tests(velocity_mlp_test DISCOVERY_TIMEOUT 120 TEST_PREFIX "velocity_mlp.")
endif()
