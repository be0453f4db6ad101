// Small mesh measures every stage needs (scale-relative radii, normals, area).
#pragma once
#include "twosq/types.hpp"

namespace twosq {

/// Total surface area.
double surface_area(const Mesh& mesh);
/// Length of the axis-aligned bounding-box diagonal.
double bounding_box_diagonal(const Points& points);
/// Mean length of the mesh's edges (each triangle edge counted once per triangle).
double mean_edge_length(const Mesh& mesh);
/// Area-weighted unit vertex normals (a vertex in no non-degenerate triangle gets (0,0,0)).
Points vertex_normals(const Mesh& mesh);
/// Area-weighted centroid of the surface.
Eigen::RowVector3d area_centroid(const Mesh& mesh);

}  // namespace twosq
