// `velocity_mlp` deformer (TwoSquared §3.3–3.4): a velocity MLP V(x, t) trained on the two keyframes with the
// paper's six losses and integrated by forward Euler. The returned Deformation evaluates the trained field:
// any frame count (Δt = 1/T′ on the same continuous field), any points given in S0's frame — e.g. a
// full-resolution textured mesh while training saw a decimated one — since the field is defined in space,
// not on vertices. Presets: `cpu` (4×64, sized for a CPU; the Jacobian terms on 64 rows of each half of the batch)
// and `paper` (8×256, every row).
//
// init: arap_interpolation (beyond the paper, off by default) starts the field from the ARAP interpolation's
// trajectory of the source vertices (the ceres_arap solver with its defaults: the t = 1 pose in 10 frames, then
// rotations and stretch interpolated; arap_system.hpp), fitted for init_steps steps (velocity::fit_trajectory), and
// then trains it with the six losses as usual.
#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <tuple>

#include "twosq/arap/arap_system.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"
#include "twosq/velocity/training_data.hpp"
#include "twosq/velocity/velocity_field.hpp"

namespace twosq::plugins {

namespace {

namespace vf = twosq::velocity;

using Frame = vf::TrainingFrame;

/// LibTorch's own build-time BLAS entry from torch::show_config() ("generic" on Debian: whatever provides
/// libblas.so.3 at run time, which blas_in_use() then names).
std::string torch_blas_info() {
  const std::string config = torch::show_config();
  const auto at = config.find("BLAS_INFO=");
  if (at == std::string::npos) return "not reported";
  const auto end = config.find_first_of(", \n", at);
  return config.substr(at + 10, end == std::string::npos ? std::string::npos : end - at - 10);
}

/// Which BLAS serves LibTorch's GEMMs in this process (OpenBLAS is 2.5–4× faster here than the reference BLAS or
/// ATLAS).
std::string blas_in_use() {
  using Config = char* (*)();
  if (auto f = reinterpret_cast<Config>(dlsym(RTLD_DEFAULT, "openblas_get_config")))
    return std::string("OpenBLAS ") + f();
  Dl_info info{};
  if (void* s = dlsym(RTLD_DEFAULT, "sgemm_"); s && dladdr(s, &info) && info.dli_fname)
    return std::string("sgemm_ from ") + info.dli_fname;
  return "unknown";
}

class VelocityDeformation final : public Deformation {
 public:
  VelocityDeformation(vf::VelocityField field, Frame frame, int euler_steps, int threads)
      : field_(std::move(field)), frame_(frame), euler_steps_(euler_steps), threads_(threads) {}

 private:
  // Forward Euler (velocity::integrate) from t = 0 in `steps` steps of Δt = t_end / steps, handing the positions
  // every `every` steps to `record(r, positions)` (r = 0 first: the points themselves), in S0's frame.
  void integrate(const Points& points, double t_end, int steps, int every,
                 const std::function<void(Index, const Points&)>& record) const {
    std::lock_guard<std::mutex> lock(mutex_);  // one LibTorch evaluation at a time on this module
    vf::integrate(field_, frame_.to_training(points), t_end, steps, every, threads_,
                  [&](int r, const vf::RowPoints& p) { record(r, r == 0 ? points : frame_.from_training(p)); });
  }

  Points do_positions(const Points& points, double t) const override {
    if (t == 0) return points;
    // As many steps as training used over [0, 1], scaled to [0, t] (at least one).
    const int steps = std::max(1, int(std::ceil(t * euler_steps_ - 1e-9)));
    Points end;
    integrate(points, t, steps, steps, [&](Index, const Points& p) { end = p; });
    return end;
  }

  void do_for_each_frame(const Points& points, int frame_count, const FrameSink& sink) const override {
    // One Euler step per frame interval (Δt = 1/T′, T′ = frame_count − 1), subdivided so the whole path takes at
    // least the training's T steps: a coarse T′ would otherwise change where the field's integral ends.
    const int intervals = frame_count - 1;
    const int sub = std::max(1, int(std::ceil(double(euler_steps_) / double(intervals))));
    const std::vector<double> times = frame_times(frame_count);
    integrate(points, 1.0, intervals * sub, sub, [&](Index k, const Points& p) { sink(k, times[std::size_t(k)], p); });
  }

