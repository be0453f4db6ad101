#include "twosq/velocity/training_data.hpp"

#include <random>
#include <vector>

#include "twosq/geometry.hpp"

namespace twosq::velocity {

namespace {

Mesh in_frame(const Mesh& mesh, const TrainingFrame& frame) {
  Mesh out;
  out.vertices = (mesh.vertices.rowwise() - frame.centre) * frame.scale;
  out.triangles = mesh.triangles;
  return out;
}

/// Area-weighted surface samples with their face normals, then the vertices with vertex normals.
void sample_surface(const Mesh& mesh, int count, std::mt19937_64& rng, RowPoints& points, RowPoints& normals) {
  const Index nf = mesh.num_triangles(), nv = mesh.num_vertices();
  std::vector<double> area(static_cast<std::size_t>(nf));
  Points face_normal(nf, 3);
  for (Index f = 0; f < nf; ++f) {
    const Eigen::RowVector3d a = mesh.vertices.row(mesh.triangles(f, 0)), b = mesh.vertices.row(mesh.triangles(f, 1)),
                             c = mesh.vertices.row(mesh.triangles(f, 2));
    const Eigen::RowVector3d n = (b - a).cross(c - a);
    area[std::size_t(f)] = 0.5 * n.norm();
    face_normal.row(f) = n.norm() > 0 ? Eigen::RowVector3d(n / n.norm()) : Eigen::RowVector3d::Zero();
  }
  std::discrete_distribution<Index> pick(area.begin(), area.end());
  std::uniform_real_distribution<double> u(0, 1);
  const Points vn = vertex_normals(mesh);
  points.resize(count + nv, 3);
  normals.resize(count + nv, 3);
  for (int s = 0; s < count; ++s) {
    const Index f = pick(rng);
    double r1 = u(rng), r2 = u(rng);
    if (r1 + r2 > 1) r1 = 1 - r1, r2 = 1 - r2;
    const Eigen::RowVector3d p = mesh.vertices.row(mesh.triangles(f, 0)) * (1 - r1 - r2) +
                                 mesh.vertices.row(mesh.triangles(f, 1)) * r1 +
                                 mesh.vertices.row(mesh.triangles(f, 2)) * r2;
    points.row(s) = p.cast<float>();
    normals.row(s) = face_normal.row(f).cast<float>();
  }
  for (Index v = 0; v < nv; ++v) {
    points.row(count + v) = mesh.vertices.row(v).cast<float>();
    normals.row(count + v) = vn.row(v).cast<float>();
  }
}

}  // namespace

TrainingFrame training_frame(const Mesh& source, const Mesh& target) {
  Points both(source.num_vertices() + target.num_vertices(), 3);
  both << source.vertices, target.vertices;
  const Eigen::RowVector3d lo = both.colwise().minCoeff(), hi = both.colwise().maxCoeff();
  TrainingFrame frame;
  frame.centre = 0.5 * (lo + hi);
  frame.scale = 1.0 / std::max(1e-300, (hi - lo).maxCoeff());
  return frame;
}

TrainingData training_data(const Mesh& source, const Mesh& target, const Correspondences& correspondences,
                           const TrainingFrame& frame, int samples, std::uint64_t seed) {
  TrainingData data;
  std::mt19937_64 rng(seed);
  const Mesh s = in_frame(source, frame), t = in_frame(target, frame);
  sample_surface(s, samples, rng, data.source_points, data.source_normals);
  sample_surface(t, samples, rng, data.target_points, data.target_normals);
  const Index m = correspondences.size();
  const Points ns = vertex_normals(s), nt = vertex_normals(t);
  data.matched_source.resize(m, 3);
  data.matched_target.resize(m, 3);
  data.matched_source_normals.resize(m, 3);
  data.matched_target_normals.resize(m, 3);
  data.confidence = correspondences.confidence;
  for (Index i = 0; i < m; ++i) {
    const int a = correspondences.source[i], b = correspondences.target[i];
    data.matched_source.row(i) = s.vertices.row(a).cast<float>();
    data.matched_target.row(i) = t.vertices.row(b).cast<float>();
    data.matched_source_normals.row(i) = ns.row(a).cast<float>();
    data.matched_target_normals.row(i) = nt.row(b).cast<float>();
  }
  return data;
}

}  // namespace twosq::velocity
