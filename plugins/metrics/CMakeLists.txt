# metrics: metric stages (vertex_error, chamfer, hausdorff, area_deviation, correspondence_error) against ground truth
# read with twosquared::meshio; nearest points from twosquared::spatial; geodesics from CGAL's heat method
# (twosq_geodesics, its own library: CGAL is slow to compile).
include(${CMAKE_CURRENT_SOURCE_DIR}/geodesics.cmake)
twosq_add_plugin(metrics SOURCES metrics.cpp LINK twosquared::meshio twosquared::spatial twosq_geodesics)
