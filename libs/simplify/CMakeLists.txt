# twosquared::simplify — mesh simplification onto a subset of the input's vertices (OpenMesh's quadric decimater,
# halfedge collapses) and the embedding of a mesh in its simplified copy: the dense-mesh paths of the functional_map
# matcher and the PCL descriptors.
find_package(OpenMP REQUIRED)  # the embedding's closest points
twosq_library(simplify SOURCES src/simplify.cpp PRIVATE OpenMeshCore OpenMeshTools OpenMP::OpenMP_CXX)

if(TWOSQ_BUILD_TESTS)
  include(GoogleTest)
  add_executable(simplify_test tests/simplify_test.cpp)
  target_link_libraries(simplify_test PRIVATE twosquared::simplify twosquared::testing GTest::gtest_main)
  gtest_discover_tests(simplify_test TEST_PREFIX "simplify.")
endif()
