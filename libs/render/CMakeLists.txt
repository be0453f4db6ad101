# twosquared::render — Embree renders of a mesh from many cameras (hit triangle, barycentrics, depth, normals,
# shading): multi-view descriptors, example images, previews.
find_package(embree 3.13 REQUIRED)
find_package(OpenMP REQUIRED)
twosq_library(render EXPORTED SOURCES src/render.cpp PRIVATE embree OpenMP::OpenMP_CXX)
