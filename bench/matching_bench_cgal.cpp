// Geodesics for the bench: the heat method (twosq_geodesics, CGAL's Heat_method_3) for every evaluated distance,
// CGAL's Surface_mesh_shortest_path (exact) for the sanity check.
#include "matching_bench_cgal.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_shortest_path.h>

#include <algorithm>

#include "twosq/error.hpp"
#include "twosq/geodesics/geodesics.hpp"

namespace twosq::bench {

namespace {

template <class Kernel>
CGAL::Surface_mesh<typename Kernel::Point_3> surface_mesh(const Mesh& in) {
  using SurfaceMesh = CGAL::Surface_mesh<typename Kernel::Point_3>;
  using Vertex = typename SurfaceMesh::Vertex_index;
  SurfaceMesh mesh;
  std::vector<Vertex> v;
  v.reserve(std::size_t(in.num_vertices()));
  for (Index i = 0; i < in.num_vertices(); ++i)
    v.push_back(mesh.add_vertex(typename Kernel::Point_3(in.vertices(i, 0), in.vertices(i, 1), in.vertices(i, 2))));
  for (Index f = 0; f < in.num_triangles(); ++f)
    if (mesh.add_face(v[std::size_t(in.triangles(f, 0))], v[std::size_t(in.triangles(f, 1))],
                      v[std::size_t(in.triangles(f, 2))]) == SurfaceMesh::null_face())
      throw Error("geodesics: " + in.name + ": CGAL::Surface_mesh refuses triangle " + std::to_string(f) +
                  " (not an oriented 2-manifold)");
  return mesh;
}

}  // namespace

HeatGeodesicRows heat_geodesic_rows(const Mesh& mesh, const std::vector<int>& sources, int threads,
                                    bool intrinsic_delaunay) {
  HeatGeodesicRows out;
  out.sources = sources;
  out.num_vertices = mesh.num_vertices();
  out.rows.assign(sources.size() * std::size_t(mesh.num_vertices()), 0.0f);
  const std::size_t n = std::size_t(mesh.num_vertices());
  const geodesics::HeatTimes times = geodesics::heat_geodesics(
      mesh, sources, threads,
      [&](std::size_t s, const std::vector<double>& d) {
        std::transform(d.begin(), d.end(), out.rows.begin() + std::ptrdiff_t(s * n), [](double v) { return float(v); });
      },
      intrinsic_delaunay);
  out.seconds = times.seconds;
  out.precompute_seconds = times.precompute_seconds;
  out.solve_seconds = out.seconds - out.precompute_seconds;
  return out;
}

std::vector<double> exact_geodesic_distances(const Mesh& in, int source) {
  using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
  using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
  using Traits = CGAL::Surface_mesh_shortest_path_traits<Kernel, SurfaceMesh>;
  const SurfaceMesh mesh = surface_mesh<Kernel>(in);
  CGAL::Surface_mesh_shortest_path<Traits> paths(mesh);
  paths.add_source_point(SurfaceMesh::Vertex_index(SurfaceMesh::size_type(source)));
  paths.build_sequence_tree();
  std::vector<double> out(std::size_t(in.num_vertices()));
  for (Index v = 0; v < in.num_vertices(); ++v)
    out[std::size_t(v)] =
        paths.shortest_distance_to_source_points(SurfaceMesh::Vertex_index(SurfaceMesh::size_type(v))).first;
  return out;
}

}  // namespace twosq::bench
