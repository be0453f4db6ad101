// `metric` stages: figures of a deformation against ground-truth meshes at known times, for metrics.json and
// ablation grids. Distances are relative to each ground-truth mesh's bounding-box diagonal.
//   vertex_error    mean distance of the moved source vertices to the ground truth's (one vertex order)
//   chamfer         Chamfer distance between area-weighted surface samples of each frame and its ground truth:
//                   ½ (mean_a d(a, B) + mean_b d(b, A)), and the same of squared distances (over diagonal²)
//   hausdorff       max(max_a d(a, B), max_b d(b, A)) over the same samples
//   area_deviation  SAσ: the standard deviation of the surface area over `frames` evenly spaced frames divided by
//                   their mean; with ground truth, the truth's σ / mean as well
//   correspondence_error  the matches against true vertex pairs (two files of vertex ids, row k a pair): mean
//                   geodesic error on the target (heat method) / √area of the target, the accuracy curve (the share
//                   of rows within each threshold), the coverage, and with a mirrored truth the flip share (rows
//                   matched closer to the mirrored truth than to the truth)
// The ground truth is compared as read, in the source mesh's coordinates: a source generator that centres or
// rescales its mesh needs ground truth in that frame.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geodesics/geodesics.hpp"
#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"
#include "twosq/spatial/nearest.hpp"

namespace fs = std::filesystem;

namespace twosq::plugins {

namespace {

/// At most this many ground-truth frames, frames or surface samples per frame (memory: 24 bytes per sample and
/// side, plus the k-d tree).
constexpr std::int64_t kMaxTruthFrames = 10000;
constexpr std::int64_t kMaxFrames = 100000;
constexpr std::int64_t kMaxSamples = 10'000'000;

struct TruthOptions {
  std::vector<fs::path> ground_truth;
  std::vector<double> times;
};

template <class O>
void declare_truth(OptionSpecs<O>& s, TruthOptions O::*member, bool required) {
  auto g = s.group(member);
  auto truth = g.path_list("ground_truth", &TruthOptions::ground_truth,
                           "ground-truth meshes (obj, ply, off, stl, gltf, glb), relative to the config file, in the "
                           "source mesh's coordinates");
  auto times = g.real_list("times", &TruthOptions::times, "the deformation's time of each ground-truth mesh")
                   .at_least(0)
                   .at_most(1);
  if (required) truth.required(), times.required();
}

void check_truth(const TruthOptions& o, const Params& params, bool required) {
  if (required && o.ground_truth.empty())
    throw params.error("ground_truth", "no ground-truth mesh given (at least one is needed)");
  if (o.ground_truth.size() != o.times.size())
    throw params.error("times", std::to_string(o.times.size()) + " times for " + std::to_string(o.ground_truth.size()) +
                                    " ground-truth meshes (one time per mesh)");
  if (std::int64_t(o.ground_truth.size()) > kMaxTruthFrames)
    throw params.error("ground_truth", std::to_string(o.ground_truth.size()) + " meshes, at most " +
                                           std::to_string(kMaxTruthFrames) + " are accepted");
  for (const fs::path& p : o.ground_truth)
    if (const std::string problem = readable_mesh_problem(p, "ground-truth mesh"); !problem.empty())
      throw params.error("ground_truth", problem);
}

Mesh read_truth(const fs::path& path) {
  Mesh m = read_mesh(path);
  m.name = path.string();
  validate(m, m.name);
  return m;
}

/// The source mesh moved to time t.
Mesh frame_at(const MetricInputs& in, double t) {
  return moved(*in.source, in.deformation->positions(in.source->vertices, t));
}

/// `count` points on the surface, each triangle drawn with probability proportional to its area, uniform in it.
Points surface_samples(const Mesh& m, std::int64_t count, std::mt19937_64& rng) {
  std::vector<double> cumulative(std::size_t(m.num_triangles()));
  double total = 0;
  for (Index f = 0; f < m.num_triangles(); ++f) {
    const Eigen::RowVector3d a = m.vertices.row(m.triangles(f, 0)), b = m.vertices.row(m.triangles(f, 1)),
                             c = m.vertices.row(m.triangles(f, 2));
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative[std::size_t(f)] = total;
  }
  if (!(total > 0)) throw InputError(m.name + ": the surface has zero area, so it has no samples");
  std::uniform_real_distribution<double> u(0, 1);
  Points out(count, 3);
  for (Index i = 0; i < count; ++i) {
    const double pick = u(rng) * total;
    const Index f =
        std::min<Index>(Index(std::upper_bound(cumulative.begin(), cumulative.end(), pick) - cumulative.begin()),
                        m.num_triangles() - 1);
    double r1 = u(rng), r2 = u(rng);
    if (r1 + r2 > 1) r1 = 1 - r1, r2 = 1 - r2;
    const Eigen::RowVector3d a = m.vertices.row(m.triangles(f, 0)), b = m.vertices.row(m.triangles(f, 1)),
                             c = m.vertices.row(m.triangles(f, 2));
    out.row(i) = a + r1 * (b - a) + r2 * (c - a);
  }
  return out;
}

/// Distances from every point of `from` to its nearest point of `to`.
Eigen::VectorXd nearest_distances(const Points& from, const Points& to, int threads) {
  const NearestPoints n = PointIndex(to).nearest(from, 1, threads);
  Eigen::VectorXd d(from.rows());
  for (Index i = 0; i < from.rows(); ++i) d[i] = std::sqrt(n.squared_distances[std::size_t(i)]);
  return d;
}

double diagonal_of(const Mesh& truth) {
  const double diag = bounding_box_diagonal(truth.vertices);
  if (!(diag > 0)) throw InputError(truth.name + ": the ground truth has zero extent");
  return diag;
}

// ---- vertex_error -------------------------------------------------------------------------------------------

struct VertexErrorOptions {
  TruthOptions truth;
};

class VertexError final : public WithOptions<Metric, VertexErrorOptions> {
  void declare(OptionSpecs<VertexErrorOptions>& s) const override {
    declare_truth(s, &VertexErrorOptions::truth, true);
  }
  void check_options(VertexErrorOptions& o, const Params& params) const override { check_truth(o.truth, params, true); }
  std::vector<std::string_view> needs() const override { return {port::deformation, port::source}; }

