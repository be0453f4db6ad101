# spectral_descriptors: the `wks` (wave kernel signature) and `hks` (heat kernel signature) descriptors, from
# the Laplace–Beltrami eigenbasis of twosquared::spectral (cached per mesh, so a functional-map matcher on the
# same mesh and options reuses the solve).
twosq_add_plugin(spectral_descriptors SOURCES spectral_descriptors.cpp LINK twosquared::spectral)

if(TWOSQ_BUILD_TESTS)
  add_executable(spectral_descriptors_test tests/spectral_descriptors_test.cpp)
  target_link_libraries(spectral_descriptors_test PRIVATE twosquared::testing twosquared::spectral twosquared::meshio
                        GTest::gtest_main)
  target_compile_definitions(spectral_descriptors_test PRIVATE
    TWOSQ_EXAMPLE_DATA="${PROJECT_SOURCE_DIR}/examples/data")
  add_dependencies(spectral_descriptors_test spectral_descriptors)
  include(GoogleTest)
  gtest_discover_tests(spectral_descriptors_test TEST_PREFIX "spectral_descriptors." DISCOVERY_TIMEOUT 60)
endif()
