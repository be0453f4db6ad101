// `velocity_mlp` deformer (TwoSquared §3.3–3.4): a velocity MLP V(x, t) trained on the two keyframes with the
// paper's six losses and integrated by forward Euler. The returned Deformation evaluates the trained field:
// any frame count (Δt = 1/T′ on the same continuous field), any points given in S0's frame — e.g. a
// full-resolution textured mesh while training saw a decimated one — since the field is defined in space,
// not on vertices. Presets: `cpu` (trains a 5k-vertex pair in minutes on 2 cores) and `paper` (8×256).
#include <dlfcn.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <sstream>
#include <tuple>

#include "training_data.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/plugin.hpp"
#include "velocity_field.hpp"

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

/// Which BLAS serves LibTorch's GEMMs in this process (the issue: OpenBLAS, not the reference BLAS/ATLAS).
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
  // Forward Euler from t = 0 in `steps` steps of Δt = t_end / steps, recording every `every` steps.
  std::vector<Points> integrate(const Points& points, double t_end, int steps, int every) const {
    std::lock_guard<std::mutex> lock(mutex_);  // one LibTorch evaluation at a time on this module
    torch::NoGradGuard no_grad;
    torch::set_num_threads(threads_);
    vf::RowPoints x0 = frame_.to_training(points);
    torch::Tensor x = torch::from_blob(x0.data(), {x0.rows(), 3}, torch::kFloat32).clone();
    std::vector<Points> out{points};
    const double dt = t_end / double(steps);
    for (int k = 0; k < steps; ++k) {
      const torch::Tensor t = torch::full({x.size(0), 1}, float(k * dt), torch::kFloat32);
      x = x + float(dt) * field_->forward(x, t);
      if ((k + 1) % every == 0) {
        vf::RowPoints p(x.size(0), 3);
        std::copy_n(x.contiguous().data_ptr<float>(), p.size(), p.data());
        Points back = frame_.from_training(p);
        out.push_back(std::move(back));
      }
    }
    out.front() = points;
    return out;
  }

  Points do_positions(const Points& points, double t) const override {
    if (t == 0) return points;
    // As many steps as training used over [0, 1], scaled to [0, t] (at least one).
    const int steps = std::max(1, int(std::ceil(t * euler_steps_ - 1e-9)));
    return integrate(points, t, steps, steps).back();
  }

  std::vector<Points> do_trajectory(const Points& points, int frame_count) const override {
    // One Euler step per frame interval (Δt = 1/T′, T′ = frame_count − 1), subdivided so the whole path takes at
    // least the training's T steps: a coarse T′ would otherwise change where the field's integral ends.
    const int intervals = frame_count - 1;
    const int sub = std::max(1, int(std::ceil(double(euler_steps_) / double(intervals))));
    return integrate(points, 1.0, intervals * sub, sub);
  }

  mutable vf::VelocityField field_;
  Frame frame_;
  int euler_steps_, threads_;
  mutable std::mutex mutex_;
};

struct Preset {
  int width, depth, steps, batch;
};
// cpu: 4×64, batch 512: 44–96 ms/step on this 2-core VM (1 thread), 2000 steps in 1.5–3 min; on the bull
// example the matched points converge (the field then fits to ~0.1 % of the diagonal). 4×128 at batch 1024 costs
// 358 ms/step. paper: 8×256 as 4Deform, batch 8192, 20000 steps (a GPU's budget).
constexpr Preset kCpu{64, 4, 2000, 512};
constexpr Preset kPaper{256, 8, 20000, 8192};

}  // namespace