  Evaluation do_evaluate(const MetricInputs& in, Context&) override {
    const TruthOptions& o = options().truth;
    Evaluation e;
    e.times = o.times;
    std::vector<double>& mean = e.per_frame["vertex_error"];
    std::vector<double>& max = e.per_frame["vertex_error_max"];
    for (std::size_t k = 0; k < o.ground_truth.size(); ++k) {
      const Mesh truth = read_truth(o.ground_truth[k]);
      if (truth.num_vertices() != in.source->num_vertices())
        throw InputError("vertex_error: " + truth.name + " has " + std::to_string(truth.num_vertices()) +
                         " vertices, the source mesh " + std::to_string(in.source->num_vertices()) +
                         " (vertex_error compares vertex i with vertex i; use chamfer for other meshes)");
      const Points at = in.deformation->positions(in.source->vertices, o.times[k]);
      const Eigen::VectorXd d = (at - truth.vertices).rowwise().norm() / diagonal_of(truth);
      mean.push_back(d.mean());
      max.push_back(d.maxCoeff());
    }
    e.summary["vertex_error"] = mean_of(mean);
    e.summary["vertex_error_max"] = *std::max_element(max.begin(), max.end());
    return e;
  }
  static double mean_of(const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s / double(v.size());
  }
};

// ---- chamfer and hausdorff ---------------------------------------------------------------------------------

struct SampledOptions {
  TruthOptions truth;
  std::int64_t samples = 10000;
  int threads = 0;
};

/// Chamfer and Hausdorff share the sampling: one per frame and side, from the run's seed.
template <bool kHausdorff>
class SampledDistance final : public WithOptions<Metric, SampledOptions> {
  void declare(OptionSpecs<SampledOptions>& s) const override {
    declare_truth(s, &SampledOptions::truth, true);
    s.integer("samples", &SampledOptions::samples,
              "area-weighted surface samples per mesh and frame (drawn from the run's seed)")
        .at_least(1)
        .at_most(double(kMaxSamples));
    declare_threads(s, &SampledOptions::threads, "threads");
  }
  void check_options(SampledOptions& o, const Params& params) const override { check_truth(o.truth, params, true); }
  std::vector<std::string_view> needs() const override { return {port::deformation, port::source}; }

