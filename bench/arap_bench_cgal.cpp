// CGAL 5.5 Surface_mesh_deformation (header-only, Eigen SparseLU, polar closest rotations), as the baseline.
#include "arap_bench_cgal.hpp"

#include <CGAL/Simple_cartesian.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/Surface_mesh_deformation.h>

#include <chrono>

namespace twosq::bench {

namespace {

using Kernel = CGAL::Simple_cartesian<double>;
using SurfaceMesh = CGAL::Surface_mesh<Kernel::Point_3>;
using Vertex = SurfaceMesh::Vertex_index;

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

template <CGAL::Deformation_algorithm_tag Tag>
CgalArapRun run(const Mesh& source, const Mesh& target, const std::vector<int>& handles, int frames, int iterations,
                double tolerance) {
  CgalArapRun out;
  out.variant = Tag == CGAL::SRE_ARAP ? "SRE_ARAP" : "ORIGINAL_ARAP";
  auto t0 = std::chrono::steady_clock::now();
  SurfaceMesh mesh;
  std::vector<Vertex> v;
  v.reserve(std::size_t(source.num_vertices()));
  for (Index i = 0; i < source.num_vertices(); ++i)
    v.push_back(mesh.add_vertex(Kernel::Point_3(source.vertices(i, 0), source.vertices(i, 1), source.vertices(i, 2))));
  for (Index f = 0; f < source.num_triangles(); ++f)
    if (mesh.add_face(v[std::size_t(source.triangles(f, 0))], v[std::size_t(source.triangles(f, 1))],
                      v[std::size_t(source.triangles(f, 2))]) == SurfaceMesh::null_face())
      return out;  // not an oriented 2-manifold: Surface_mesh refuses it
  out.setup_seconds = since(t0);

  t0 = std::chrono::steady_clock::now();
  CGAL::Surface_mesh_deformation<SurfaceMesh, CGAL::Default, CGAL::Default, Tag> deformation(mesh);
  deformation.insert_roi_vertices(mesh.vertices().begin(), mesh.vertices().end());
  for (int h : handles) deformation.insert_control_vertex(v[std::size_t(h)]);
  out.ok = deformation.preprocess();
  if (!out.ok) return out;
  for (int k = 1; k <= frames; ++k) {
    const double t = double(k) / double(frames);
    for (int h : handles) {
      const Eigen::RowVector3d y = (1 - t) * source.vertices.row(h) + t * target.vertices.row(h);
      deformation.set_target_position(v[std::size_t(h)], Kernel::Point_3(y[0], y[1], y[2]));
    }
    deformation.deform(unsigned(iterations), tolerance);
  }
  out.seconds = since(t0);
  out.last.resize(source.num_vertices(), 3);
  for (Index i = 0; i < source.num_vertices(); ++i) {
    const auto& p = mesh.point(v[std::size_t(i)]);
    out.last.row(i) << p.x(), p.y(), p.z();
  }
  return out;
}

}  // namespace

CgalArapRun run_cgal_arap(const Mesh& source, const Mesh& target, const std::vector<int>& handles, int frames,
                          int iterations, double tolerance, bool sre) {
  return sre ? run<CGAL::SRE_ARAP>(source, target, handles, frames, iterations, tolerance)
             : run<CGAL::ORIGINAL_ARAP>(source, target, handles, frames, iterations, tolerance);
}

}  // namespace twosq::bench