  mutable vf::VelocityField field_;
  Frame frame_;
  int euler_steps_, threads_;
  mutable std::mutex mutex_;
};

TWOSQ_ENUM(Preset, cpu, paper);
TWOSQ_ENUM(Init, none, arap_interpolation);

/// The ARAP interpolation's positions of the source vertices at t = k/T, k = 0 … T, in the training frame: the
/// t = 1 pose solved as ceres_arap does by default (cotangent weights, constraint_weight 1, straight-line targets
/// over 10 frames, 10 Anderson-accelerated local/global iterations per frame, tolerance 1e-6), then interpolated
/// (interpolation_target_weight 1e-4).
std::vector<vf::RowPoints> arap_trajectory(const Mesh& source, const Mesh& target, const Correspondences& c,
                                           const Frame& frame, int T, int threads) {
  namespace d = arap::defaults;
  const arap::ArapSystem system(source, target.vertices, c, arap::Weighting::cotangent, d::constraint_weight);
  arap::SolveOptions solve;
  solve.iterations = d::iterations;
  solve.tolerance = d::tolerance;
  solve.anderson_depth = d::anderson_depth;
  solve.threads = threads;
  Points x = system.rest();
  arap::Rotations R(std::size_t(system.num_vertices()), Eigen::Matrix3d::Identity());
  const std::vector<double> times = frame_times(d::frames);
  for (std::size_t k = 1; k < times.size(); ++k) system.solve_frame(times[k], x, R, solve);
  const arap::ArapInterpolation interpolation(system, x, R, d::interpolation_target_weight, threads);
  std::vector<vf::RowPoints> out;
  for (int k = 0; k <= T; ++k) out.push_back(frame.to_training(interpolation.frame(double(k) / T)));
  return out;
}

struct PresetSizes {
  int width, depth, steps, batch, jacobian_batch;  // jacobian_batch 0: the whole batch
  double smoothness, distortion;                   // L_v's and L_d's weights
  double learning_rate;
  int decay_every;
};
// cpu: 4×64, batch 512. A step's cost is its GEMMs' (twosq_bench_velocity --speed): a row carrying the Jacobian costs
// 12 forward passes of the network (the forward, 3 VJPs, the backward of both), any other row 3, so 64 Jacobian rows of
// 512 (per half) take a step from 12 to about 4.5 forward-equivalents per row. With the Jacobian on fewer rows the
// J-terms' gradient is noisier; a higher learning rate halved every 500 steps lands in 1400 steps where the constant
// 5e-4 took 2000 (fidelity bench: README, velocity_mlp). 4×128 at batch 1024 costs 358 ms/step with every row's
// Jacobian. Its L_v and L_d weights are lower than 4Deform's (measured on the flamingo's flap, frames 2 → 6, true
// matches, 2000 steps; end = mean vertex error of the last frame, mid = of the midpoint against the true frame 4, both
// relative to the diagonal; linear interpolation's mid: 3.13 %): 4Deform's L_v 20 and L_d 30 end 8.8 % and mid 5.3 %;
// L_d 0: 2.0 % / 3.0 %; L_d 3: 4.4 % / 3.7 %; L_d 0.1 and L_v 2: 1.0 % / 2.3 %; L_d 0 and L_v 2: 0.77 % / 2.1 %; L_d 0
// and L_v 0.5: 0.61 % / 1.5 %; L_d 0 and L_v 0.1: 0.61 % / 1.3 %. L_d (the squared second invariant of the strain rate,
// quartic in ∇V) holds back any fast non-rigid motion, and L_v (= ‖V‖² for a ReLU field: a kinetic energy) shortens the
// path against L_m. Width 128, a faster decay of the 5e-4 learning rate (every 500 of 2000 steps) or L_s 0 did not
// help. paper: 8×256 as 4Deform, batch 8192, 20000 steps (a GPU's budget), 4Deform's weights.
constexpr PresetSizes kCpu{64, 4, 1400, 512, 64, 0.5, 0.0, 1e-3, 500};
constexpr PresetSizes kPaper{256, 8, 20000, 8192, 0, 20.0, 30.0, 5e-4, 2000};

/// The training options with the preset-controlled sizes at 0 ("the preset's").
vf::TrainOptions preset_controlled() {
  vf::TrainOptions o;
  o.network.width = o.network.depth = o.steps = o.batch_size = 0;
  return o;
}

struct VelocityMlpOptions {
  Preset preset = Preset::cpu;
  vf::TrainOptions train = preset_controlled();
  int samples = 10000;
  ScaleGuard scale_guard;
  Init init = Init::none;
  int init_steps = 1000;
  bool save_field = true;
  std::filesystem::path field;
  int threads = 1;
};

class VelocityMlp final : public WithOptions<Deformer, VelocityMlpOptions> {
 private:
  using O = VelocityMlpOptions;
  using T = vf::TrainOptions;
  using W = vf::LossWeights;
  void declare(OptionSpecs<O>& s) const override {
    s.choice(
        "preset", &O::preset,
        "defaults for width, depth, steps, batch_size, jacobian_batch_size, smoothness_weight, distortion_weight, "
        "learning_rate and decay_every: cpu = 4×64, 1400 steps, batch 512 of which 64 carry the Jacobian, L_v 0.5, "
        "L_d 0, learning rate 1e-3 halved every 500 steps (sized for a CPU); paper = 8×256, 20000 steps, batch 8192 "
        "all carrying the Jacobian, L_v 20, L_d 30, 5e-4 halved every 2000 (the paper's network and 4Deform's "
        "weights, meant for a GPU)");
    OptionSpecs<T> t = s.group(&O::train);
    OptionSpecs<vf::NetworkOptions> n = t.group(&T::network);
    n.integer("width", &vf::NetworkOptions::width, "hidden width (0: the preset's)").at_least(0).at_most(4096);
    n.integer("depth", &vf::NetworkOptions::depth, "hidden layers (0: the preset's)").at_least(0).at_most(64);
    n.choice("activation", &vf::NetworkOptions::activation, "hidden activation (softplus: softplus(100x)/100)");
    n.integer("frequencies", &vf::NetworkOptions::frequencies,
              "Fourier features: sin(2ᵏπx), cos(2ᵏπx) of each coordinate of the training frame (extent 1) for "
              "k < frequencies appended to the input (x, t) of the first and the skip layer (beyond the paper); 0: "
              "the plain input (the paper)")
        .at_least(0)
        .at_most(10);
    n.boolean("skip", &vf::NetworkOptions::skip,
              "concatenate the input (x, t) into the middle hidden layer (divided by √2)");
    t.integer("euler_steps", &T::euler_steps, "T: forward Euler steps over [0, 1] in training (Δt = 1/T)")
        .at_least(1)
        .at_most(1000);
    t.integer("steps", &T::steps, "optimiser steps (0: the preset's)").at_least(0).at_most(10'000'000);
    t.integer("batch_size", &T::batch_size,
              "points per step (0: the preset's); a step's memory is estimated before training and refused above "
              "the budget")
        .at_least(0)
        .at_most(1 << 20);
    t.integer("jacobian_batch_size", &T::jacobian_batch_size,
              "of the batch_size source points and as many matched points, how many carry the Jacobian ∇V: L_s, "
              "L_n and L_d (and a softplus field's L_v) are means over those, the other terms over the whole batch "
              "(0: the preset's, cpu 64, paper the whole batch; at most batch_size)")
        .at_least(0)
        .at_most(1 << 20);
    s.integer("samples", &O::samples, "surface samples per keyframe, added to its vertices (paper: k = 10,000)")
        .at_least(0)
        .at_most(10'000'000);
    t.real("learning_rate", &T::learning_rate, "Adam learning rate (unset: the preset's, cpu 1e-3, paper 5e-4)")
        .greater_than(0);
    t.integer("decay_every", &T::decay_every,
              "multiply the learning rate by decay_factor every this many steps (unset: the preset's, cpu 500, paper "
              "2000)")
        .at_least(1);
    t.real("decay_factor", &T::decay_factor, "learning-rate factor per decay").greater_than(0).at_most(1);
    t.real("min_learning_rate", &T::min_learning_rate, "learning-rate floor").greater_than(0);
    t.integer("warmup_steps", &T::warmup_steps, "steps with only the matching and smoothness terms").at_least(0);
    t.choice("chamfer_search", &T::chamfer_search,
             "L_o's nearest points: kdtree = every batch point's nearest of all of P1 (a k-d tree built once) and "
             "the batch point nearest to each of as many P1 samples; sampled = a dense batch × 4·batch distance "
             "matrix to random P1 samples (O(batch²))");
    OptionSpecs<W> w = t.group(&T::weights);
    w.real("smoothness_weight", &W::smoothness,
           "L_v: ‖(I − αΔ)V‖² (unset: the preset's, cpu 0.5, paper 20 = 4Deform's laplacian)")
        .at_least(0);
    w.real("alpha", &W::alpha, "α of L_v").at_least(0);
    w.choice("laplacian", &W::laplacian,
             "ΔV for L_v: Hutchinson's unbiased estimate (3 extra backward passes) or exact autograd (9)");
    w.real("chamfer_weight", &W::chamfer, "L_o: Chamfer overlap of the advected P0 with P1").at_least(0);
    w.real("normal_weight", &W::normal,
           "L_n: normals transported by F⁻ᵀ against the target's at matched points (4Deform: 30–100; 1 here: "
           "matched normals on coarse meshes differ by ~18° even for near-exact matches, and at 30 the term "
           "dominated and doubled the end error on the bull example)")
        .at_least(0);
    w.real("stretching_weight", &W::stretching, "L_s: ‖Pᵀ(FᵀF − I)P‖_F, P = I − nnᵀ (4Deform: 0.7)").at_least(0);
    w.real("match_weight", &W::match, "L_m: confidence-weighted ‖x_T − y‖² on the correspondences (4Deform: 100–200)")
        .at_least(0);
    w.real("distortion_weight", &W::distortion,
           "L_d: (½ tr D² − ⅙ (tr D)²)², D = sym ∇V (unset: the preset's, cpu 0, paper 30; 4Deform: 20–100)")
        .at_least(0);
    t.real("max_skipped_fraction", &T::max_skipped_fraction,
           "abort when more than this fraction of steps had a NaN loss or gradient")
        .at_least(0)
        .at_most(1);
    declare_scale_guard(s, &O::scale_guard);
    s.choice("init", &O::init,
             "where training starts: none = a freshly initialised network (the paper); arap_interpolation = a field "
             "first fitted to the ARAP interpolation's trajectory of the source vertices (ceres_arap's defaults; "
             "beyond the paper), then trained with the six losses");
    s.integer("init_steps", &O::init_steps,
              "init: arap_interpolation: Adam steps fitting V(x_k, k/T) to the trajectory's Euler velocities, "
              "batch_size vertices per time step")
        .at_least(1)
        .at_most(1'000'000);
    s.boolean("save_field", &O::save_field,
              "write the trained field (weights, network shape, normalisation) to field.pt in the node's run "
              "directory, so a sequence can be re-rendered at another frame count without retraining (param field)");
    s.path("field", &O::field,
           "load a field saved by save_field instead of training (e.g. runs/x/deform/field.pt); the network shape "
           "and normalisation come from the file, the training params are ignored");
    declare_threads(s, &O::threads,
                    "LibTorch threads. 1 by default: at the cpu preset's sizes (4×64, batch 512) the products are too "
                    "small for more threads to pay (see README, velocity_mlp); the paper preset's larger GEMMs do "
                    "gain from more");
  }

