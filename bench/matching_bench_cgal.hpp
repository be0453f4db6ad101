// Geodesic distances for twosq_bench_matching, behind a plain interface so that only matching_bench_cgal.cpp
// includes CGAL (it is slow to compile).
#pragma once
#include <vector>

#include "twosq/types.hpp"

namespace twosq::bench {

struct HeatGeodesicRows {
  std::vector<int> sources;  ///< the source vertices, one row each
  std::vector<float> rows;   ///< sources.size() × n, row-major: rows[s·n + v] = distance(sources[s], v)
  Index num_vertices = 0;
  double precompute_seconds = 0;  ///< one instance: Surface_mesh, intrinsic Delaunay flips, both factorisations
  double solve_seconds = 0;       ///< wall time of every per-source solve (all threads)
  double seconds = 0;             ///< total wall time, precomputation included
  float distance(std::size_t source_row, Index v) const {
    return rows[source_row * std::size_t(num_vertices) + std::size_t(v)];
  }
};

/// CGAL::Heat_method_3 (Crane et al. 2013) on a Surface_mesh built from `mesh`: one precomputation per thread,
/// then one heat solve per source (the sources split over `threads` threads, each with its own copy of the
/// mesh and of the solver). `intrinsic_delaunay` selects CGAL::Heat_method_3::Intrinsic_Delaunay (Fisher et
/// al.: more accurate on poorly shaped triangles), else Direct. Throws Error when the mesh is not an oriented
/// 2-manifold (Surface_mesh refuses a face).
HeatGeodesicRows heat_geodesic_rows(const Mesh& mesh, const std::vector<int>& sources, int threads,
                                    bool intrinsic_delaunay = true);

/// Exact geodesic distances (CGAL::Surface_mesh_shortest_path, Xin & Wang's algorithm) from `source` to
/// every vertex.
std::vector<double> exact_geodesic_distances(const Mesh& mesh, int source);

}  // namespace twosq::bench
