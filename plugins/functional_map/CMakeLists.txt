# functional_map: functional-map matcher (bases from twosquared::spectral; nearest-row search and the closed-loop
# check from twosquared::spatial; dense meshes through twosquared::simplify's copies; OpenMP for the local search;
# Boost.Graph's Dijkstra for the orientation check's geodesics).
find_package(OpenMP REQUIRED)
twosq_use_library(simplify)
twosq_add_plugin(functional_map SOURCES functional_map.cpp fmap_solvers.cpp fmap_dense.cpp
                 LINK twosquared::spectral twosquared::spatial twosquared::simplify OpenMP::OpenMP_CXX Boost::headers)

if(TWOSQ_BUILD_TESTS)
  add_executable(functional_map_test tests/functional_map_test.cpp fmap_solvers.cpp fmap_dense.cpp)
  target_include_directories(functional_map_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(functional_map_test PRIVATE twosquared::testing twosquared::spectral twosquared::spatial
                        twosquared::simplify twosquared::meshio OpenMP::OpenMP_CXX Boost::headers GTest::gtest_main)
  target_compile_definitions(functional_map_test PRIVATE TWOSQ_EXAMPLE_DATA="${PROJECT_SOURCE_DIR}/examples/data")
  add_dependencies(functional_map_test functional_map)
  include(GoogleTest)
  gtest_discover_tests(functional_map_test DISCOVERY_TIMEOUT 60)
endif()
