# image_to_3d: the generators that start from a picture — silhouette_inflation (no weights) and onnx_image_to_3d (a
# Hunyuan3D-2-shaped model on ONNX Runtime). Both share the image input (image_input.cpp: twosquared::image and a
# foreground network through twosquared::onnx) and the meshing of twosquared::image3d.
if(NOT TARGET twosquared::onnx)  # TWOSQ_WITH_ONNX=OFF
  return()
endif()
twosq_use_library(image3d)
set(_image3d_core image_input.cpp)
set(_image3d_libs twosquared::image twosquared::onnx twosquared::image3d)
twosq_add_plugin(image_to_3d SOURCES plugin.cpp silhouette_inflation.cpp onnx_image_to_3d.cpp ${_image3d_core}
                 LINK ${_image3d_libs})

if(TWOSQ_BUILD_TESTS)
  add_executable(image_to_3d_test tests/image_to_3d_test.cpp ${_image3d_core})
  target_include_directories(image_to_3d_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(image_to_3d_test PRIVATE twosquared::testing twosquared::meshio ${_image3d_libs}
                        GTest::gtest_main)
  target_compile_definitions(image_to_3d_test PRIVATE TWOSQ_TEST_ONNX_MODELS="${TWOSQ_TEST_ONNX_MODELS}"
                             TWOSQ_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(image_to_3d_test image_to_3d twosq_test_onnx_models)
  include(GoogleTest)
  gtest_discover_tests(image_to_3d_test TEST_PREFIX "image_to_3d." DISCOVERY_TIMEOUT 60)
endif()