  void check_options(O& o, const Params& p) const override {
    const PresetSizes preset = o.preset == Preset::paper ? kPaper : kCpu;
    auto or_preset = [](int& value, int fallback) {
      if (value == 0) value = fallback;
    };
    or_preset(o.train.network.width, preset.width);
    or_preset(o.train.network.depth, preset.depth);
    or_preset(o.train.steps, preset.steps);
    or_preset(o.train.batch_size, preset.batch);
    or_preset(o.train.jacobian_batch_size,
              preset.jacobian_batch > 0 ? std::min(preset.jacobian_batch, o.train.batch_size) : o.train.batch_size);
    if (o.train.jacobian_batch_size > o.train.batch_size)
      throw p.error("jacobian_batch_size", "jacobian_batch_size = " + std::to_string(o.train.jacobian_batch_size) +
                                               " exceeds batch_size = " + std::to_string(o.train.batch_size));
    if (!p.is_set("smoothness_weight")) o.train.weights.smoothness = preset.smoothness;
    if (!p.is_set("distortion_weight")) o.train.weights.distortion = preset.distortion;
    if (!p.is_set("learning_rate")) o.train.learning_rate = preset.learning_rate;
    if (!p.is_set("decay_every")) o.train.decay_every = preset.decay_every;
    if (o.init == Init::none && p.is_set("init_steps"))
      throw p.error("init_steps", "init_steps has no effect unless init: arap_interpolation");
    if (o.train.min_learning_rate > o.train.learning_rate)
      throw p.error("min_learning_rate", "min_learning_rate = " + format_number(o.train.min_learning_rate, 4) +
                                             " exceeds learning_rate = " + format_number(o.train.learning_rate, 4));
  }

