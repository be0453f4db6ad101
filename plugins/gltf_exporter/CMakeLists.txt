# gltf: the sequence as one binary glTF with a morph target per frame and an animation over the weights (tinygltf).
find_package(TinyGLTF REQUIRED)
twosq_add_plugin(gltf_exporter SOURCES gltf_exporter.cpp LINK twosquared::image TinyGLTF::TinyGLTF)

if(TWOSQ_BUILD_TESTS)
  add_executable(gltf_exporter_test tests/gltf_exporter_test.cpp)
  target_link_libraries(gltf_exporter_test PRIVATE twosquared::testing TinyGLTF::TinyGLTF GTest::gtest_main)
  # The Khronos glTF validator (npm gltf-validator, installed by scripts/install-deps) checks the files.
  set(_validator_modules ${PROJECT_SOURCE_DIR}/third_party/node/node_modules)
  target_compile_definitions(gltf_exporter_test PRIVATE
    TWOSQ_GLTF_VALIDATE="${PROJECT_SOURCE_DIR}/tests/gltf/validate.cjs"
    TWOSQ_NODE_MODULES="${_validator_modules}")
  add_dependencies(gltf_exporter_test gltf_exporter)
  include(GoogleTest)
  gtest_discover_tests(gltf_exporter_test)
endif()