  Evaluation do_evaluate(const MetricInputs& in, Context& context) override {
    const SampledOptions& o = options();
    check_memory(2.0 * 3 * 8 * double(o.samples) * 3, kHausdorff ? "hausdorff" : "chamfer", "surface samples");
    const int threads = resolve_threads(o.threads, context);
    std::mt19937_64 rng(context.seed());
    Evaluation e;
    e.times = o.truth.times;
    std::vector<double> chamfer, squared, hausdorff;
    for (std::size_t k = 0; k < o.truth.ground_truth.size(); ++k) {
      const Mesh truth = read_truth(o.truth.ground_truth[k]);
      const Mesh frame = frame_at(in, o.truth.times[k]);
      const double diag = diagonal_of(truth);
      const Points a = surface_samples(frame, o.samples, rng), b = surface_samples(truth, o.samples, rng);
      const Eigen::VectorXd ab = nearest_distances(a, b, threads) / diag, ba = nearest_distances(b, a, threads) / diag;
      chamfer.push_back(0.5 * (ab.mean() + ba.mean()));
      squared.push_back(0.5 * (ab.squaredNorm() / double(ab.size()) + ba.squaredNorm() / double(ba.size())));
      hausdorff.push_back(std::max(ab.maxCoeff(), ba.maxCoeff()));
    }
    auto mean = [](const std::vector<double>& v) {
      double s = 0;
      for (double x : v) s += x;
      return s / double(v.size());
    };
    if (kHausdorff) {
      e.per_frame["hausdorff"] = hausdorff;
      e.summary["hausdorff"] = mean(hausdorff);
      e.summary["hausdorff_max"] = *std::max_element(hausdorff.begin(), hausdorff.end());
    } else {
      e.per_frame["chamfer"] = chamfer;
      e.per_frame["chamfer_squared"] = squared;
      e.summary["chamfer"] = mean(chamfer);
      e.summary["chamfer_squared"] = mean(squared);
    }
    return e;
  }
};

// ---- area_deviation ----------------------------------------------------------------------------------------

struct AreaOptions {
  int frames = 11;
  TruthOptions truth;
};

class AreaDeviation final : public WithOptions<Metric, AreaOptions> {
  void declare(OptionSpecs<AreaOptions>& s) const override {
    s.integer("frames", &AreaOptions::frames, "evenly spaced frames t = 0 … 1 whose surface areas are compared")
        .at_least(2)
        .at_most(double(kMaxFrames));
    declare_truth(s, &AreaOptions::truth, false);
  }
  void check_options(AreaOptions& o, const Params& params) const override { check_truth(o.truth, params, false); }
  std::vector<std::string_view> needs() const override { return {port::deformation, port::source}; }

  static double sigma_over_mean(const std::vector<double>& areas) {
    double mean = 0, var = 0;
    for (double a : areas) mean += a;
    mean /= double(areas.size());
    for (double a : areas) var += (a - mean) * (a - mean);
    var /= double(areas.size());
    if (!(mean > 0)) throw InputError("area_deviation: the frames have zero area");
    return std::sqrt(var) / mean;
  }

