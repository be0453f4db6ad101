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
#include "twosq/simplify/simplify.hpp"

namespace twosq::plugins::pcl_descriptors {

namespace {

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

/// Every non-zero row scaled to unit L2 norm (all-zero rows stay zero).
void normalise_rows(FeatureMatrix& values) {
  for (Index i = 0; i < values.rows(); ++i) {
    const float norm = values.row(i).norm();
    if (norm > 0) values.row(i) /= norm;
  }
}

/// What both descriptors share: radius and unit, normalisation, threads, the undefined-row limit.
struct PclOptions {
  double radius = 0;
  LengthUnit radius_unit = LengthUnit::mean_edge_length;
  bool normalise = true;
  int threads = 0;
  double max_undefined_fraction = 0.5;
  Index simplify_above = 15000;
  Index simplified_vertices = 6000;
};

template <class O>
void declare_common(OptionSpecs<O>& specs, PclOptions O::*member, const std::string& radius_doc) {
  OptionSpecs<PclOptions> s = specs.group(member);
  s.real("radius", &PclOptions::radius, radius_doc).greater_than(0);
  s.choice("radius_unit", &PclOptions::radius_unit, "unit of the radii, measured on the mesh described");
  s.boolean("normalise", &PclOptions::normalise, "L2-normalise each descriptor row (all-zero rows stay zero)");
  declare_threads(s, &PclOptions::threads, "OpenMP threads for PCL");
  s.real("max_undefined_fraction", &PclOptions::max_undefined_fraction,
         "largest fraction of vertices PCL may leave undefined (filled from their mesh neighbours); more is an "
         "error: the radius is too small for the mesh")
      .at_least(0)
      .at_most(1);
  s.integer("simplify_above", &PclOptions::simplify_above,
            "describe a mesh with more vertices than this at the vertices of a simplified copy of "
            "simplified_vertices vertices — quadric-error collapses onto the mesh's own vertices, radii measured on "
            "the copy, so that a dense mesh is described at the scale of a coarse one; shot over the whole surface, "
            "fpfh over the copy — and give every vertex the blend of the rows of its closest point's copy triangle "
            "(a kept vertex: its own row; 0: always describe the mesh itself)")
      .at_least(0)
      .at_most(simplify::kMaxVertices);
  s.integer("simplified_vertices", &PclOptions::simplified_vertices, "simplify_above: the vertices of the copy")
      .at_least(simplify::kMinCopyVertices)
      .at_most(simplify::kMaxVertices);
}

/// The descriptor over options O (which hold the common PclOptions in `common`): undefined rows,
/// normalisation, logging.
template <class O>
class PclDescriptor : public WithOptions<Descriptor, O> {
 protected:
  explicit PclDescriptor(std::string type) : type_(std::move(type)) {}

  /// "radius 0.0123 (1 mean edge length)".
  std::string radius_text(const char* name, double relative, double unit) const {
    return std::string(name) + " " + format_number(relative * unit, 3) + " (" +
           length_text(relative, this->options().common.radius_unit) + ")";
  }

  const std::string type_;

 private:
  /// Raw PCL rows at the keypoints (vertex ids; empty: every vertex) at the configured radii (unit: the length of one
  /// radius unit), every vertex the surface.
  virtual RawDescriptors compute(const Points& vertices, const Points& normals, double unit, int threads,
                                 const std::vector<int>& keypoints) const = 0;
  /// Whether a dense mesh's copy is described over the whole surface (its vertices as keypoints, every vertex the
  /// surface) or over the copy alone.
  virtual bool over_the_whole_surface() const = 0;
  /// The end of the too-small-radius error (from "have ..." on), naming the radius to increase.
  virtual std::string too_small_text(const RawDescriptors& raw, const std::vector<char>& defined,
                                     double unit) const = 0;

  void check_options(O& options, const Params& p) const override {
    const PclOptions& o = options.common;
    if (o.simplify_above > 0 && o.simplified_vertices >= o.simplify_above)
      throw p.error("simplified_vertices", "simplified_vertices = " + std::to_string(o.simplified_vertices) +
                                               " is not below simplify_above = " + std::to_string(o.simplify_above) +
                                               "; the copy of a dense mesh has fewer vertices than it");
  }

