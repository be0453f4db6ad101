# pcl_descriptors: the `fpfh` and `shot` descriptors (PCL 1.13). PCL is included by pcl_compute.cpp only;
# pcl_descriptors.cpp (params, undefined-row handling, registration) compiles without it.
find_package(PCL 1.13 REQUIRED COMPONENTS common kdtree search features)
twosq_use_library(simplify)  # dense meshes: described on a simplified copy
find_package(OpenMP REQUIRED)  # FPFHEstimationOMP / SHOTEstimationOMP parallelise with `#pragma omp`
# pcl_features and pcl_2d carry ~35 VTK targets (incl. Qt) that libpcl_features.so does not need: strip them.
foreach(t pcl_features pcl_2d)
  if(TARGET ${t})
    get_target_property(_ll ${t} INTERFACE_LINK_LIBRARIES)
    if(_ll)
      list(FILTER _ll EXCLUDE REGEX "^VTK::")
      set_target_properties(${t} PROPERTIES INTERFACE_LINK_LIBRARIES "${_ll}")
    endif()
  endif()
endforeach()

# The target name starts with pcl_ like PCL's imported targets (pcl_common, pcl_features, ...); it is safe only
# because PCL has no `descriptors` component.
twosq_add_plugin(pcl_descriptors SOURCES pcl_descriptors.cpp pcl_compute.cpp
  LINK pcl_features pcl_search pcl_kdtree pcl_common twosquared::simplify OpenMP::OpenMP_CXX)

if(TWOSQ_BUILD_TESTS)
  add_executable(pcl_descriptors_test tests/pcl_descriptors_test.cpp)
  target_link_libraries(pcl_descriptors_test PRIVATE twosquared::testing twosquared::meshio twosquared::simplify
                        GTest::gtest_main)
  target_compile_definitions(pcl_descriptors_test PRIVATE
    TWOSQ_EXAMPLE_DATA="${PROJECT_SOURCE_DIR}/examples/data")
  add_dependencies(pcl_descriptors_test pcl_descriptors)
  include(GoogleTest)
  gtest_discover_tests(pcl_descriptors_test TEST_PREFIX "pcl_descriptors.")
endif()
