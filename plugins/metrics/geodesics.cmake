# Heat-method geodesics (geodesics.hpp/.cpp, CGAL's Heat_method_3) as a static PIC library: linked by the metrics
# plugin (correspondence_error) and by the matching bench. Included by every folder that needs it; defined once.
include_guard(GLOBAL)
# CGAL in this folder's scope only: its module path holds a FindOpenMesh.cmake that would shadow OpenMesh's own config
# elsewhere. A second find_package(CGAL) returns before setting that path (its targets are global), so its Eigen
# support is included by full path.
find_package(CGAL 5.5 REQUIRED)  # header-only in Debian 12 (libcgal-dev)
include(${CGAL_MODULES_DIR}/CGAL_Eigen3_support.cmake)  # the heat method's sparse solvers
add_library(twosq_geodesics STATIC ${CMAKE_CURRENT_LIST_DIR}/geodesics.cpp)
set_target_properties(twosq_geodesics PROPERTIES POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden
                                                 VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(twosq_geodesics PUBLIC ${CMAKE_CURRENT_LIST_DIR})
target_link_libraries(twosq_geodesics PUBLIC twosquared::sdk PRIVATE CGAL::CGAL CGAL::Eigen3_support)
if(TWOSQ_SANITIZE OR TWOSQ_BUILD_FUZZERS)
  # CGAL 5.5's Eigen_sparse_matrix default constructor leaves m_is_symmetric unset and its swap() reads it (the heat
  # method's build() swaps a default-constructed matrix in): UBSan's bool check reports CGAL's header, not this code.
  target_compile_options(twosq_geodesics PRIVATE -fno-sanitize=bool)
endif()
