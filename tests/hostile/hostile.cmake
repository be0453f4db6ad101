# The hostile-input tests, one executable per class of attack (tests/hostile/*_test.cpp), each case through the
# real `twosq` or the SDK with the exact message it must give. ctest names are prefixed "hostile.".
# Included from tests/CMakeLists.txt after core_tests.cmake (it uses the broken plugin fixtures).
set(_hostile_plugins_sizes velocity_mlp ceres_arap functional_map spectral_descriptors)
set(_hostile_plugins_messages functional_map pcl_descriptors)
foreach(class plugins run config files sizes messages view)
  twosq_have_plugins(_have ${_hostile_plugins_${class}})
  if(NOT _have)
    continue()
  endif()
  add_executable(hostile_${class}_test ${CMAKE_CURRENT_SOURCE_DIR}/hostile/${class}_test.cpp)
  target_link_libraries(hostile_${class}_test PRIVATE twosquared::testing twosquared::meshio twosquared::image
                        GTest::gtest_main)
  target_compile_definitions(hostile_${class}_test PRIVATE TWOSQ_EXE="$<TARGET_FILE:twosq>"
    TWOSQ_PLUGIN_DIR="${PROJECT_BINARY_DIR}/${TWOSQ_PLUGIN_SUBDIR}" ${TWOSQ_BAD_PLUGIN_DEFINITIONS})
  add_dependencies(hostile_${class}_test twosq ${TWOSQ_BAD_PLUGIN_TARGETS} ${TWOSQ_BUILTIN_PLUGIN_TARGETS}
                   ${_hostile_plugins_${class}})
  gtest_discover_tests(hostile_${class}_test TEST_PREFIX hostile.)
endforeach()