class VelocityMlp final : public Deformer {
 public:
  ParamSpecs parameters() const override {
    ParamSpecs s;
    s.choice(
        "preset", "cpu", {"cpu", "paper"},
        "defaults for width, depth, steps and batch_size: cpu = 4×64, 2000 steps, batch 512 (a 5k-vertex pair in "
        "under 3 minutes on 2 cores); paper = 8×256, 20000 steps, batch 8192 (the paper's network, meant for a GPU)");
    s.integer("width", 0, "hidden width (0: the preset's)").at_least(0);
    s.integer("depth", 0, "hidden layers (0: the preset's)").at_least(0);
    s.choice("activation", "relu", {"relu", "softplus"}, "hidden activation (softplus: softplus(100x)/100)");
    s.boolean("skip", true, "concatenate the input (x, t) into the middle hidden layer (divided by √2)");
    s.integer("euler_steps", 5, "T: forward Euler steps over [0, 1] in training (Δt = 1/T)").at_least(1);
    s.integer("steps", 0, "optimiser steps (0: the preset's)").at_least(0);
    s.integer("batch_size", 0, "points per step (0: the preset's)").at_least(0);
    s.integer("samples", 10000, "surface samples per keyframe, added to its vertices (paper: k = 10,000)").at_least(0);
    s.real("learning_rate", 5e-4, "Adam learning rate").greater_than(0);
    s.integer("decay_every", 2000, "halve the learning rate every this many steps").at_least(1);
    s.real("decay_factor", 0.5, "learning-rate factor per decay").greater_than(0).at_most(1);
    s.real("min_learning_rate", 5e-6, "learning-rate floor").greater_than(0);
    s.integer("warmup_steps", 0, "steps with only the matching and smoothness terms").at_least(0);
    s.real("smoothness_weight", 20, "L_v: ‖(I − αΔ)V‖² (4Deform's laplacian = 20)").at_least(0);
    s.real("alpha", 0.01, "α of L_v").at_least(0);
    s.choice("laplacian", "hutchinson", {"hutchinson", "exact"},
             "ΔV for L_v: Hutchinson's unbiased estimate (3 extra backward passes) or exact autograd (9)");
    s.real("chamfer_weight", 100, "L_o: Chamfer overlap of the advected P0 with P1").at_least(0);
    s.real("normal_weight", 1,
           "L_n: normals transported by F⁻ᵀ against the target's at matched points (4Deform: 30–100; 1 here: "
           "matched normals on coarse meshes differ by ~18° even for near-exact matches, and at 30 the term "
           "dominated and doubled the end error on the bull example)")
        .at_least(0);
    s.real("stretching_weight", 0.7, "L_s: ‖Pᵀ(FᵀF − I)P‖_F, P = I − nnᵀ (4Deform: 0.7)").at_least(0);
    s.real("match_weight", 100, "L_m: confidence-weighted ‖x_T − y‖² on the correspondences (4Deform: 100–200)")
        .at_least(0);
    s.real("distortion_weight", 30, "L_d: (½ tr D² − ⅙ (tr D)²)², D = sym ∇V (4Deform: 30–100)").at_least(0);
    s.real("max_skipped_fraction", 0.1, "abort when more than this fraction of steps had a NaN loss or gradient")
        .at_least(0)
        .at_most(1);
    s.real("max_scale_ratio", 3.0, "reject a pair whose bounding-box diagonals differ by more than this factor")
        .at_least(1);
    s.boolean("save_field", true,
              "write the trained field (weights, network shape, normalisation) to field.pt in the node's run "
              "directory, so a sequence can be re-rendered at another frame count without retraining (param field)");
    s.path("field", "",
           "load a field saved by save_field instead of training (e.g. runs/x/deform/field.pt); the network shape "
           "and normalisation come from the file, the training params are ignored");
    s.integer("threads", 1,
              "LibTorch threads (0: the run's thread count). 1 by default: at the cpu preset's sizes (4×64, batch 512) "
              "one thread ran at 54 ms/step and two at 672 ms/step on the 2-core VM with other work on it; the "
              "paper preset's larger GEMMs do gain from 2 (DEPENDENCIES.md: 329 → 143 ms at 8×256, 1024 points)")
        .at_least(0);
    return s;
  }

