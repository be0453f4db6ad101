# metrics: metric stages (vertex_error, chamfer, hausdorff, area_deviation, correspondence_error) against ground truth
# read with twosquared::meshio; nearest points from twosquared::spatial; geodesics from CGAL's heat method
# (twosquared::geodesics).
twosq_use_library(geodesics)
twosq_add_plugin(metrics SOURCES metrics.cpp LINK twosquared::meshio twosquared::spatial twosquared::geodesics)
