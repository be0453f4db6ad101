# The numerical core of the velocity_mlp deformer (velocity_field.hpp/.cpp) and its data preparation
# (training_data.hpp/.cpp, shared with bench/velocity_bench): a static PIC library the plugin
# links, plus its unit tests. Included by this folder's CMakeLists.txt.
find_package(Torch REQUIRED)

add_library(twosq_velocity_core STATIC ${CMAKE_CURRENT_LIST_DIR}/velocity_field.cpp
            ${CMAKE_CURRENT_LIST_DIR}/training_data.cpp)
set_target_properties(twosq_velocity_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(twosq_velocity_core PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(twosq_velocity_core PUBLIC ${TORCH_LIBRARIES} Eigen3::Eigen twosquared::sdk twosquared::spatial)

if(TWOSQ_BUILD_TESTS)
  include(GoogleTest)
  add_executable(velocity_field_test ${CMAKE_CURRENT_LIST_DIR}/tests/velocity_field_test.cpp)
  target_link_libraries(velocity_field_test PRIVATE twosq_velocity_core GTest::gtest_main)
  gtest_discover_tests(velocity_field_test DISCOVERY_TIMEOUT 120 TEST_PREFIX "velocity_field.")
endif()
