# twosquared::geodesics — heat-method geodesic distances (CGAL's Heat_method_3): the metrics plugin's
# correspondence_error and the matching bench. CGAL is slow to compile: it stays inside this library.
# CGAL in this folder's scope only: its module path holds a FindOpenMesh.cmake that would shadow OpenMesh's own config
# elsewhere. A second find_package(CGAL) returns before setting that path (its targets are global), so its Eigen
# support is included by full path.
find_package(CGAL 5.5 REQUIRED)  # header-only in Debian 12 (libcgal-dev)
include(${CGAL_MODULES_DIR}/CGAL_Eigen3_support.cmake)  # the heat method's sparse solvers
twosq_library(geodesics SOURCES src/geodesics.cpp PRIVATE CGAL::CGAL CGAL::Eigen3_support)
if(TWOSQ_SANITIZE OR TWOSQ_BUILD_FUZZERS)
  # CGAL 5.5's Eigen_sparse_matrix default constructor leaves m_is_symmetric unset and its swap() reads it (the heat
  # method's build() swaps a default-constructed matrix in): UBSan's bool check reports CGAL's header, not this code.
  target_compile_options(twosq_geodesics PRIVATE -fno-sanitize=bool)
endif()
