#include "twosq/geometry.hpp"

#include <Eigen/Geometry>

namespace twosq {

namespace {
template <class F>
void for_each_triangle(const Mesh& mesh, F&& f) {
  for (Index t = 0; t < mesh.num_triangles(); ++t) {
    const Eigen::RowVector3d a = mesh.vertices.row(mesh.triangles(t, 0));
    const Eigen::RowVector3d b = mesh.vertices.row(mesh.triangles(t, 1));
    const Eigen::RowVector3d c = mesh.vertices.row(mesh.triangles(t, 2));
    f(t, a, b, c, Eigen::RowVector3d((b - a).cross(c - a)));  // |cross| = 2 * area
  }
}
}  // namespace

double surface_area(const Mesh& mesh) {
  double area = 0;
  for_each_triangle(
      mesh, [&](Index, const auto&, const auto&, const auto&, const Eigen::RowVector3d& n) { area += 0.5 * n.norm(); });
  return area;
}

double bounding_box_diagonal(const Points& points) {
  if (points.rows() == 0) return 0;
  return (points.colwise().maxCoeff() - points.colwise().minCoeff()).norm();
}

double mean_edge_length(const Mesh& mesh) {
  if (mesh.num_triangles() == 0) return 0;
  double sum = 0;
  for_each_triangle(mesh, [&](Index, const auto& a, const auto& b, const auto& c, const auto&) {
    sum += (b - a).norm() + (c - b).norm() + (a - c).norm();
  });
  return sum / (3.0 * double(mesh.num_triangles()));
}

Points vertex_normals(const Mesh& mesh) {
  Points normals = Points::Zero(mesh.num_vertices(), 3);
  for_each_triangle(mesh, [&](Index t, const auto&, const auto&, const auto&, const Eigen::RowVector3d& n) {
    for (int j = 0; j < 3; ++j) normals.row(mesh.triangles(t, j)) += n;  // area weighting: |n| = 2A
  });
  for (Index i = 0; i < normals.rows(); ++i) {
    const double len = normals.row(i).norm();
    if (len > 0) normals.row(i) /= len;
  }
  return normals;
}

Eigen::RowVector3d area_centroid(const Mesh& mesh) {
  Eigen::RowVector3d sum = Eigen::RowVector3d::Zero();
  double area = 0;
  for_each_triangle(mesh, [&](Index, const auto& a, const auto& b, const auto& c, const Eigen::RowVector3d& n) {
    const double w = 0.5 * n.norm();
    sum += w * (a + b + c) / 3.0;
    area += w;
  });
  return area > 0 ? Eigen::RowVector3d(sum / area) : Eigen::RowVector3d(mesh.vertices.colwise().mean());
}

}  // namespace twosq
