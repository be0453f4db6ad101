# image_to_3d: the generators that start from a picture — silhouette_inflation (no weights) and onnx_image_to_3d (a
# Hunyuan3D-2-shaped model on ONNX Runtime). Both share the image input (twosquared::image), the iso-surface (VTK's
# FlyingEdges3D), the cleanup (VTK's connectivity filter) and the decimation (OpenMesh's quadric decimater).
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonDataModel FiltersCore)
find_package(OpenMesh REQUIRED)
find_package(yaml-cpp REQUIRED)
set(_image3d_core meshing.cpp hunyuan.cpp image_input.cpp)
set(_image3d_libs twosquared::image twosquared::onnx VTK::CommonCore VTK::CommonDataModel VTK::FiltersCore
    OpenMeshCore OpenMeshTools yaml-cpp)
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
