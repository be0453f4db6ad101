# twosquared::velocity — the numerical core of the velocity_mlp deformer: the velocity MLP, forward Euler, the six
# TwoSquared losses and the training loop (velocity_field), and the training data (training_data), on LibTorch
# (Debian's libtorch-dev 1.13.1, CPU). Linked by the plugin and by bench/velocity_bench. Its headers include
# torch/torch.h: every consumer finds Torch itself (its imported targets are directory-scoped).
find_package(Torch REQUIRED)
twosq_library(velocity SOURCES src/velocity_field.cpp src/training_data.cpp PUBLIC ${TORCH_LIBRARIES} Eigen3::Eigen
              twosquared::spatial)

if(TWOSQ_BUILD_TESTS)
  include(GoogleTest)
  add_executable(velocity_field_test tests/velocity_field_test.cpp)
  target_link_libraries(velocity_field_test PRIVATE twosquared::velocity GTest::gtest_main)
  gtest_discover_tests(velocity_field_test DISCOVERY_TIMEOUT 120 TEST_PREFIX "velocity_field.")
endif()
