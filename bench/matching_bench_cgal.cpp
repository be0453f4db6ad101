// CGAL 5.5 geodesics (header-only): Heat_method_3 for every evaluated distance, Surface_mesh_shortest_path
// (exact) for the sanity check.
#include "matching_bench_cgal.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Heat_method_3/Surface_mesh_geodesic_distances_3.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_shortest_path.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <thread>

#include "twosq/error.hpp"

namespace twosq::bench {

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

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

using HeatKernel = CGAL::Simple_cartesian<double>;
using HeatMesh = CGAL::Surface_mesh<HeatKernel::Point_3>;
using HeatVertex = HeatMesh::Vertex_index;

// One thread's share: its own mesh and solver, rows [begin, end) of `out`.
template <class Mode>
void solve_range(const Mesh& in, const std::vector<int>& sources, std::size_t begin, std::size_t end,
                 HeatGeodesicRows& out, double* precompute_seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  HeatMesh mesh = surface_mesh<HeatKernel>(in);
  auto distance = mesh.add_property_map<HeatVertex, double>("v:twosq_distance", 0.0).first;
  CGAL::Heat_method_3::Surface_mesh_geodesic_distances_3<HeatMesh, Mode> heat(mesh);
  *precompute_seconds = since(t0);
  const std::size_t n = std::size_t(in.num_vertices());
  for (std::size_t s = begin; s < end; ++s) {
    heat.clear_sources();
    heat.add_source(HeatVertex(HeatMesh::size_type(sources[s])));
    heat.estimate_geodesic_distances(distance);
    float* row = out.rows.data() + s * n;
    for (std::size_t v = 0; v < n; ++v) row[v] = float(distance[HeatVertex(HeatMesh::size_type(v))]);
  }
}

}  // namespace

HeatGeodesicRows heat_geodesic_rows(const Mesh& mesh, const std::vector<int>& sources, int threads,
                                    bool intrinsic_delaunay) {
  const auto t0 = std::chrono::steady_clock::now();
  HeatGeodesicRows out;
  out.sources = sources;
  out.num_vertices = mesh.num_vertices();
  out.rows.assign(sources.size() * std::size_t(mesh.num_vertices()), 0.0f);
  for (int s : sources)
    if (s < 0 || s >= mesh.num_vertices())
      throw Error("geodesics: source " + std::to_string(s) + " outside " + mesh.name + "'s " +
                  std::to_string(mesh.num_vertices()) + " vertices");
  // One thread per share of the sources, never more threads than sources.
  const std::size_t t = std::max<std::size_t>(1, std::min(std::size_t(std::max(1, threads)), sources.size()));
  std::vector<double> precompute(t, 0.0);
  std::vector<std::exception_ptr> errors(t);
  std::vector<std::thread> pool;
  for (std::size_t k = 0; k < t; ++k) {
    const std::size_t begin = sources.size() * k / t, end = sources.size() * (k + 1) / t;
    pool.emplace_back([&, k, begin, end] {
      try {
        if (intrinsic_delaunay)
          solve_range<CGAL::Heat_method_3::Intrinsic_Delaunay>(mesh, sources, begin, end, out, &precompute[k]);
        else
          solve_range<CGAL::Heat_method_3::Direct>(mesh, sources, begin, end, out, &precompute[k]);
      } catch (...) {
        errors[k] = std::current_exception();
      }
    });
  }
  for (auto& thread : pool) thread.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  out.seconds = since(t0);
  out.precompute_seconds = *std::max_element(precompute.begin(), precompute.end());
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
