#include "twosq/types.hpp"

#include <cmath>
#include <string>

#include "twosq/error.hpp"

namespace twosq {

std::string_view to_string(Direction direction) {
  return direction == Direction::source_to_target ? "source_to_target" : "target_to_source";
}

namespace {
[[noreturn]] void fail(std::string_view what, const std::string& message) {
  throw InputError(std::string(what) + ": " + message);
}

template <class Matrix>
void check_rows(std::string_view what, const char* attribute, const Matrix& m, Index n) {
  if (m.rows() != 0 && m.rows() != n)
    fail(what,
         std::string(attribute) + " has " + std::to_string(m.rows()) + " rows for " + std::to_string(n) + " vertices");
  for (Index i = 0; i < m.rows(); ++i)
    for (Index j = 0; j < m.cols(); ++j)
      if (!std::isfinite(m(i, j)))
        fail(what, std::string(attribute) + " of vertex " + std::to_string(i) + " is not finite (" +
                       std::to_string(m(i, j)) + ")");
}
}  // namespace

void validate_finite(const Points& points, std::string_view what) {
  for (Index i = 0; i < points.rows(); ++i)
    for (Index j = 0; j < 3; ++j)
      if (!std::isfinite(points(i, j)))
        fail(what, "coordinate " + std::to_string(j) + " of point " + std::to_string(i) + " is not finite (" +
                       std::to_string(points(i, j)) + ")");
}

void validate(const Mesh& mesh, std::string_view what) {
  const Index n = mesh.num_vertices();
  if (n == 0) fail(what, "mesh has no vertices");
  if (mesh.num_triangles() == 0) fail(what, "mesh has no faces (" + std::to_string(n) + " vertices, 0 triangles)");
  for (Index i = 0; i < n; ++i)
    for (Index j = 0; j < 3; ++j)
      if (!std::isfinite(mesh.vertices(i, j)))
        fail(what, "vertex " + std::to_string(i) + " has a non-finite coordinate (" +
                       std::to_string(mesh.vertices(i, j)) + ")");
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    for (Index j = 0; j < 3; ++j)
      if (mesh.triangles(f, j) < 0 || mesh.triangles(f, j) >= n)
        fail(what, "triangle " + std::to_string(f) + " refers to vertex " + std::to_string(mesh.triangles(f, j)) +
                       ", valid ids are 0.." + std::to_string(n - 1));
  check_rows(what, "normals", mesh.normals, n);
  check_rows(what, "uvs", mesh.uvs, n);
  check_rows(what, "colours", mesh.colours, n);
  if (mesh.has_colours() && (mesh.colours.minCoeff() < 0.0 || mesh.colours.maxCoeff() > 1.0))
    fail(what, "colours must lie in [0,1]");
  const Image& t = mesh.texture;
  if (!t.empty() && (t.width <= 0 || t.height <= 0 || (t.channels != 1 && t.channels != 3 && t.channels != 4) ||
                     t.pixels.size() != std::size_t(t.width) * t.height * t.channels))
    fail(what, "texture image size does not match its width, height and channels");
}

void validate(const Features& features, Index num_vertices, std::string_view what) {
  if (features.size() != num_vertices)
    fail(what, "features have " + std::to_string(features.size()) + " rows for a mesh of " +
                   std::to_string(num_vertices) + " vertices");
  if (features.dimension() < 1) fail(what, "features have dimension 0");
  for (Index i = 0; i < features.values.rows(); ++i)
    for (Index j = 0; j < features.values.cols(); ++j)
      if (!std::isfinite(features.values(i, j)))
        fail(what, "feature " + std::to_string(j) + " of vertex " + std::to_string(i) + " is not finite");
}

void validate(const Correspondences& c, Index num_source, Index num_target, std::string_view what) {
  if (c.target.size() != c.source.size() || c.confidence.size() != c.source.size())
    fail(what, "correspondences have " + std::to_string(c.source.size()) + " source ids, " +
                   std::to_string(c.target.size()) + " target ids and " + std::to_string(c.confidence.size()) +
                   " confidences");
  for (Index k = 0; k < c.size(); ++k) {
    if (c.source[k] < 0 || c.source[k] >= num_source)
      fail(what, "correspondence " + std::to_string(k) + " has source id " + std::to_string(c.source[k]) +
                     ", valid ids are 0.." + std::to_string(num_source - 1));
    if (c.target[k] < 0 || c.target[k] >= num_target)
      fail(what, "correspondence " + std::to_string(k) + " has target id " + std::to_string(c.target[k]) +
                     ", valid ids are 0.." + std::to_string(num_target - 1));
    if (!(c.confidence[k] >= 0.0f && c.confidence[k] <= 1.0f))
      fail(what, "correspondence " + std::to_string(k) + " has confidence " + std::to_string(c.confidence[k]) +
                     ", must lie in [0,1]");
  }
}

Mesh moved(const Mesh& reference, const Points& positions) {
  Mesh m = reference;
  m.vertices = positions;
  m.normals.resize(0, 3);  // stale after deformation; recompute if needed
  return m;
}

Mesh Sequence::frame(Index k) const { return moved(reference, frames.at(static_cast<std::size_t>(k))); }

std::vector<double> frame_times(int frame_count) {
  if (frame_count < 2) throw InputError("frame count must be at least 2, got " + std::to_string(frame_count));
  std::vector<double> t(static_cast<std::size_t>(frame_count));
  for (int k = 0; k < frame_count; ++k) t[std::size_t(k)] = double(k) / double(frame_count - 1);
  return t;
}

Deformation::~Deformation() = default;

Points Deformation::positions(const Points& points, double t) const {
  if (!(t >= 0.0 && t <= 1.0)) throw InputError("deformation time must lie in [0,1], got " + std::to_string(t));
  validate_finite(points, "deformation input");
  Points out = do_positions(points, t);
  if (out.rows() != points.rows()) throw Error("deformation returned a wrong number of points");
  validate_finite(out, "deformation output");
  return out;
}

void Deformation::for_each_frame(const Points& points, int frame_count, const FrameSink& sink) const {
  const std::vector<double> times = frame_times(frame_count);  // validates the count
  validate_finite(points, "deformation input");
  Index next = 0;
  do_for_each_frame(points, frame_count, [&](Index k, double /*t: times[k]*/, const Points& positions) {
    if (k != next || k >= frame_count) throw Error("deformation returned frames out of order");
    if (positions.rows() != points.rows()) throw Error("deformation returned a wrong number of points");
    validate_finite(positions, "deformation output");
    ++next;
    sink(k, times[std::size_t(k)], positions);
  });
  if (next != frame_count) throw Error("deformation returned a wrong number of frames");
}

std::vector<Points> Deformation::trajectory(const Points& points, int frame_count) const {
  std::vector<Points> frames;
  for_each_frame(points, frame_count, [&](Index, double, const Points& p) { frames.push_back(p); });
  return frames;
}

void Deformation::do_for_each_frame(const Points& points, int frame_count, const FrameSink& sink) const {
  const std::vector<double> times = frame_times(frame_count);
  for (std::size_t k = 0; k < times.size(); ++k) sink(Index(k), times[k], do_positions(points, times[k]));
}

Sequence Deformation::sequence(const Mesh& mesh, int frame_count) const {
  validate(mesh, mesh.name.empty() ? "mesh" : mesh.name);
  Sequence s;
  s.reference = mesh;
  s.frames = trajectory(mesh.vertices, frame_count);
  s.times = frame_times(frame_count);
  return s;
}

}  // namespace twosq