  std::shared_ptr<const Deformation> do_deform(const Mesh& source, const Mesh& target,
                                               const Correspondences& correspondences, Context& context) override {
    const O& opts = options();
    opts.scale_guard.check(source, target, "velocity_mlp");
    vf::TrainOptions o = opts.train;
    o.threads = resolve_threads(opts.threads, context);
    if (!opts.field.empty()) {
      auto [field, frame, euler_steps] = load_field(opts.field);
      context.log("velocity_mlp: loaded the trained field " + opts.field.string() + " (" +
                  std::to_string(field->options().depth) + "×" + std::to_string(field->options().width) + ", " +
                  std::to_string(field->options().frequencies) + " Fourier bands, T = " + std::to_string(euler_steps) +
                  "); no training");
      return std::make_shared<VelocityDeformation>(field, frame, euler_steps, o.threads);
    }
    o.seed = context.seed();
    torch::set_num_threads(o.threads);
    context.log("velocity_mlp: LibTorch " + std::string(TORCH_VERSION) + ", " + std::to_string(o.threads) +
                " threads, show_config BLAS_INFO=" + torch_blas_info() + ", BLAS: " + blas_in_use());

    // One similarity for both keyframes: the union's bounding box centred at 0, its largest extent 1.
    const Frame frame = vf::training_frame(source, target);
    const vf::TrainingData data = vf::training_data(source, target, correspondences, frame, opts.samples, o.seed);
    const Index m = correspondences.size();
    const double confident = double(correspondences.confidence.sum());
    if (m < 10 || confident < 1e-6)
      context.log("velocity_mlp: warning: only " + std::to_string(m) + " correspondences (total confidence " +
                  format_number(confident, 4) +
                  "): L_m barely constrains the field; the result leans on L_o and the regularisers");

    check_memory(step_bytes(o, data.target_points.rows()), "velocity_mlp",
                 "a training step at batch_size " + std::to_string(o.batch_size) + " (width " +
                     std::to_string(o.network.width) + ", depth " + std::to_string(o.network.depth) + ", " +
                     std::to_string(o.euler_steps) + " Euler steps, " + std::to_string(data.target_points.rows()) +
                     " target points)",
                 "; lower batch_size, width or depth");

    if (opts.init == Init::arap_interpolation)
      check_memory(init_bytes(o.euler_steps, source), "velocity_mlp",
                   "init: arap_interpolation (the ARAP system of " + std::to_string(source.num_vertices()) +
                       " vertices and their trajectory over " + std::to_string(o.euler_steps) + " Euler steps)",
                   "; lower euler_steps or decimate the source");

    vf::TrainReport report;
    vf::VelocityField field{nullptr};
    try {
      if (opts.init == Init::arap_interpolation) {
        const auto t0 = std::chrono::steady_clock::now();
        const auto trajectory = arap_trajectory(source, target, correspondences, frame, o.euler_steps, o.threads);
        const double arap_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        vf::TrainReport fit;
        field = vf::fit_trajectory(trajectory, o, opts.init_steps, &fit);
        const double relative = fit.final_terms.back().second;
        context.log("velocity_mlp: init from the ARAP interpolation (" + format_number(arap_seconds, 3) +
                    " s), fitted in " + std::to_string(fit.steps) + " steps (" + format_number(fit.seconds, 3) +
                    " s), relative velocity misfit " + format_number(relative, 3));
        context.metric("init_arap_seconds", arap_seconds);
        context.metric("init_fit_seconds", fit.seconds);
        context.metric("init_relative_misfit", relative);
      }
      field = vf::train(
          data, o, &report,
          [&](int step, double loss) {
            context.progress("training steps", step, o.steps, "loss " + format_number(loss, 4));
            if (step % 500 == 0)
              context.log("velocity_mlp: step " + std::to_string(step) + ", loss " + format_number(loss, 4));
          },
          field);
    } catch (const Error&) {
      throw;  // e.g. the ARAP system's InputError for correspondences without confidence
    } catch (const std::runtime_error& e) {
      throw RunError(std::string("velocity_mlp: ") + e.what());
    }
    context.log("velocity_mlp: " + std::to_string(o.network.depth) + "×" + std::to_string(o.network.width) +
                (o.network.frequencies > 0 ? ", " + std::to_string(o.network.frequencies) + " Fourier bands" : "") +
                " (" + to_string(opts.preset) + " preset), " + std::to_string(report.steps) + " steps in " +
                format_number(report.seconds, 3) + " s (" +
                format_number(1e3 * report.seconds / std::max(1, report.steps), 3) + " ms/step), " +
                std::to_string(report.skipped_steps) + " skipped, final loss " + format_number(report.final_loss, 4));
    context.metric("train_seconds", report.seconds);
    context.metric("train_steps", report.steps);
    context.metric("skipped_steps", report.skipped_steps);
    context.metric("final_loss", report.final_loss);
    for (const auto& [name, value] : report.final_terms) context.metric("loss_" + name, value);
    if (opts.save_field && !context.output_dir().empty()) {
      const auto path = context.output_dir() / "field.pt";
      save_field(field, frame, o.euler_steps, path);
      context.log("velocity_mlp: saved the trained field to " + path.string());
    }
    return std::make_shared<VelocityDeformation>(field, frame, o.euler_steps, o.threads);
  }