  Evaluation do_evaluate(const MetricInputs& in, Context&) override {
    const AreaOptions& o = options();
    Evaluation e;
    e.times = frame_times(o.frames);
    std::vector<double>& areas = e.per_frame["surface_area"];
    in.deformation->for_each_frame(in.source->vertices, o.frames, [&](Index, double, const Points& positions) {
      areas.push_back(surface_area(moved(*in.source, positions)));
    });
    e.summary["area_deviation"] = sigma_over_mean(areas);
    if (!o.truth.ground_truth.empty()) {
      std::vector<double> truth;
      for (const fs::path& p : o.truth.ground_truth) truth.push_back(surface_area(read_truth(p)));
      if (truth.size() >= 2) e.summary["truth_area_deviation"] = sigma_over_mean(truth);
    }
    return e;
  }
};

// ---- correspondence_error --------------------------------------------------------------------------------

/// At most this many ground-truth rows (a .vts file holds one vertex id per line).
constexpr std::int64_t kMaxTruthRows = 10'000'000;

struct CorrespondenceErrorOptions {
  fs::path source_truth, target_truth, target_symmetric_truth;
  bool one_based = true;
  std::vector<double> thresholds = {0, 0.025, 0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25};
  int threads = 0;
};

/// The vertex ids of a ground-truth file: one integer per line (blank lines skipped), `one_based` or zero-based.
std::vector<int> read_ids(const fs::path& path, bool one_based, const char* what) {
  const std::string text = read_whole_file(path, what, std::uintmax_t(kMaxTruthRows) * 12);
  std::vector<int> ids;
  std::size_t line = 1;
  for (std::size_t at = 0; at < text.size();) {
    const std::size_t end = std::min(text.find('\n', at), text.size());
    std::string row = text.substr(at, end - at);
    if (!row.empty() && row.back() == '\r') row.pop_back();
    const auto first = row.find_first_not_of(" \t"), last = row.find_last_not_of(" \t");
    if (first != std::string::npos) {
      const std::string token = row.substr(first, last - first + 1);
      long long v = 0;
      std::size_t used = 0;
      try {
        v = std::stoll(token, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != token.size() || v < (one_based ? 1 : 0) || v > std::numeric_limits<int>::max())
        throw InputError(path.string() + ":" + std::to_string(line) + ": '" + token + "' is not a " +
                         (one_based ? "one-based" : "zero-based") + " vertex id");
      ids.push_back(int(v - (one_based ? 1 : 0)));
    }
    at = end + 1, ++line;
  }
  if (ids.empty()) throw InputError(path.string() + ": no vertex ids");
  return ids;
}

class CorrespondenceError final : public WithOptions<Metric, CorrespondenceErrorOptions> {
  using O = CorrespondenceErrorOptions;
  void declare(OptionSpecs<O>& s) const override {
    s.path("source_truth", &O::source_truth, "ground-truth vertex ids on the source, one per line (e.g. a .vts file)")
        .required();
    s.path("target_truth", &O::target_truth,
           "the target's vertex ids of the same rows: row k of both files is one true pair")
        .required();
    s.path("target_symmetric_truth", &O::target_symmetric_truth,
           "optional: the target's left/right mirrored ids of the same rows (a .sym.vts): the flip share counts the "
           "rows matched closer to it than to the truth");
    s.boolean("one_based", &O::one_based, "the files' ids start at 1 (as .vts files), else at 0");
    s.real_list("thresholds", &O::thresholds,
                "errors (geodesic / √area of the target) at which the accuracy curve is read")
        .at_least(0);
    declare_threads(s, &O::threads, "threads");
  }
  void check_options(O& o, const Params& params) const override {
    for (const auto& [key, path] : {std::pair{"source_truth", &o.source_truth},
                                    {"target_truth", &o.target_truth},
                                    {"target_symmetric_truth", &o.target_symmetric_truth}})
      if (!path->empty())
        if (const std::string problem = regular_file_problem(*path, "ground-truth file"); !problem.empty())
          throw params.error(key, problem);
    if (o.thresholds.size() > 1000)
      throw params.error("thresholds", std::to_string(o.thresholds.size()) + " thresholds, at most 1000 are accepted");
  }
  std::vector<std::string_view> needs() const override { return {port::source, port::target, port::correspondences}; }

  Evaluation do_evaluate(const MetricInputs& in, Context& context) override {
    const O& o = options();
    const std::vector<int> src = read_ids(o.source_truth, o.one_based, "ground-truth file"),
                           dst = read_ids(o.target_truth, o.one_based, "ground-truth file");
    const bool symmetric = !o.target_symmetric_truth.empty();
    const std::vector<int> sym =
        symmetric ? read_ids(o.target_symmetric_truth, o.one_based, "ground-truth file") : std::vector<int>{};
    if (src.size() != dst.size() || (symmetric && sym.size() != dst.size()))
      throw InputError("correspondence_error: the ground-truth files have " + std::to_string(src.size()) + ", " +
                       std::to_string(dst.size()) + (symmetric ? ", " + std::to_string(sym.size()) : "") +
                       " rows (one true pair per row)");
    auto check = [](const std::vector<int>& ids, const Mesh& m, const fs::path& file) {
      for (int id : ids)
        if (id >= m.num_vertices())
          throw InputError("correspondence_error: " + file.string() + " names vertex " + std::to_string(id) +
                           " (zero-based) of a mesh with " + std::to_string(m.num_vertices()) + " vertices");
    };
    check(src, *in.source, o.source_truth), check(dst, *in.target, o.target_truth);
    if (symmetric) check(sym, *in.target, o.target_symmetric_truth);
    // The evaluated map: the first match of every source vertex (−1: none).
    std::vector<int> match(std::size_t(in.source->num_vertices()), -1);
    const Correspondences& c = *in.correspondences;
    for (Index i = c.size() - 1; i >= 0; --i) match[std::size_t(c.source[i])] = c.target[i];
    // Rows by their true (and mirrored) target vertex: one geodesic solve per distinct vertex gives their errors.
    std::vector<int> sources;
    for (const auto* ids : {&dst, &sym}) sources.insert(sources.end(), ids->begin(), ids->end());
    std::sort(sources.begin(), sources.end());
    sources.erase(std::unique(sources.begin(), sources.end()), sources.end());
    std::vector<std::vector<std::size_t>> rows_of(sources.size()), mirrored_rows_of(sources.size());
    auto slot = [&](int v) {
      return std::size_t(std::lower_bound(sources.begin(), sources.end(), v) - sources.begin());
    };
    for (std::size_t k = 0; k < dst.size(); ++k) {
      if (match[std::size_t(src[k])] < 0) continue;
      rows_of[slot(dst[k])].push_back(k);
      if (symmetric) mirrored_rows_of[slot(sym[k])].push_back(k);
    }
    const double scale = std::sqrt(surface_area(*in.target));
    if (!(scale > 0)) throw InputError("correspondence_error: the target has zero area");
    std::vector<double> error(dst.size(), -1), mirrored(dst.size(), -1);
    const geodesics::HeatTimes times = geodesics::heat_geodesics(
        *in.target, sources, resolve_threads(o.threads, context), [&](std::size_t s, const std::vector<double>& d) {
          for (std::size_t k : rows_of[s]) error[k] = d[std::size_t(match[std::size_t(src[k])])] / scale;
          for (std::size_t k : mirrored_rows_of[s]) mirrored[k] = d[std::size_t(match[std::size_t(src[k])])] / scale;
        });
    Evaluation e;
    double sum = 0, sum_mirrored = 0;
    std::size_t covered = 0, flipped = 0;
    std::vector<std::size_t> under(o.thresholds.size(), 0);
    for (std::size_t k = 0; k < dst.size(); ++k) {
      if (error[k] < 0) continue;
      ++covered, sum += error[k];
      for (std::size_t t = 0; t < o.thresholds.size(); ++t) under[t] += error[k] <= o.thresholds[t];
      if (symmetric) sum_mirrored += mirrored[k], flipped += mirrored[k] < error[k];
    }
    e.summary["coverage"] = double(covered) / double(dst.size());
    if (covered == 0) throw InputError("correspondence_error: no ground-truth row's source vertex is matched");
    e.summary["mean_error"] = sum / double(covered);
    for (std::size_t t = 0; t < o.thresholds.size(); ++t)
      e.summary["accuracy_at_" + format_number(o.thresholds[t], 6)] = double(under[t]) / double(covered);
    if (symmetric) {
      e.summary["mean_error_vs_symmetric"] = sum_mirrored / double(covered);
      e.summary["flip_share"] = double(flipped) / double(covered);
    }
    context.metric("geodesic_sources", double(sources.size()));
    context.metric("geodesic_seconds", times.seconds);
    return e;
  }
};

}  // namespace

}  // namespace twosq::plugins

TWOSQ_PLUGIN("metrics", "1.2.0", [](twosq::Registrar& r) {
  using namespace twosq::plugins;
  r.add<VertexError>("vertex_error", "mean distance of the moved source vertices to ground-truth frames");
  r.add<SampledDistance<false>>("chamfer", "Chamfer distance of area-weighted surface samples to ground truth");
  r.add<SampledDistance<true>>("hausdorff", "Hausdorff distance of area-weighted surface samples to ground truth");
  r.add<AreaDeviation>("area_deviation", "standard deviation of the surface area over the frames / their mean");
  r.add<CorrespondenceError>("correspondence_error",
                             "geodesic error / √area of matches against true vertex pairs, accuracy curve, flip share");
})
