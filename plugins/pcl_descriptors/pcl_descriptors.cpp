// `fpfh` and `shot` descriptors (PCL 1.13): per-vertex FPFH (33-D) and SHOT (352-D) with radii relative to
// the mesh (mean edge length or bounding-box diagonal), so one config works across meshes of any scale.
//
// This TU holds what is not PCL: parameters, units, what to do with vertices PCL cannot describe, and
// normalisation. pcl_compute.cpp (the only TU including PCL) computes the raw rows.
//
// Undefined rows. PCL gives NaN (SHOT: fewer than 5 points for the descriptor or the LRF) or an all-zero
// histogram (FPFH: no neighbour) for a vertex whose neighbourhood is empty or degenerate. Such a row is
// replaced by the mean of the defined rows of its one-ring mesh neighbours, repeated outwards until no more
// can be filled (a front that grows one ring per pass); rows of components with no defined vertex at all
// become zeros. The count is reported (metric `undefined_vertices`, one log line). When more than
// `max_undefined_fraction` of the vertices are undefined, the radius is too small for the mesh and
// describe() throws InputError instead.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>

#include "pcl_compute.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/plugin.hpp"

namespace twosq::plugins::pcl_descriptors {

namespace {

/// "5 mean edge lengths", "1 mean edge length", "0.05 bounding-box diagonals".
std::string relative_text(double value, const std::string& unit) {
  const char* noun = unit == "bbox_diagonal" ? "bounding-box diagonal" : "mean edge length";
  return format_number(value, 6) + " " + noun + (value == 1.0 ? "" : "s");
}

/// One-ring neighbours of every vertex (sorted, unique).
std::vector<std::vector<Index>> one_rings(const Mesh& mesh) {
  std::vector<std::vector<Index>> ring(std::size_t(mesh.num_vertices()));
  for (Index t = 0; t < mesh.num_triangles(); ++t)
    for (int j = 0; j < 3; ++j) {
      const Index a = mesh.triangles(t, j), b = mesh.triangles(t, (j + 1) % 3);
      if (a == b) continue;
      ring[std::size_t(a)].push_back(b);
      ring[std::size_t(b)].push_back(a);
    }
  for (auto& r : ring) {
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
  }
  return ring;
}

struct FillSummary {
  Index from_neighbours = 0;
  Index zeroed = 0;
};

/// Replaces the rows with defined[i] == false: each pass fills the undefined vertices that have a defined
/// one-ring neighbour with the mean of those neighbours' rows (as they were before the pass, so the result
/// does not depend on vertex order); what no pass reaches becomes zero.
FillSummary fill_undefined(const Mesh& mesh, std::vector<char> defined, FeatureMatrix& values) {
  const auto ring = one_rings(mesh);
  const auto n = std::size_t(mesh.num_vertices());
  std::vector<char> queued(n, 0);
  std::vector<Index> front;
  for (std::size_t i = 0; i < n; ++i)
    if (!defined[i] && std::any_of(ring[i].begin(), ring[i].end(), [&](Index j) { return defined[std::size_t(j)]; }))
      front.push_back(Index(i)), queued[i] = 1;
  FillSummary summary;
  while (!front.empty()) {
    FeatureMatrix rows = FeatureMatrix::Zero(Index(front.size()), values.cols());
    for (std::size_t k = 0; k < front.size(); ++k) {
      int count = 0;
      for (Index j : ring[std::size_t(front[k])])
        if (defined[std::size_t(j)]) rows.row(Index(k)) += values.row(j), ++count;
      rows.row(Index(k)) /= float(count);  // count ≥ 1: a front vertex touches a defined one
    }
    std::vector<Index> next;
    for (std::size_t k = 0; k < front.size(); ++k) {
      values.row(front[k]) = rows.row(Index(k));
      defined[std::size_t(front[k])] = 1;
    }
    for (Index i : front)
      for (Index j : ring[std::size_t(i)])
        if (!defined[std::size_t(j)] && !queued[std::size_t(j)]) next.push_back(j), queued[std::size_t(j)] = 1;
    summary.from_neighbours += Index(front.size());
    front = std::move(next);
  }
  for (std::size_t i = 0; i < n; ++i)
    if (!defined[i]) values.row(Index(i)).setZero(), ++summary.zeroed;
  return summary;
}

/// What both descriptors share: units, threads, undefined rows, normalisation.
class PclDescriptor : public Descriptor {
 protected:
  PclDescriptor(std::string type, double default_radius) : type_(std::move(type)), default_radius_(default_radius) {}