  /// Memory one training step takes, fitted to peak RSS measured on the bull example (batch 512–8192, width
  /// 64–256, depth 4–8, T = 5; within 10 %): activations and the autograd graph of the Jacobian and Laplacian
  /// terms through T Euler steps (~52 B per point, unit, layer and step) and, for chamfer_search: sampled, the
  /// Chamfer matrices of the batch against the target points (~8.3 B per pair) and against itself (~21.6 B per
  /// pair). The k-d tree search holds no matrix: its pairs are O(batch). Every row is counted as carrying the
  /// Jacobian (as all did when this was fitted): with jacobian_batch_size below batch_size it is an upper bound.
  static double step_bytes(const vf::TrainOptions& o, Index target_points) {
    const double b = o.batch_size;
    const double network = 52.0 * b * o.network.width * o.network.depth * o.euler_steps;
    if (o.chamfer_search == vf::ChamferSearch::kdtree) return network + 64.0 * double(target_points);
    return network + 8.3 * b * double(target_points) + 21.6 * b * b;
  }

  /// Memory of init: arap_interpolation: the ARAP system and interpolation (per vertex: ~8 directed edges with their
  /// weights, rest and end edges, rotations, logs, the two factors' ~10 nonzeros; ~1.5 kB) and the trajectory, kept
  /// as T + 1 float arrays and stacked into positions, velocities and times (T · 28 B more per vertex).
  static double init_bytes(int euler_steps, const Mesh& source) {
    const double n = double(source.num_vertices());
    return n * (1536.0 + 12.0 * (euler_steps + 1) + 28.0 * euler_steps);
  }

