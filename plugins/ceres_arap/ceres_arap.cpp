// `ceres_arap` deformer: as-rigid-as-possible deformation of S0 driven by the correspondences as soft,
// confidence-weighted targets that move in time: on straight lines, y_k(t) = (1 − t) p_{s_k} + t q_{t_k}, or
// (target_path: rigid) along the targets' best common rigid motion, interpolated rigidly (arap_system.hpp).
//
// Each solved frame minimises the ARAP energy plus the target energy (arap_system.hpp) by local/global
// iterations with a matrix factorised once per deformation (Anderson-accelerated by default), optionally refined
// by Ceres with a robust loss on the targets (ceres_refinement.hpp). Frames are solved in increasing t, each
// warm-started from the previous one; frame 0 is S0 itself (x = p, R = I is the exact minimiser at t = 0: every
// target then sits on its own vertex). The `frames` sequence is solved this way up to t = 1 in both modes.
//
// In-betweens (in_betweens):
// - arap_interpolation (default): the t = 1 pose (x¹, R¹) of that solve is interpolated as-rigidly-as-possible
//   (arap::ArapInterpolation: per-vertex rotations by log/exp, stretch linearly, one global solve per frame), so
//   a turning limb keeps its length. positions(t) is exact at every t (one back-substitution).
// - target_path: every in-between is the ARAP solve towards the moving targets, so the in-betweens follow
//   target_path (with linear targets, nearly the straight-line blend). Sequences are cached per frame count;
//   positions(t) interpolates linearly in time between the frames of the `frames` count (the one deform()
//   solves and reports metrics for): exact at t = 0, 1 and every k/(frames − 1).
// Points that are not S0's vertices move by the inverse-distance-weighted displacement of their `neighbours`
// nearest source vertices (twosq::VertexBlend: FLANN kd-tree, exact search).
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <optional>

#include "ceres_refinement.hpp"
#include "twosq/arap/arap_system.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"
#include "twosq/spatial/vertex_blend.hpp"

namespace twosq::plugins {

namespace {

using arap::ArapSystem;
using arap::FrameResult;
using arap::Rotations;

TWOSQ_ENUM(InBetweens, arap_interpolation, target_path);

struct Settings {
  arap::SolveOptions solve;
  bool refine = false;
  arap::RefineOptions refinement;
  InBetweens in_betweens = InBetweens::arap_interpolation;
  double interpolation_target_weight = arap::defaults::interpolation_target_weight;  // μ / λ
  int neighbours = 4;
  int frames = arap::defaults::frames;
};

/// One solved sequence: frames at t_k = k / (count − 1) and what each frame's solve reported.
struct Trajectory {
  std::vector<Points> frames;
  std::vector<FrameResult> results;  // results[k] for frame k (frame 0: all zero)
  std::vector<arap::RefineResult> refinements;
  int iterations = 0;  // local/global iterations over all frames
  double seconds = 0;
  Points end;  // the t = 1 pose and its rotations (kept for arap_interpolation)
  Rotations end_rotations;
};

class ArapDeformation final : public Deformation {
 public:
  ArapDeformation(std::shared_ptr<const ArapSystem> system, Settings settings)
      : system_(std::move(system)), settings_(settings) {}

  /// Called after each frame a solve computes: its index k (1 … frames − 1), the count and its result.
  using FrameProgress = std::function<void(int k, int frames, const FrameResult& result)>;

  /// The sequence of `count` frames (solved on first use, then cached; thread-safe). Under arap_interpolation,
  /// deform()'s `frames` solve up to t = 1, keeping only its end pose.
  std::shared_ptr<const Trajectory> solved(int count, const FrameProgress& progress = {}) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return solved_locked(count, progress);
  }

  bool interpolating() const { return settings_.in_betweens == InBetweens::arap_interpolation; }

  /// The interpolation of the end pose (built on first use). The caller holds mutex_.
  const arap::ArapInterpolation& interpolation_locked() const {
    if (!interpolation_) {
      const auto end = solved_locked(settings_.frames);
      interpolation_ = std::make_unique<arap::ArapInterpolation>(
          *system_, end->end, end->end_rotations, settings_.interpolation_target_weight, settings_.solve.threads);
    }
    return *interpolation_;
  }
  double interpolation_factorisation_seconds() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return interpolation_locked().factorisation_seconds();
  }

