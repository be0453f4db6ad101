// From a sampled field to a clean keyframe mesh: iso-surface (VTK's FlyingEdges3D), floaters and degenerate faces
// removed (VTK's connectivity filter), decimation to a face budget (OpenMesh's quadric decimater), and vertex
// colours projected from the front image.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "twosq/image/image.hpp"
#include "twosq/types.hpp"

namespace twosq::image3d {

/// Values on a regular grid of nx × ny × nz nodes (x fastest), node (i, j, k) at origin + spacing·(i, j, k).
struct Volume {
  int nx = 0, ny = 0, nz = 0;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double spacing = 1;
  std::vector<float> values;
  std::size_t index(int i, int j, int k) const {
    return (std::size_t(k) * std::size_t(ny) + std::size_t(j)) * std::size_t(nx) + std::size_t(i);
  }
};

/// The surface {value = level} of a field that is greater than `level` inside, triangles wound outward (the
/// enclosed volume is positive). Empty when the field never crosses the level. VTK's SMP backend sets its threads.
Mesh iso_surface(const Volume& volume, double level);

struct Cleanup {
  std::int64_t floater_faces = 0;  ///< faces of the small components removed
  std::int64_t components_removed = 0;
  std::int64_t degenerate_faces = 0;  ///< faces with coincident corners removed
};
/// Merges vertices at one position (a face whose corners then repeat goes, leaving no hole), then removes every
/// connected component with fewer than min_face_fraction of the faces and the vertices no face uses. A small face
/// with distinct corners stays: removing it would open a hole. Attributes are not carried: call it before normals
/// and colours are made.
Cleanup clean(Mesh& mesh, double min_face_fraction);

/// Decimates to at most `face_budget` faces by quadric edge collapses (normal flips forbidden); no-op when the
/// mesh is within the budget. Returns the faces removed.
std::int64_t decimate(Mesh& mesh, std::int64_t face_budget);

/// Vertex colours from an image seen from the front: vertex (x, y, ·) takes the colour at image pixel
/// ((x − x0)/extent·size, (y0 − y)/extent·size) — the square [x0, x0 + extent] × [y0 − extent, y0] of the frame
/// is the image (bilinear, clamped at the border).
Points project_colours(const Points& vertices, const Image& image, double x0, double y0, double extent);

/// True when every edge is shared by exactly two triangles (closed, edge-manifold).
bool is_closed(const Mesh& mesh);

/// What is wrong with a finished keyframe, one sentence each: more triangles than `face_budget` (decimation
/// stopped where every collapse would flip a face), not closed.
std::vector<std::string> keyframe_warnings(const Mesh& mesh, std::int64_t face_budget, bool closed);

}  // namespace twosq::image3d
