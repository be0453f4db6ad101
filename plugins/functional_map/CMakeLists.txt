# functional_map: functional-map matcher (bases from twosquared::spectral, closed-loop check from
# twosquared::spatial, FLANN for the optional approximate search, OpenMP for the exact blocked search).
find_package(flann REQUIRED)
find_package(OpenMP REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)  # every flann::Index use needs it
twosq_add_plugin(functional_map SOURCES functional_map.cpp fmap_solvers.cpp
                 LINK twosq_spectral twosq_spatial flann::flann_cpp PkgConfig::LZ4 OpenMP::OpenMP_CXX)

if(TWOSQ_BUILD_TESTS)
  add_executable(functional_map_test tests/functional_map_test.cpp fmap_solvers.cpp)
  target_include_directories(functional_map_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(functional_map_test PRIVATE twosq_testing twosq_spectral twosq_meshio flann::flann_cpp
                        PkgConfig::LZ4 OpenMP::OpenMP_CXX GTest::gtest_main)
  target_compile_definitions(functional_map_test PRIVATE TWOSQ_EXAMPLE_DATA="${PROJECT_SOURCE_DIR}/examples/data")
  add_dependencies(functional_map_test functional_map)
  include(GoogleTest)
  gtest_discover_tests(functional_map_test DISCOVERY_TIMEOUT 60)
endif()