  /// Bytes the frames of a `count` sequence take when kept.
  double frame_bytes(int count) const { return double(count) * double(system_->num_vertices()) * 3 * sizeof(double); }

 private:
  std::shared_ptr<const Trajectory> solved_locked(int count, const FrameProgress& progress = {}) const {
    auto& slot = cache_[count];
    if (!slot) {
      if (interpolating() && count == settings_.frames)
        slot = solve(
            count, [](Index, const Points&) {}, progress);  // only the end pose is kept
      else
        slot = solve(count, nullptr, progress);
    }
    return slot;
  }

  /// Solves `count` frames in increasing t. With `sink`, each frame goes to it as soon as it is solved and the
  /// returned trajectory keeps none (streaming); without, it keeps them all. Either way it keeps the last
  /// frame's pose and rotations. The caller holds mutex_.
  std::shared_ptr<Trajectory> solve(int count, const std::function<void(Index, const Points&)>& sink,
                                    const FrameProgress& progress = {}) const {
    const auto start = std::chrono::steady_clock::now();
    auto out = std::make_shared<Trajectory>();
    const Index n = system_->num_vertices();
    Points x = system_->rest();
    Rotations R(std::size_t(n), Eigen::Matrix3d::Identity());
    auto keep = [&](Index k) {
      if (sink)
        sink(k, x);
      else
        out->frames.push_back(x);
    };
    keep(0);
    out->results.emplace_back();
    out->refinements.emplace_back();
    std::unique_ptr<arap::CeresRefinement> refinement;
    if (settings_.refine) refinement = std::make_unique<arap::CeresRefinement>(*system_, settings_.refinement);
    const std::vector<double> times = frame_times(count);
    for (std::size_t k = 1; k < times.size(); ++k) {
      FrameResult r = system_->solve_frame(times[k], x, R, settings_.solve);
      out->iterations += r.iterations;
      arap::RefineResult refined;
      if (refinement) {
        refined = refinement->refine(times[k], x, R);
        // Keep (x, R) consistent for the next frame's warm start: R = the local step of x.
        system_->fit_rotations(x, R, settings_.solve.threads);
        const int iterations = r.iterations;
        r = system_->energy(x, R, times[k]);
        r.iterations = iterations;
      }
      keep(Index(k));
      if (progress) progress(int(k), int(times.size()), r);
      out->results.push_back(r);
      out->refinements.push_back(refined);
    }
    out->end = std::move(x);
    out->end_rotations = std::move(R);
    out->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return out;
  }

