#include "twosq/geometry.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "twosq/error.hpp"
#include "twosq/format.hpp"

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

namespace twosq {

double unit_length(const Mesh& mesh, LengthUnit unit, std::string_view who) {
  double length = 0;
  switch (unit) {
    case LengthUnit::mean_edge_length:
      length = mean_edge_length(mesh);
      break;
    case LengthUnit::bbox_diagonal:
      length = bounding_box_diagonal(mesh.vertices);
      break;
    case LengthUnit::sqrt_area:
      length = std::sqrt(surface_area(mesh));
      break;
  }
  if (!(length > 0) || !std::isfinite(length))
    throw InputError(std::string(who) + ": cannot scale lengths by the mesh: its " + unit_noun(unit) + " is " +
                     format_number(length, 6));
  return length;
}

std::string unit_noun(LengthUnit unit) {
  switch (unit) {
    case LengthUnit::mean_edge_length:
      return "mean edge length";
    case LengthUnit::bbox_diagonal:
      return "bounding-box diagonal";
    case LengthUnit::sqrt_area:
      return "square root of the surface area";
  }
  return to_string(unit);
}

std::string length_text(double value, LengthUnit unit) {
  if (unit == LengthUnit::sqrt_area) return format_number(value, 6) + " × √area";
  return format_number(value, 6) + " " + unit_noun(unit) + (value == 1.0 ? "" : "s");
}

void ScaleGuard::check(const Mesh& source, const Mesh& target, std::string_view who) const {
  const double ds = bounding_box_diagonal(source.vertices), dt = bounding_box_diagonal(target.vertices);
  const double ratio = std::max(ds, dt) / std::min(ds, dt);
  if (!(ratio <= max_scale_ratio))
    throw InputError(std::string(who) + ": source and target differ in scale (bounding-box diagonals " +
                     format_number(ds, 4) + " and " + format_number(dt, 4) + ", ratio " + format_number(ratio, 3) +
                     " > max_scale_ratio " + format_number(max_scale_ratio, 3) +
                     "); normalise both meshes (mesh_file: normalise_scale) or raise max_scale_ratio");
}

}  // namespace twosq