  void declare_common(ParamSpecs& s, const std::string& radius_doc) const {
    s.real("radius", default_radius_, radius_doc).greater_than(0);
    s.choice("radius_unit", "mean_edge_length", {"mean_edge_length", "bbox_diagonal"},
             "unit of the radii: the mesh's mean edge length (a neighbour count independent of resolution) or its "
             "bounding-box diagonal (a fixed fraction of the shape)");
    s.boolean("normalise", true, "L2-normalise each descriptor row (all-zero rows stay zero)");
    s.integer("threads", 0, "OpenMP threads for PCL (0: the run's thread count)").at_least(0);
    s.real("max_undefined_fraction", 0.5,
           "largest fraction of vertices PCL may leave undefined (filled from their mesh neighbours); more is an "
           "error: the radius is too small for the mesh")
        .at_least(0)
        .at_most(1);
  }

  void configure_common(const Params& p) {
    radius_ = p.get_real("radius");
    unit_ = p.get_string("radius_unit");
    normalise_ = p.get_bool("normalise");
    threads_ = int(p.get_int("threads"));
    max_undefined_fraction_ = p.get_real("max_undefined_fraction");
  }

  /// Absolute length of one radius unit on this mesh.
  double unit_length(const Mesh& mesh) const {
    const double unit = unit_ == "bbox_diagonal" ? bounding_box_diagonal(mesh.vertices) : mean_edge_length(mesh);
    if (!(unit > 0) || !std::isfinite(unit))
      throw InputError(type_ + ": cannot scale the radius: the mesh's " +
                       (unit_ == "bbox_diagonal" ? "bounding-box diagonal" : "mean edge length") + " is " +
                       format_number(unit, 6));
    return unit;
  }

  /// "radius 0.0123 (1 mean edge length)".
  std::string radius_text(const char* name, double relative, double unit) const {
    return std::string(name) + " " + format_number(relative * unit, 3) + " (" + relative_text(relative, unit_) + ")";
  }

  const std::string type_;
  const double default_radius_;
  double radius_ = 0;
  std::string unit_;

 private:
  /// Raw PCL rows for `mesh` at the configured radii (unit: the length of one radius unit).
  virtual RawDescriptors compute(const Points& vertices, const Points& normals, double unit, int threads) const = 0;
  /// The end of the too-small-radius error (from "have ..." on), naming the radius to increase.
  virtual std::string too_small_text(const RawDescriptors& raw, const std::vector<char>& defined,
                                     double unit) const = 0;

  Features do_describe(const Mesh& mesh, Context& context) final {
    const double unit = unit_length(mesh);
    const int threads = std::max(1, threads_ > 0 ? threads_ : context.threads());
    const Points normals = mesh.has_normals() ? mesh.normals : vertex_normals(mesh);
    RawDescriptors raw = compute(mesh.vertices, normals, unit, threads);
    FeatureMatrix& values = raw.values;

    const Index n = mesh.num_vertices();
    std::vector<char> defined(static_cast<std::size_t>(n));
    Index undefined = 0;
    for (Index i = 0; i < n; ++i) {
      const auto row = values.row(i);
      defined[std::size_t(i)] = row.allFinite() && (row.array() != 0.0f).any();
      undefined += !defined[std::size_t(i)];
    }
    const double mean_neighbours =
        double(std::accumulate(raw.neighbours.begin(), raw.neighbours.end(), std::int64_t(0))) / double(n);
    context.metric("undefined_vertices", double(undefined));
    context.metric("mean_neighbours", mean_neighbours);
    if (double(undefined) > max_undefined_fraction_ * double(n))
      throw InputError(type_ + ": " + std::to_string(std::lround(100.0 * double(undefined) / double(n))) +
                       "% of vertices (" + std::to_string(undefined) + " of " + std::to_string(n) + ") " +
                       too_small_text(raw, defined, unit));

    std::string line = type_ + ": " + radius_text("radius", radius_, unit) + ", " + format_number(mean_neighbours, 3) +
                       " neighbours on average; " + std::to_string(undefined) + " of " + std::to_string(n) +
                       " vertices undefined";
    if (undefined > 0) {
      const FillSummary fill = fill_undefined(mesh, defined, values);
      line += " (" + std::to_string(fill.from_neighbours) + " filled from their mesh neighbours, " +
              std::to_string(fill.zeroed) + " set to zero)";
    }
    context.log(line);

    if (normalise_)
      for (Index i = 0; i < n; ++i) {
        const float norm = values.row(i).norm();
        if (norm > 0) values.row(i) /= norm;
      }
    return Features{type_, std::move(values)};
  }

