# velocity_mlp: the paper's deformer — parameters, presets, sampling and the Deformation around the numerical core
# in twosquared::velocity (network, losses, training on LibTorch).
find_package(Torch REQUIRED)  # the core's headers include LibTorch's
twosq_use_library(velocity)
twosq_use_library(arap)  # init: arap_interpolation
twosq_add_plugin(velocity_mlp SOURCES velocity_mlp.cpp LINK twosquared::velocity twosquared::arap ${CMAKE_DL_LIBS})

if(TWOSQ_BUILD_TESTS)
  add_executable(velocity_mlp_test tests/velocity_mlp_test.cpp)
  # twosquared::velocity: the tests write field.pt files of their own (old layouts, tampered shapes).
  target_link_libraries(velocity_mlp_test PRIVATE twosquared::testing twosquared::velocity GTest::gtest_main)
  add_dependencies(velocity_mlp_test velocity_mlp)
  include(GoogleTest)
  gtest_discover_tests(velocity_mlp_test DISCOVERY_TIMEOUT 120 TEST_PREFIX "velocity_mlp.")
endif()
