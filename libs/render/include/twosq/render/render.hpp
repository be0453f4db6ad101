// Library twosquared::render — multi-view rendering of a triangle mesh with Embree: per pixel the hit triangle,
// its barycentrics, the camera-space depth, the interpolated world-space normal and a Lambert-shaded grey value
// (multi-view descriptors, example images, previews).
#pragma once
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "twosq/types.hpp"

namespace twosq::render {

/// A pinhole camera looking at `target` from `eye` with world up (0, 1, 0) (z when looking along y).
struct Camera {
  Eigen::Vector3d eye;
  Eigen::Vector3d forward;  ///< unit, towards the target
  Eigen::Vector3d right;    ///< unit, image +x
  Eigen::Vector3d down;     ///< unit, image +y (rows go down)
  double tan_half_fov = 1.0;
  static Camera look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, double fov_degrees);
  /// The unit ray direction through the centre of pixel (column x, row y) of a size × size image.
  Eigen::Vector3d ray(int x, int y, int size) const;
};

/// The grid of views: `elevations` × `azimuths` angles, each linspace(0°, 360°·(n − 1)/n, n), looking at
/// `target` from `distance`: eye = target + distance·(cos e sin a, sin e, cos e cos a).
std::vector<Camera> view_grid(int elevations, int azimuths, const Eigen::Vector3d& target, double distance,
                              double fov_degrees);

/// One rendered view, size × size, row-major, top row first.
struct View {
  int size = 0;
  std::vector<int> triangle;            ///< hit triangle id, −1 for background
  std::vector<float> u, v;              ///< barycentrics of the hit: p = (1 − u − v)·a + u·b + v·c
  std::vector<float> depth;             ///< camera-space depth (along the view axis) of the hit, 0 for background
  std::vector<Eigen::Vector3f> normal;  ///< interpolated unit vertex normal (world), zero for background
  std::vector<Eigen::Vector3f> point;   ///< world hit point, for ball queries
  std::vector<float> grey;              ///< 0.8·(0.6 + 0.4·max(0, n·l)), light at the camera; background 0
  Index foreground() const;
};

/// An Embree scene of one mesh, built once and rendered from many cameras.
class Renderer {
 public:
  Renderer(const Mesh& mesh, const Points& vertex_normals, int threads);
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  View render(const Camera& camera, int size) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace twosq::render