  bool normalise_ = true;
  int threads_ = 0;
  double max_undefined_fraction_ = 0.5;
};

// Defaults. On an even triangulation a vertex owns √3/2·e² of area (e: edge length), so a ball of radius
// r·e holds about π r²/(√3/2) ≈ 3.6 r² other vertices: FPFH r = 3 gives ~32 neighbours, SHOT r = 5 ~90.
// Measured on the 162-vertex icosphere fixture: 32.2 and 88.5. On examples/data/bull_s0.off (6200 vertices,
// edges from 0.004 to 0.12) the mean is higher because dense regions hold more vertices: FPFH median 52 /
// mean 65, SHOT median 132 / mean 156, and its sparsest vertices are why not to go lower (2 FPFH vertices
// without a neighbour at r = 3, 5 at 2.5, 16 at 2). Timings there, 2 threads: FPFH 0.13 s, SHOT 0.30 s.
constexpr double kFpfhRadius = 3.0;
constexpr double kShotRadius = 5.0;

class Fpfh final : public PclDescriptor {
 public:
  Fpfh() : PclDescriptor("fpfh", kFpfhRadius) {}

  ParamSpecs parameters() const override {
    ParamSpecs s;
    declare_common(s,
                   "support radius in radius_unit (default 3 mean edge lengths: ~30 neighbours on an even "
                   "triangulation, more in the dense parts of an uneven one; FPFH also reads each neighbour's "
                   "own radius-r neighbourhood, so it sees up to 2 radii)");
    return s;
  }

 private:
  void do_configure(const Params& p) override { configure_common(p); }

  RawDescriptors compute(const Points& vertices, const Points& normals, double unit, int threads) const override {
    return compute_fpfh(vertices, normals, radius_ * unit, threads);
  }

  std::string too_small_text(const RawDescriptors&, const std::vector<char>&, double unit) const override {
    return "have no neighbour within " + radius_text("radius", radius_, unit) + "; increase 'radius'";
  }
};

class Shot final : public PclDescriptor {
 public:
  Shot() : PclDescriptor("shot", kShotRadius) {}

  ParamSpecs parameters() const override {
    ParamSpecs s;
    declare_common(s,
                   "support radius in radius_unit (default 5 mean edge lengths: ~90 neighbours on an even "
                   "triangulation, enough to populate SHOT's 32 spatial × 11 angular bins)");
    s.real("lrf_radius", kShotRadius,
           "radius of the local reference frame, in radius_unit (default 5, the support radius's default; set both "
           "when changing scale)")
        .greater_than(0);
    return s;
  }

 private:
  void do_configure(const Params& p) override {
    configure_common(p);
    lrf_radius_ = p.get_real("lrf_radius");
  }

  RawDescriptors compute(const Points& vertices, const Points& normals, double unit, int threads) const override {
    return compute_shot(vertices, normals, radius_ * unit, lrf_radius_ * unit, threads);
  }

  // Names whichever radius leaves more of the undefined vertices short of neighbours.
  std::string too_small_text(const RawDescriptors& raw, const std::vector<char>& defined, double unit) const override {
    Index short_support = 0, short_lrf = 0;
    for (std::size_t i = 0; i < defined.size(); ++i) {
      if (defined[i]) continue;
      short_support += raw.neighbours[i] + 1 < kShotMinimumNeighbours;
      short_lrf += raw.lrf_neighbours[i] < kShotMinimumNeighbours;
    }
    if (short_lrf > short_support)
      return "have fewer than " + std::to_string(kShotMinimumNeighbours) + " neighbours within " +
             radius_text("lrf_radius", lrf_radius_, unit) + "; increase 'lrf_radius'";
    return "have fewer than " + std::to_string(kShotMinimumNeighbours - 1) + " neighbours within " +
           radius_text("radius", radius_, unit) + "; increase 'radius'";
  }

  double lrf_radius_ = kShotRadius;
};

const char* const kUndefinedDoc =
    " Radii are relative (radius_unit), so one config fits meshes of any scale. Normals: the mesh's, else "
    "area-weighted vertex normals. Vertices PCL cannot describe (empty or degenerate neighbourhood: NaN or "
    "all-zero rows) take the mean of their one-ring neighbours' rows, repeated outwards, or zeros where no "
    "vertex of their component is defined; the count is the metric undefined_vertices. More than "
    "max_undefined_fraction undefined is an InputError (radius too small).";

}  // namespace

}  // namespace twosq::plugins::pcl_descriptors

TWOSQ_PLUGIN("pcl_descriptors", "0.1.0", [](twosq::Registrar& r) {
  using namespace twosq::plugins::pcl_descriptors;
  r.add<Fpfh>("fpfh", std::string("Fast Point Feature Histograms (PCL FPFHEstimationOMP, 33-D; 3×11 angle bins, "
                                  "each block summing to 100 before normalisation). Default radius 3 mean edge "
                                  "lengths (~30 neighbours on an even triangulation).") +
                          kUndefinedDoc);
  r.add<Shot>("shot", std::string("Signature of Histograms of OrienTations (PCL SHOTEstimationOMP, SHOT352; unit "
                                  "norm by construction, so normalise matters only for filled rows; SHOT local "
                                  "reference frame at lrf_radius). Default radius and lrf_radius 5 mean edge lengths "
                                  "(~90 neighbours on an even triangulation).") +
                          kUndefinedDoc);
})
