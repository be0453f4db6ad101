// CGAL 5.5 (header-only): Heat_method_3.
#include "twosq/geodesics/geodesics.hpp"

#include <CGAL/Heat_method_3/Surface_mesh_geodesic_distances_3.h>
#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <chrono>
#include <exception>
#include <string>
#include <thread>

#include "twosq/error.hpp"

namespace twosq::geodesics {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using HeatMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using HeatVertex = HeatMesh::Vertex_index;

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

HeatMesh surface_mesh(const Mesh& in) {
  HeatMesh mesh;
  std::vector<HeatVertex> v;
  v.reserve(std::size_t(in.num_vertices()));
  for (Index i = 0; i < in.num_vertices(); ++i)
    v.push_back(mesh.add_vertex(Kernel::Point_3(in.vertices(i, 0), in.vertices(i, 1), in.vertices(i, 2))));
  for (Index f = 0; f < in.num_triangles(); ++f)
    if (mesh.add_face(v[std::size_t(in.triangles(f, 0))], v[std::size_t(in.triangles(f, 1))],
                      v[std::size_t(in.triangles(f, 2))]) == HeatMesh::null_face())
      throw InputError("geodesics: " + in.name + ": CGAL::Surface_mesh refuses triangle " + std::to_string(f) +
                       " (not an oriented 2-manifold)");
  return mesh;
}

// One thread's share of the sources: its own mesh and solver.
template <class Mode>
void solve_range(const Mesh& in, const std::vector<int>& sources, std::size_t begin, std::size_t end,
                 const SourceVisitor& visit, double* precompute_seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  HeatMesh mesh = surface_mesh(in);
  auto distance = mesh.add_property_map<HeatVertex, double>("v:twosq_distance", 0.0).first;
  CGAL::Heat_method_3::Surface_mesh_geodesic_distances_3<HeatMesh, Mode> heat(mesh);
  *precompute_seconds = since(t0);
  std::vector<double> row(std::size_t(in.num_vertices()));
  for (std::size_t s = begin; s < end; ++s) {
    heat.clear_sources();
    heat.add_source(HeatVertex(HeatMesh::size_type(sources[s])));
    heat.estimate_geodesic_distances(distance);
    for (std::size_t v = 0; v < row.size(); ++v) row[v] = distance[HeatVertex(HeatMesh::size_type(v))];
    visit(s, row);
  }
}

}  // namespace

HeatTimes heat_geodesics(const Mesh& mesh, const std::vector<int>& sources, int threads, const SourceVisitor& visit,
                         bool intrinsic_delaunay) {
  const auto t0 = std::chrono::steady_clock::now();
  for (int s : sources)
    if (s < 0 || s >= mesh.num_vertices())
      throw InputError("geodesics: source " + std::to_string(s) + " outside " + mesh.name + "'s " +
                       std::to_string(mesh.num_vertices()) + " vertices");
  HeatTimes times;
  if (sources.empty()) return times;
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
          solve_range<CGAL::Heat_method_3::Intrinsic_Delaunay>(mesh, sources, begin, end, visit, &precompute[k]);
        else
          solve_range<CGAL::Heat_method_3::Direct>(mesh, sources, begin, end, visit, &precompute[k]);
      } catch (...) {
        errors[k] = std::current_exception();
      }
    });
  }
  for (auto& thread : pool) thread.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  times.seconds = since(t0);
  times.precompute_seconds = *std::max_element(precompute.begin(), precompute.end());
  return times;
}

}  // namespace twosq::geodesics