  Features do_describe(const Mesh& mesh, Context& context) final {
    const PclOptions& o = this->options().common;
    const double unit = unit_length(mesh, o.radius_unit, type_);
    // PCL computes in float32: squared distances of coordinates near 1e19 overflow, near 1e-19 underflow, and
    // then no vertex has a neighbour (which would read as "the radius is too small").
    const double diagonal = bounding_box_diagonal(mesh.vertices);
    if (!(diagonal >= 1e-12 && diagonal <= 1e12))
      throw InputError(type_ +
                       ": the mesh's scale is out of the range PCL computes in (float32): its bounding-box "
                       "diagonal is " +
                       format_number(diagonal, 3) +
                       ", accepted 1e-12 to 1e+12; rescale it (mesh_file: normalise_scale: unit_diagonal)");
    const int threads = resolve_threads(o.threads, context);
    if (o.simplify_above == 0 || mesh.num_vertices() <= o.simplify_above)
      return describe(mesh, mesh, unit, threads, {}, context);
    // A dense mesh: described at the copy's vertices, radii in the copy's units.
    simplify::Simplified copy = simplify::simplify_to_vertices(mesh, o.simplified_vertices);
    copy.mesh.name = mesh.name;
    context.log(type_ + ": " + std::to_string(mesh.num_vertices()) + " vertices (above simplify_above = " +
                std::to_string(o.simplify_above) + "): described at the " + std::to_string(copy.mesh.num_vertices()) +
                " vertices of a simplified copy, over the " + (over_the_whole_surface() ? "whole surface" : "copy"));
    context.metric("simplified_vertices", double(copy.mesh.num_vertices()));
    const double copy_unit = unit_length(copy.mesh, o.radius_unit, type_);
    Features coarse;
    if (over_the_whole_surface()) {
      coarse = describe(mesh, copy.mesh, copy_unit, threads, copy.original, context);
    } else {
      const Points normals = mesh.has_normals() ? mesh.normals : vertex_normals(mesh);
      copy.mesh.normals.resize(copy.mesh.num_vertices(), 3);  // the surface's own normals at the kept vertices
      for (std::size_t i = 0; i < copy.original.size(); ++i)
        copy.mesh.normals.row(Index(i)) = normals.row(copy.original[i]);
      coarse = describe(copy.mesh, copy.mesh, copy_unit, threads, {}, context);
    }
    const simplify::Embedding embedding = simplify::embed(mesh, simplify::one_rings(mesh), copy, threads);
    FeatureMatrix values = simplify::blend_rows(embedding, coarse.values);
    if (o.normalise) normalise_rows(values);
    return Features{type_, std::move(values)};
  }

  /// The rows at `described`'s vertices — the mesh itself, or its simplified copy whose vertex i is mesh vertex
  /// keypoints[i] — with the whole mesh as the surface; undefined rows are filled over `described`'s edges.
  Features describe(const Mesh& mesh, const Mesh& described, double unit, int threads,
                    const std::vector<int>& keypoints, Context& context) const {
    const PclOptions& o = this->options().common;
    const Points normals = mesh.has_normals() ? mesh.normals : vertex_normals(mesh);
    RawDescriptors raw = compute(mesh.vertices, normals, unit, threads, keypoints);
    FeatureMatrix& values = raw.values;

    const Index n = described.num_vertices();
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
    if (double(undefined) > o.max_undefined_fraction * double(n))
      throw InputError(type_ + ": " + std::to_string(std::lround(100.0 * double(undefined) / double(n))) +
                       "% of vertices (" + std::to_string(undefined) + " of " + std::to_string(n) + ") " +
                       too_small_text(raw, defined, unit));

    std::string line = type_ + ": " + radius_text("radius", o.radius, unit) + ", " + format_number(mean_neighbours, 3) +
                       " neighbours on average; " + std::to_string(undefined) + " of " + std::to_string(n) +
                       " vertices undefined";
    if (undefined > 0) {
      const FillSummary fill = fill_undefined(described, defined, values);
      line += " (" + std::to_string(fill.from_neighbours) + " filled from their mesh neighbours, " +
              std::to_string(fill.zeroed) + " set to zero)";
    }
    context.log(line);

    if (o.normalise) normalise_rows(values);
    return Features{type_, std::move(values)};
  }
};

// Defaults. On an even triangulation a vertex owns √3/2·e² of area (e: edge length), so a ball of radius
// r·e holds about π r²/(√3/2) ≈ 3.6 r² other vertices: FPFH r = 3 gives ~32 neighbours, SHOT r = 5 ~90.
// Measured on the 162-vertex icosphere fixture: 32.2 and 88.5. On examples/data/bull_s0.off (6200 vertices,
// edges from 0.004 to 0.12) the mean is higher because dense regions hold more vertices: FPFH median 52 /
// mean 65, SHOT median 132 / mean 156, and its sparsest vertices are why not to go lower (2 FPFH vertices
// without a neighbour at r = 3, 5 at 2.5, 16 at 2). Timings there, 2 threads: FPFH 0.13 s, SHOT 0.30 s.
constexpr double kFpfhRadius = 3.0;
constexpr double kShotRadius = 5.0;

struct FpfhOptions {
  PclOptions common{.radius = kFpfhRadius};
};

class Fpfh final : public PclDescriptor<FpfhOptions> {
 public:
  Fpfh() : PclDescriptor("fpfh") {}