  Points do_positions(const Points& points, double t) const override {
    if (interpolating()) {
      Points frame;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        frame = interpolation_locked().frame(t);
      }
      if (is_rest(points)) return frame;
      return points + blend_for(points).apply(frame - system_->rest());
    }
    const auto trajectory = solved(settings_.frames);
    const auto& f = trajectory->frames;
    double u = t * double(f.size() - 1);
    if (std::abs(u - std::round(u)) < 1e-9) u = std::round(u);  // t = k/(count−1) up to rounding: frame k exactly
    const std::size_t k = std::min(std::size_t(u), f.size() - 2);
    const double a = u - double(k);
    Points frame = a == 0 ? f[k] : (a == 1 ? f[k + 1] : Points((1 - a) * f[k] + a * f[k + 1]));
    if (is_rest(points)) return frame;
    return points + blend_for(points).apply(frame - system_->rest());
  }

  void do_for_each_frame(const Points& points, int frame_count, const FrameSink& sink) const override {
    const std::vector<double> times = frame_times(frame_count);
    std::optional<VertexBlend> blend;  // weights once, applied to every frame
    if (!is_rest(points)) blend.emplace(blend_for(points));
    auto emit = [&](Index k, const Points& x) {
      sink(k, times[std::size_t(k)], blend ? Points(points + blend->apply(x - system_->rest())) : x);
    };
    if (interpolating()) {  // each frame is one back-substitution: streamed, nothing kept
      for (Index k = 0; k < Index(times.size()); ++k) {
        Points frame;
        {
          std::lock_guard<std::mutex> lock(mutex_);
          frame = interpolation_locked().frame(times[std::size_t(k)]);
        }
        emit(k, frame);
      }
      return;
    }
    std::shared_ptr<const Trajectory> cached;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (auto it = cache_.find(frame_count); it != cache_.end()) cached = it->second;
    }
    // A count whose frames fit in a quarter of the memory budget (at most kCachedFrameBytes) is solved once and
    // kept; a longer one streams: each frame goes to the sink as it is solved, so memory stays at one frame.
    if (!cached && frame_bytes(frame_count) <= std::min(kCachedFrameBytes, double(memory_budget()) / 4))
      cached = solved(frame_count);
    if (cached) {
      for (std::size_t k = 0; k < cached->frames.size(); ++k) emit(Index(k), cached->frames[k]);
      return;
    }
    std::lock_guard<std::mutex> lock(mutex_);
    solve(frame_count, emit);
  }

  static constexpr double kCachedFrameBytes = 256e6;

  bool is_rest(const Points& points) const {
    return points.rows() == system_->num_vertices() && points == system_->rest();
  }

  VertexBlend blend_for(const Points& points) const {
    return VertexBlend(system_->rest(), points, settings_.neighbours, settings_.solve.threads);
  }

  std::shared_ptr<const ArapSystem> system_;
  Settings settings_;
  mutable std::mutex mutex_;
  mutable std::map<int, std::shared_ptr<const Trajectory>> cache_;
  mutable std::unique_ptr<arap::ArapInterpolation> interpolation_;
};

}  // namespace

TWOSQ_ENUM(Refinement, none, ceres);
TWOSQ_ENUM(Acceleration, anderson, none);

struct CeresArapOptions {
  int iterations = arap::defaults::iterations;
  double constraint_weight = arap::defaults::constraint_weight;
  arap::Weighting weights = arap::Weighting::cotangent;
  arap::TargetPath target_path = arap::TargetPath::linear;
  InBetweens in_betweens = InBetweens::arap_interpolation;
  double interpolation_target_weight = arap::defaults::interpolation_target_weight;
  Refinement refine = Refinement::none;
  arap::RobustLoss robust_loss = arap::RobustLoss::cauchy;
  double robust_scale = 1;
  int ceres_iterations = 50;
  arap::CeresLinearSolver ceres_linear_solver = arap::CeresLinearSolver::iterative_schur;
  Acceleration acceleration = Acceleration::anderson;
  double tolerance = arap::defaults::tolerance;
  int neighbours = 4;
  int frames = arap::defaults::frames;
};

/// What deform() reports about the solve of its `frames` sequence.
struct ArapSummary {
  double factorisation_seconds = 0, factor_nonzeros = 0, lambda = 0, matched_vertices = 0, unpinned_vertices = 0;
  double solve_seconds = 0, iterations = 0, mean_iterations_per_frame = 0;
  double final_energy = 0, final_arap_energy = 0, final_constraint_energy = 0, final_relative_arap_energy = 0;
  template <class F>
  void visit(F&& f) const {
    f("factorisation_seconds", factorisation_seconds), f("factor_nonzeros", factor_nonzeros), f("lambda", lambda);
    f("matched_vertices", matched_vertices), f("unpinned_vertices", unpinned_vertices);
    f("solve_seconds", solve_seconds), f("iterations", iterations);
    f("mean_iterations_per_frame", mean_iterations_per_frame);
    f("final_energy", final_energy), f("final_arap_energy", final_arap_energy);
    f("final_constraint_energy", final_constraint_energy);
    f("final_relative_arap_energy", final_relative_arap_energy);
  }
};

