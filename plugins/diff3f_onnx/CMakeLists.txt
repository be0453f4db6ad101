# diff3f_onnx: Diff3F-style descriptor — multi-view Embree renders through a pretrained 2D network on ONNX Runtime
# (twosquared::onnx, described by a model card), unprojected to the vertices (ball queries by twosquared::spatial).
if(NOT TARGET twosquared::onnx)  # TWOSQ_WITH_ONNX=OFF
  return()
endif()
find_package(OpenMP REQUIRED)
twosq_add_plugin(diff3f_onnx SOURCES diff3f_onnx.cpp
                 LINK twosquared::onnx twosquared::render twosquared::spatial OpenMP::OpenMP_CXX)

if(TWOSQ_BUILD_TESTS)
  add_executable(diff3f_onnx_test tests/diff3f_onnx_test.cpp)
  target_link_libraries(diff3f_onnx_test PRIVATE twosquared::testing twosquared::meshio twosquared::render
                        GTest::gtest_main)
  target_compile_definitions(diff3f_onnx_test PRIVATE TWOSQ_TEST_ONNX_MODELS="${TWOSQ_TEST_ONNX_MODELS}")
  add_dependencies(diff3f_onnx_test diff3f_onnx twosq_test_onnx_models)
  include(GoogleTest)
  gtest_discover_tests(diff3f_onnx_test TEST_PREFIX "diff3f_onnx." DISCOVERY_TIMEOUT 60)
endif()