 private:
  void declare(OptionSpecs<FpfhOptions>& s) const override {
    declare_common(s, &FpfhOptions::common,
                   "support radius in radius_unit (default 3 mean edge lengths: ~30 neighbours on an even "
                   "triangulation, more in the dense parts of an uneven one; FPFH also reads each neighbour's "
                   "own radius-r neighbourhood, so it sees up to 2 radii)");
  }

  // FPFH reads each neighbour's own neighbourhood: over the whole surface it would cost every dense vertex's.
  bool over_the_whole_surface() const override { return false; }

  RawDescriptors compute(const Points& vertices, const Points& normals, double unit, int threads,
                         const std::vector<int>& keypoints) const override {
    return compute_fpfh(vertices, normals, options().common.radius * unit, threads, keypoints);
  }

  std::string too_small_text(const RawDescriptors&, const std::vector<char>&, double unit) const override {
    return "have no neighbour within " + radius_text("radius", options().common.radius, unit) + "; increase 'radius'";
  }
};

struct ShotOptions {
  PclOptions common{.radius = kShotRadius};
  double lrf_radius = kShotRadius;
};

class Shot final : public PclDescriptor<ShotOptions> {
 public:
  Shot() : PclDescriptor("shot") {}

 private:
  void declare(OptionSpecs<ShotOptions>& s) const override {
    declare_common(s, &ShotOptions::common,
                   "support radius in radius_unit (default 5 mean edge lengths: ~90 neighbours on an even "
                   "triangulation, enough to populate SHOT's 32 spatial × 11 angular bins)");
    s.real("lrf_radius", &ShotOptions::lrf_radius,
           "radius of the local reference frame, in radius_unit (default 5, the support radius's default; set both "
           "when changing scale)")
        .greater_than(0);
  }

  bool over_the_whole_surface() const override { return true; }

  RawDescriptors compute(const Points& vertices, const Points& normals, double unit, int threads,
                         const std::vector<int>& keypoints) const override {
    return compute_shot(vertices, normals, options().common.radius * unit, options().lrf_radius * unit, threads,
                        keypoints);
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
             radius_text("lrf_radius", options().lrf_radius, unit) + "; increase 'lrf_radius'";
    return "have fewer than " + std::to_string(kShotMinimumNeighbours - 1) + " neighbours within " +
           radius_text("radius", options().common.radius, unit) + "; increase 'radius'";
  }
};

const char* const kUndefinedDoc =
    " Radii are relative (radius_unit), so one config fits meshes of any scale. Normals: the mesh's, else "
    "area-weighted vertex normals. Vertices PCL cannot describe (empty or degenerate neighbourhood: NaN or "
    "all-zero rows) take the mean of their one-ring neighbours' rows, repeated outwards, or zeros where no "
    "vertex of their component is defined; the count is the metric undefined_vertices. More than "
    "max_undefined_fraction undefined is an InputError (radius too small).";

}  // namespace

}  // namespace twosq::plugins::pcl_descriptors

TWOSQ_PLUGIN("pcl_descriptors", "1.3.0", [](twosq::Registrar& r) {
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
