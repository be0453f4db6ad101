# nearest_neighbour: nearest neighbours in feature space and the closed-loop check (twosquared::spatial).
twosq_add_plugin(nearest_neighbour SOURCES nearest_neighbour.cpp LINK twosquared::spatial)

if(TWOSQ_BUILD_TESTS)
  add_executable(nearest_neighbour_test tests/nearest_neighbour_test.cpp)
  target_link_libraries(nearest_neighbour_test PRIVATE twosquared::testing GTest::gtest_main)
  add_dependencies(nearest_neighbour_test nearest_neighbour)
  include(GoogleTest)
  gtest_discover_tests(nearest_neighbour_test)
endif()