class CeresArap final : public WithOptions<Deformer, CeresArapOptions> {
 private:
  using O = CeresArapOptions;
  void declare(OptionSpecs<O>& s) const override {
    s.integer("iterations", &O::iterations, "local/global iterations per frame (at most: see tolerance)")
        .at_least(1)
        .at_most(10000);
    s.real("constraint_weight", &O::constraint_weight,
           "λ relative to the Laplacian scale: λ = constraint_weight · mean(2 L_ii), so 1 makes a confidence-1 "
           "target as stiff as all ARAP springs of an average vertex together (>= 100: nearly hard handles; "
           "<= 1 for refine: ceres to reject outliers)")
        .greater_than(0)
        .at_most(1e9);
    s.choice("weights", &O::weights,
             "ARAP edge weights: ½(cot α + cot β) with each cot clamped to [0, cot 1°] and the edge to >= 1e-3, or 1");
    s.choice("target_path", &O::target_path,
             "how a target moves in time: straight line (1-t) p + t q, or the best rigid motion of all targets "
             "interpolated rigidly (slerp) plus a straight line of the rest (a turned target stays unshrunk)");
    s.choice("in_betweens", &O::in_betweens,
             "how the frames between t = 0 and 1 are made: arap_interpolation = solve t = 1, then interpolate every "
             "vertex's rotation (log/exp) and stretch (linearly) with one global solve per frame (a turning limb "
             "keeps its length); target_path = solve every frame towards the targets moving along target_path");
    s.real("interpolation_target_weight", &O::interpolation_target_weight,
           "arap_interpolation: stiffness of the in-betweens' targets (the matched vertices on the rigid path from "
           "rest to the t = 1 pose) relative to constraint_weight; small values leave the form to the interpolated "
           "edges and use the targets to place the shape")
        .greater_than(0)
        .at_most(1e6);
    s.choice("refine", &O::refine,
             "after each frame's local/global solve: nothing, or a Ceres (Levenberg-Marquardt) refinement with "
             "robust_loss on the targets (for correspondences with gross outliers)");
    s.choice("robust_loss", &O::robust_loss, "loss on the target residuals in the Ceres refinement (refine: ceres)");
    s.real("robust_scale", &O::robust_scale,
           "threshold of robust_loss on a target's distance, in mean edge lengths of S0")
        .greater_than(0)
        .at_most(1e6);
    s.integer("ceres_iterations", &O::ceres_iterations,
              "Levenberg-Marquardt iterations per frame of the Ceres refinement (at most)")
        .at_least(1)
        .at_most(10000);
    s.choice("ceres_linear_solver", &O::ceres_linear_solver,
             "Ceres linear solver (Schur variants eliminate the rotations first; iterative_schur was 10-15x faster "
             "than the direct ones at the same result)");
    s.choice("acceleration", &O::acceleration,
             "Anderson acceleration of the local/global iterations (depth 5, kept only when it lowers the energy; "
             "Peng et al. 2018), or none (plain Sorkine & Alexa)");
    s.real("tolerance", &O::tolerance,
           "stop a frame early when the energy decreases by less than this fraction in one iteration (0: never)")
        .at_least(0)
        .less_than(1);
    s.integer("neighbours", &O::neighbours,
              "source vertices whose displacements move a point that is not a source vertex")
        .at_least(1)
        .at_most(64);
    s.integer("frames", &O::frames,
              "frames solved by deform() on the way to t = 1 (metrics). target_path: positions(t) interpolates "
              "them in time, trajectory() solves and caches any other count on demand; arap_interpolation: every "
              "t is interpolated from their end pose")
        .at_least(2)
        .at_most(100000);
  }

  void check_options(O& o, const Params& params) const override {
    for (const char* name : {"robust_loss", "robust_scale", "ceres_iterations", "ceres_linear_solver"})
      if (o.refine != Refinement::ceres && params.is_set(name))
        throw params.error(name, std::string(name) + " has no effect unless refine: ceres");
    if (o.in_betweens != InBetweens::arap_interpolation && params.is_set("interpolation_target_weight"))
      throw params.error("interpolation_target_weight",
                         "interpolation_target_weight has no effect unless in_betweens: arap_interpolation");
  }

