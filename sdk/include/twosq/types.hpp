// The plain, value-like data that flows between stages. Row-major Eigen matrices throughout.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace twosq {

using Index = Eigen::Index;
using Points = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;           ///< N×3 positions
using Triangles = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;  ///< M×3 vertex ids
using UVs = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;              ///< N×2 texture coords
using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// An 8-bit image (row-major, top row first, interleaved channels).
struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;  ///< 1, 3 or 4
  std::vector<std::uint8_t> pixels;
  bool empty() const { return pixels.empty(); }
};

/// A triangle mesh with optional per-vertex attributes (each either empty or N rows).
struct Mesh {
  Points vertices;
  Triangles triangles;
  Points normals;    ///< unit vertex normals, or empty
  UVs uvs;           ///< per-vertex texture coordinates (OBJ/PLY convention: v = 0 is the bottom row), or empty
  Points colours;    ///< per-vertex RGB in [0,1], or empty
  Image texture;     ///< base-colour texture addressed by uvs, or empty
  std::string name;  ///< where it came from (file name, node id), for messages

  Index num_vertices() const { return vertices.rows(); }
  Index num_triangles() const { return triangles.rows(); }
  bool has_normals() const { return normals.rows() > 0; }
  bool has_uvs() const { return uvs.rows() > 0; }
  bool has_colours() const { return colours.rows() > 0; }
};

/// Per-vertex features: N×D float32 plus the descriptor that made them.
struct Features {
  std::string descriptor;
  FeatureMatrix values;
  Index size() const { return values.rows(); }
  Index dimension() const { return values.cols(); }
};

enum class Direction { source_to_target, target_to_source };
std::string_view to_string(Direction direction);

/// Matches between two meshes: pair k maps source vertex source[k] to target vertex target[k] with
/// confidence[k] in [0,1]. `direction` says which way the matcher computed them.
struct Correspondences {
  Eigen::VectorXi source;
  Eigen::VectorXi target;
  Eigen::VectorXf confidence;
  Direction direction = Direction::source_to_target;
  Index size() const { return source.size(); }
};

/// The frames of one mesh: `reference` supplies connectivity, UVs and texture; frame k holds its
/// vertex positions at time times[k].
struct Sequence {
  Mesh reference;
  std::vector<Points> frames;
  std::vector<double> times;
  Index size() const { return static_cast<Index>(frames.size()); }
  /// Frame k as a mesh (reference attributes, frame positions; normals dropped if they would be stale).
  Mesh frame(Index k) const;
};

/// Receives one frame of a trajectory: its index k, its time t_k and the positions (valid during the call).
using FrameSink = std::function<void(Index frame, double t, const Points& positions)>;

/// A continuous deformation S0 → S1: positions at any time t in [0,1] of any points given in S0's frame.
/// Public entries validate and then call the private virtuals (which a deformer implements).
class Deformation {
 public:
  virtual ~Deformation();

  /// Positions at time t of points given at t = 0.
  Points positions(const Points& points, double t) const;
  /// Positions of `points` at frame_count ≥ 2 evenly spaced times t_k = k / (frame_count − 1), handed to `sink`
  /// one frame at a time, in order, each checked (finite, one row per point) first: what exporters use, so
  /// memory stays at a few frames whatever the count.
  void for_each_frame(const Points& points, int frame_count, const FrameSink& sink) const;
  /// The same frames, all kept (for small counts: tests, metrics).
  std::vector<Points> trajectory(const Points& points, int frame_count) const;
  /// Moves a mesh (any mesh in S0's frame, e.g. a full-resolution textured one) through frame_count frames.
  Sequence sequence(const Mesh& mesh, int frame_count) const;

 private:
  virtual Points do_positions(const Points& points, double t) const = 0;
  /// Default: do_positions at each t_k. Override when frames are cheaper computed in sequence.
  virtual void do_for_each_frame(const Points& points, int frame_count, const FrameSink& sink) const;
};

/// `reference` with its vertices at `positions` (normals dropped: they would be stale).
Mesh moved(const Mesh& reference, const Points& positions);

/// Evenly spaced frame times 0 … 1 (frame_count ≥ 2).
std::vector<double> frame_times(int frame_count);

/// Checks a mesh: vertices and faces present, finite coordinates, face ids in range, attributes of the
/// right size, colours in [0,1]. Throws InputError starting with `what` (e.g. the file name or node).
void validate(const Mesh& mesh, std::string_view what);
/// Checks features against the mesh size they describe: rows == num_vertices, D ≥ 1, finite values.
void validate(const Features& features, Index num_vertices, std::string_view what);
/// Checks ids against the two mesh sizes, confidence in [0,1], equal lengths.
void validate(const Correspondences& c, Index num_source, Index num_target, std::string_view what);
/// Throws InputError unless every coordinate is finite.
void validate_finite(const Points& points, std::string_view what);

}  // namespace twosq
