find_package(flann REQUIRED)
find_package(OpenMP REQUIRED)  # FLANN's multi-core search
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)  # every flann::Index use needs it
twosq_add_plugin(nearest_neighbour SOURCES nearest_neighbour.cpp
                 LINK twosq_spatial flann::flann_cpp PkgConfig::LZ4 OpenMP::OpenMP_CXX)

if(TWOSQ_BUILD_TESTS)
  add_executable(nearest_neighbour_test tests/nearest_neighbour_test.cpp)
  target_link_libraries(nearest_neighbour_test PRIVATE twosq_testing GTest::gtest_main)
  add_dependencies(nearest_neighbour_test nearest_neighbour)
  include(GoogleTest)
  gtest_discover_tests(nearest_neighbour_test)
endif()