  Settings settings(const Mesh& source, int threads) const {
    const O& o = options();
    Settings s;
    s.solve.iterations = o.iterations;
    s.solve.tolerance = o.tolerance;
    s.solve.anderson_depth = o.acceleration == Acceleration::anderson ? arap::defaults::anderson_depth : 0;
    s.solve.threads = threads;
    s.refine = o.refine == Refinement::ceres;
    s.refinement.loss = o.robust_loss;
    s.refinement.max_iterations = o.ceres_iterations;
    s.refinement.function_tolerance = std::max(o.tolerance, 1e-12);
    s.refinement.linear_solver = o.ceres_linear_solver;
    s.refinement.threads = threads;
    s.refinement.scale = o.robust_scale * mean_edge_length(source);
    s.in_betweens = o.in_betweens;
    s.interpolation_target_weight = o.interpolation_target_weight;
    s.neighbours = o.neighbours;
    s.frames = o.frames;
    return s;
  }

  std::shared_ptr<const Deformation> do_deform(const Mesh& source, const Mesh& target, const Correspondences& c,
                                               Context& context) override {
    const O& o = options();
    auto system =
        std::make_shared<const ArapSystem>(source, target.vertices, c, o.weights, o.constraint_weight, o.target_path);
    const Settings settings = this->settings(source, resolve_threads(0, context));
    auto deformation = std::make_shared<ArapDeformation>(system, settings);
    if (settings.in_betweens == InBetweens::target_path)
      check_memory(deformation->frame_bytes(settings.frames), "ceres_arap",
                   "keeping " + std::to_string(settings.frames) + " frames of " +
                       std::to_string(source.num_vertices()) + " vertices",
                   "; lower `frames` (positions(t) interpolates between them; exporters stream any count)");

    // Solve the `frames` sequence now: positions(t) interpolates it, and it gives the metrics.
    const auto trajectory = deformation->solved(settings.frames, [&](int k, int frames, const FrameResult& r) {
      context.progress("frames", k, frames - 1, std::to_string(r.iterations) + " iterations");
    });
    const FrameResult& last = trajectory->results.back();
    ArapSummary summary;
    summary.factorisation_seconds = system->factorisation_seconds();
    summary.factor_nonzeros = double(system->factor_nonzeros());
    summary.lambda = system->lambda();
    summary.matched_vertices = double(system->matched_vertices());
    summary.unpinned_vertices = double(system->unpinned_vertices());
    summary.solve_seconds = trajectory->seconds;
    summary.iterations = double(trajectory->iterations);
    summary.mean_iterations_per_frame = double(trajectory->iterations) / double(settings.frames - 1);
    summary.final_energy = last.energy;
    summary.final_arap_energy = last.arap_energy;
    summary.final_constraint_energy = last.constraint_energy;
    summary.final_relative_arap_energy = last.arap_energy / std::max(system->energy_scale(), 1e-300);
    context.report(summary);
    if (settings.refine) {
      double seconds = 0, iterations = 0;
      for (const auto& r : trajectory->refinements) seconds += r.seconds, iterations += r.iterations;
      context.metric("ceres_seconds", seconds);
      context.metric("ceres_iterations", iterations);
      context.metric("ceres_final_cost", trajectory->refinements.back().final_cost);
    }
    if (system->unpinned_vertices() > 0)
      context.log("ceres_arap: " + std::to_string(system->unpinned_components()) + " connected component(s) (" +
                  std::to_string(system->unpinned_vertices()) +
                  " vertices) have no correspondence with positive confidence and stay at their rest position");
    context.log("ceres_arap: " + std::to_string(settings.frames) + " frames in " +
                format_number(trajectory->seconds, 4) + " s (factorisation " +
                format_number(system->factorisation_seconds(), 4) + " s, " + std::to_string(trajectory->iterations) +
                " local/global iterations), final energy " + format_number(last.energy, 4));
    if (settings.in_betweens == InBetweens::arap_interpolation) {
      // Built now, so that a bad end pose fails here and the first frame costs one back-substitution.
      const double seconds = deformation->interpolation_factorisation_seconds();
      context.metric("interpolation_factorisation_seconds", seconds);
      context.log("ceres_arap: in-betweens by ARAP interpolation of the t = 1 pose (factorisation " +
                  format_number(seconds, 4) + " s)");
    }
    return deformation;
  }
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("ceres_arap", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::CeresArap>(
      "ceres_arap",
      "as-rigid-as-possible deformation towards soft, confidence-weighted targets (local/global, prefactored; "
      "optional robust Ceres refinement)");
})