 private:
  void do_configure(const Params& p) override {
    const Preset preset = p.get_string("preset") == "paper" ? kPaper : kCpu;
    preset_ = p.get_string("preset");
    auto or_preset = [&](const char* name, int fallback) {
      const int v = int(p.get_int(name));
      return v > 0 ? v : fallback;
    };
    o_.network.width = or_preset("width", preset.width);
    o_.network.depth = or_preset("depth", preset.depth);
    o_.network.activation = p.get_string("activation") == "softplus" ? vf::Activation::softplus : vf::Activation::relu;
    o_.network.skip = p.get_bool("skip");
    o_.euler_steps = int(p.get_int("euler_steps"));
    o_.steps = or_preset("steps", preset.steps);
    o_.batch_size = or_preset("batch_size", preset.batch);
    samples_ = int(p.get_int("samples"));
    o_.learning_rate = p.get_real("learning_rate");
    o_.decay_every = int(p.get_int("decay_every"));
    o_.decay_factor = p.get_real("decay_factor");
    o_.min_learning_rate = p.get_real("min_learning_rate");
    if (o_.min_learning_rate > o_.learning_rate)
      throw p.error("min_learning_rate", "min_learning_rate = " + format_number(o_.min_learning_rate, 4) +
                                             " exceeds learning_rate = " + format_number(o_.learning_rate, 4));
    o_.warmup_steps = int(p.get_int("warmup_steps"));
    o_.weights.smoothness = p.get_real("smoothness_weight");
    o_.weights.alpha = p.get_real("alpha");
    o_.weights.laplacian =
        p.get_string("laplacian") == "exact" ? vf::LaplacianMode::exact : vf::LaplacianMode::hutchinson;
    o_.weights.chamfer = p.get_real("chamfer_weight");
    o_.weights.normal = p.get_real("normal_weight");
    o_.weights.stretching = p.get_real("stretching_weight");
    o_.weights.match = p.get_real("match_weight");
    o_.weights.distortion = p.get_real("distortion_weight");
    o_.max_skipped_fraction = p.get_real("max_skipped_fraction");
    max_scale_ratio_ = p.get_real("max_scale_ratio");
    threads_ = int(p.get_int("threads"));
    save_field_ = p.get_bool("save_field");
    field_path_ = p.get_path("field");
  }

  std::shared_ptr<const Deformation> do_deform(const Mesh& source, const Mesh& target,
                                               const Correspondences& correspondences, Context& context) override {
    const double ds = bounding_box_diagonal(source.vertices), dt = bounding_box_diagonal(target.vertices);
    const double ratio = std::max(ds, dt) / std::min(ds, dt);
    if (!(ratio <= max_scale_ratio_))
      throw InputError("velocity_mlp: source and target differ in scale (bounding-box diagonals " +
                       format_number(ds, 4) + " and " + format_number(dt, 4) + ", ratio " + format_number(ratio, 3) +
                       " > max_scale_ratio " + format_number(max_scale_ratio_, 3) +
                       "); normalise both meshes (mesh_file: normalise_scale) or " + "raise max_scale_ratio");
    vf::TrainOptions o = o_;
    o.threads = threads_ > 0 ? threads_ : std::max(1, context.threads());
    if (!field_path_.empty()) {
      auto [field, frame, euler_steps] = load_field(field_path_);
      context.log("velocity_mlp: loaded the trained field " + field_path_.string() + " (" +
                  std::to_string(field->options().depth) + "×" + std::to_string(field->options().width) +
                  ", T = " + std::to_string(euler_steps) + "); no training");
      return std::make_shared<VelocityDeformation>(field, frame, euler_steps, o.threads);
    }
    o.seed = context.seed();
    torch::set_num_threads(o.threads);
    context.log("velocity_mlp: LibTorch " + std::string(TORCH_VERSION) + ", " + std::to_string(o.threads) +
                " threads, show_config BLAS_INFO=" + torch_blas_info() + ", BLAS: " + blas_in_use());

    // One similarity for both keyframes: the union's bounding box centred at 0, its largest extent 1.
    const Frame frame = vf::training_frame(source, target);
    const vf::TrainingData data = vf::training_data(source, target, correspondences, frame, samples_, o.seed);
    const Index m = correspondences.size();
    const double confident = double(correspondences.confidence.sum());
    if (m < 10 || confident < 1e-6)
      context.log("velocity_mlp: warning: only " + std::to_string(m) + " correspondences (total confidence " +
                  format_number(confident, 4) +
                  "): L_m barely constrains the field; the result leans on L_o and the "
                  "regularisers");

    vf::TrainReport report;
    vf::VelocityField field{nullptr};
    try {
      field = vf::train(data, o, &report, [&](int step, double loss) {
        if (step % 500 == 0)
          context.log("velocity_mlp: step " + std::to_string(step) + ", loss " + format_number(loss, 4));
      });
    } catch (const std::runtime_error& e) {
      throw RunError(std::string("velocity_mlp: ") + e.what());
    }
    context.log("velocity_mlp: " + std::to_string(o.network.depth) + "×" + std::to_string(o.network.width) + " (" +
                preset_ + " preset), " + std::to_string(report.steps) + " steps in " +
                format_number(report.seconds, 3) + " s (" +
                format_number(1e3 * report.seconds / std::max(1, report.steps), 3) + " ms/step), " +
                std::to_string(report.skipped_steps) + " skipped, final loss " + format_number(report.final_loss, 4));
    context.metric("train_seconds", report.seconds);
    context.metric("train_steps", report.steps);
    context.metric("skipped_steps", report.skipped_steps);
    context.metric("final_loss", report.final_loss);
    for (const auto& [name, value] : report.final_terms) context.metric("loss_" + name, value);
    if (save_field_ && !context.output_dir().empty()) {
      const auto path = context.output_dir() / "field.pt";
      save_field(field, frame, o.euler_steps, path);
      context.log("velocity_mlp: saved the trained field to " + path.string());
    }
    return std::make_shared<VelocityDeformation>(field, frame, o.euler_steps, o.threads);
  }