  // field.pt: LibTorch's archive of the module's parameters plus the network shape, T and the normalisation,
  // written atomically (never a half-written field.pt).
  static void save_field(vf::VelocityField& field, const Frame& frame, int euler_steps,
                         const std::filesystem::path& path) {
    torch::serialize::OutputArchive archive;
    field->save(archive);
    const auto& n = field->options();
    archive.write("twosq_network",
                  torch::tensor({int64_t(n.width), int64_t(n.depth), int64_t(n.activation == vf::Activation::softplus),
                                 int64_t(n.skip), int64_t(euler_steps), int64_t(n.frequencies)}));
    archive.write("twosq_softplus_beta", torch::tensor({n.softplus_beta}, torch::kFloat64));
    archive.write("twosq_frame",
                  torch::tensor({frame.centre.x(), frame.centre.y(), frame.centre.z(), frame.scale}, torch::kFloat64));
    write_atomically(path, [&](const std::filesystem::path& temporary) { archive.save_to(temporary.string()); });
  }

  static std::tuple<vf::VelocityField, Frame, int> load_field(const std::filesystem::path& path) {
    try {
      torch::serialize::InputArchive archive;
      archive.load_from(path.string());
      torch::Tensor network, beta, frame_t;
      archive.read("twosq_network", network);
      archive.read("twosq_softplus_beta", beta);
      archive.read("twosq_frame", frame_t);
      // Fields saved before Fourier features have five entries: the plain input.
      if (network.dim() != 1 || (network.numel() != 5 && network.numel() != 6) || beta.numel() != 1 ||
          frame_t.numel() != 4)
        throw InputError("velocity_mlp: " + path.string() +
                         ": the network shape, softplus β or normalisation has the wrong number of entries");
      network = network.to(torch::kLong);
      const auto entry = [&](int i, std::int64_t lo, std::int64_t hi, const char* what) {
        const std::int64_t v = i < network.numel() ? network[i].item<std::int64_t>() : 0;
        if (v < lo || v > hi)
          throw InputError("velocity_mlp: " + path.string() + ": " + what + " = " + std::to_string(v) +
                           " is outside [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
        return int(v);
      };
      vf::NetworkOptions n;
      n.width = entry(0, 1, 4096, "width");
      n.depth = entry(1, 1, 64, "depth");
      n.activation = entry(2, 0, 1, "activation") ? vf::Activation::softplus : vf::Activation::relu;
      n.skip = entry(3, 0, 1, "skip") != 0;
      const int euler_steps = entry(4, 1, 1000, "euler_steps");
      n.frequencies = entry(5, 0, 10, "frequencies");
      n.softplus_beta = beta[0].item<double>();
      vf::VelocityField field(n);
      field->load(archive);
      Frame frame;
      frame.centre =
          Eigen::RowVector3d(frame_t[0].item<double>(), frame_t[1].item<double>(), frame_t[2].item<double>());
      frame.scale = frame_t[3].item<double>();
      if (!(std::isfinite(n.softplus_beta) && n.softplus_beta > 0) || !frame.centre.allFinite() ||
          !(std::isfinite(frame.scale) && frame.scale > 0))
        throw InputError("velocity_mlp: " + path.string() +
                         ": the softplus β and the normalisation's scale must be finite and > 0, its centre finite");
      return {field, frame, euler_steps};
    } catch (const c10::Error& e) {
      throw InputError("velocity_mlp: " + path.string() + " is not a field saved by velocity_mlp (save_field): " +
                       std::string(e.what_without_backtrace()));
    }
  }
};

}  // namespace

}  // namespace twosq::plugins

TWOSQ_PLUGIN("velocity_mlp", "1.4.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::VelocityMlp>("velocity_mlp",
                                     "velocity-field MLP (LibTorch) trained with the paper's six losses, Euler "
                                     "integration, any frame count");
})
