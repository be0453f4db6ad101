// Small mesh measures every stage needs (scale-relative lengths, normals, area), and the rules built on
// them that several plugins share: length units and the scale-mismatch guard.
#pragma once
#include <string>
#include <string_view>

#include "twosq/enum.hpp"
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

/// The units in which parameters give lengths relative to a mesh (radii, thresholds), so one config fits
/// meshes of any scale: its mean edge length (a neighbour count independent of resolution), its bounding-box
/// diagonal, or the square root of its surface area (a fixed fraction of the shape either way).
TWOSQ_ENUM(LengthUnit, mean_edge_length, bbox_diagonal, sqrt_area);
/// The length of one `unit` on `mesh`. Throws InputError (starting with `who`) unless it is positive and
/// finite.
double unit_length(const Mesh& mesh, LengthUnit unit, std::string_view who);
/// "mean edge length", "bounding-box diagonal", "square root of the surface area".
std::string unit_noun(LengthUnit unit);
/// "3 mean edge lengths", "1 bounding-box diagonal", "0.05 × √area" (for messages and logs).
std::string length_text(double value, LengthUnit unit);

/// The scale-mismatch guard of stages that compare two meshes in their own coordinates: keyframes whose
/// bounding-box diagonals differ by more than max_scale_ratio are almost always a units mistake.
struct ScaleGuard {
  double max_scale_ratio = 2.0;
  /// Throws InputError (starting with `who`) naming both diagonals, the ratio and what to do.
  void check(const Mesh& source, const Mesh& target, std::string_view who) const;
};

}  // namespace twosq