  // field.pt: LibTorch's archive of the module's parameters plus the network shape, T and the normalisation.
  static void save_field(vf::VelocityField& field, const Frame& frame, int euler_steps,
                         const std::filesystem::path& path) {
    torch::serialize::OutputArchive archive;
    field->save(archive);
    const auto& n = field->options();
    archive.write("twosq_network",
                  torch::tensor({int64_t(n.width), int64_t(n.depth), int64_t(n.activation == vf::Activation::softplus),
                                 int64_t(n.skip), int64_t(euler_steps)}));
    archive.write("twosq_softplus_beta", torch::tensor({n.softplus_beta}, torch::kFloat64));
    archive.write("twosq_frame",
                  torch::tensor({frame.centre.x(), frame.centre.y(), frame.centre.z(), frame.scale}, torch::kFloat64));
    const auto temp = path.string() + ".tmp";  // written whole, then renamed: never a half-written field.pt
    archive.save_to(temp);
    std::filesystem::rename(temp, path);
  }

  static std::tuple<vf::VelocityField, Frame, int> load_field(const std::filesystem::path& path) {
    try {
      torch::serialize::InputArchive archive;
      archive.load_from(path.string());
      torch::Tensor network, beta, frame_t;
      archive.read("twosq_network", network);
      archive.read("twosq_softplus_beta", beta);
      archive.read("twosq_frame", frame_t);
      vf::NetworkOptions n;
      n.width = int(network[0].item<int64_t>());
      n.depth = int(network[1].item<int64_t>());
      n.activation = network[2].item<int64_t>() ? vf::Activation::softplus : vf::Activation::relu;
      n.skip = network[3].item<int64_t>() != 0;
      n.softplus_beta = beta[0].item<double>();
      vf::VelocityField field(n);
      field->load(archive);
      Frame frame;
      frame.centre =
          Eigen::RowVector3d(frame_t[0].item<double>(), frame_t[1].item<double>(), frame_t[2].item<double>());
      frame.scale = frame_t[3].item<double>();
      return {field, frame, int(network[4].item<int64_t>())};
    } catch (const c10::Error& e) {
      throw InputError("velocity_mlp: " + path.string() + " is not a field saved by velocity_mlp (save_field): " +
                       std::string(e.what_without_backtrace()));
    }
  }

  vf::TrainOptions o_;
  std::string preset_ = "cpu";
  int samples_ = 10000, threads_ = 1;
  bool save_field_ = true;
  std::filesystem::path field_path_;
  double max_scale_ratio_ = 3.0;
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("velocity_mlp", "0.1.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::VelocityMlp>("velocity_mlp",
                                     "velocity-field MLP (LibTorch) trained with the paper's six losses, Euler "
                                     "integration, any frame count");
})
