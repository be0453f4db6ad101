// Heat-method geodesic distances (CGAL::Heat_method_3, intrinsic Delaunay), behind a plain interface so that only
// geodesics.cpp includes CGAL (slow to compile). Static library twosq_geodesics: the correspondence_error metric and
// the matching bench.
#pragma once
#include <functional>
#include <vector>

#include "twosq/types.hpp"

namespace twosq::geodesics {

/// Called once per source with its position in `sources` and the distances from it to every vertex; calls for
/// different sources come from different threads at once.
using SourceVisitor = std::function<void(std::size_t source, const std::vector<double>& distances)>;

struct HeatTimes {
  double precompute_seconds = 0;  ///< the slowest thread's mesh, intrinsic Delaunay flips and factorisations
  double seconds = 0;             ///< wall time in all
};

/// CGAL::Heat_method_3 (Crane et al. 2013) on a Surface_mesh built from `mesh`: one precomputation per thread, then
/// one heat solve per source (the sources split over `threads` threads, each with its own copy of the mesh and of
/// the solver). `intrinsic_delaunay` selects CGAL::Heat_method_3::Intrinsic_Delaunay (Fisher et al.: more accurate
/// on poorly shaped triangles), else Direct. Throws InputError when the mesh is not an oriented 2-manifold
/// (Surface_mesh refuses a face) or a source is not one of its vertices; an exception from `visit` is rethrown.
HeatTimes heat_geodesics(const Mesh& mesh, const std::vector<int>& sources, int threads, const SourceVisitor& visit,
                         bool intrinsic_delaunay = true);

}  // namespace twosq::geodesics
