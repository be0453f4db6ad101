// Velocity MLP, forward Euler, the six TwoSquared losses and the training loop (see velocity_field.hpp).
#include "twosq/velocity/velocity_field.hpp"

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include "twosq/spatial/nearest.hpp"

namespace twosq::velocity {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

torch::Tensor to_tensor(const RowPoints& m) {
  if (m.rows() == 0) return torch::zeros({0, 3}, torch::kFloat);
  return torch::from_blob(const_cast<float*>(m.data()), {static_cast<long>(m.rows()), 3}, torch::kFloat).clone();
}

/// Nearest-row indices as a long tensor (for index_select).
torch::Tensor nearest_tensor(const PointIndex& index, const torch::Tensor& points) {
  const torch::Tensor c = points.detach().to(torch::kDouble).contiguous();
  const Points query = Eigen::Map<const Points>(c.data_ptr<double>(), c.size(0), 3);
  const NearestPoints nearest = index.nearest(query, 1);
  torch::Tensor out = torch::empty({c.size(0)}, torch::kLong);
  auto* ids = out.data_ptr<std::int64_t>();
  for (std::size_t i = 0; i < nearest.ids.size(); ++i) ids[i] = std::int64_t(nearest.ids[i]);
  return out;
}

RowPoints to_points(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kFloat).contiguous();
  RowPoints m(c.size(0), 3);
  if (c.size(0) > 0) std::memcpy(m.data(), c.data_ptr<float>(), sizeof(float) * 3 * c.size(0));
  return m;
}

torch::Tensor safe_normalize(const torch::Tensor& n) { return n / n.norm(2, {1}, /*keepdim=*/true).clamp_min(1e-12); }

/// autograd::grad of a scalar wrt x, a zero tensor when the output does not depend on x (a constant
/// Jacobian, e.g. a linear test field, or a ReLU net's second derivative that autograd prunes).
torch::Tensor grad_or_zero(const torch::Tensor& out, const torch::Tensor& x) {
  if (!out.requires_grad()) return torch::zeros_like(x);
  auto g = torch::autograd::grad({out}, {x}, {torch::ones_like(out)}, /*retain_graph=*/true,
                                 /*create_graph=*/true, /*allow_unused=*/true)[0];
  return g.defined() ? g : torch::zeros_like(x);
}

}  // namespace

// ---------------------------------------------------------------------------------------------- network

VelocityFieldImpl::VelocityFieldImpl(const NetworkOptions& options) : options_(options) {
  if (options_.width < 1 || options_.depth < 1)
    throw std::invalid_argument("velocity field: width and depth must be >= 1");
  if (options_.frequencies < 0 || options_.frequencies > 10)
    throw std::invalid_argument("velocity field: frequencies must be in [0, 10]");
  skip_at_ = (options_.skip && options_.depth >= 2) ? options_.depth / 2 : -1;
  const int input_width = 4 + 6 * options_.frequencies;
  if (options_.frequencies > 0) {
    // Column 6k + d: sin(2ᵏπ x_d); column 6k + 3 + d: cos(2ᵏπ x_d) = sin(2ᵏπ x_d + π/2).
    bands_ = torch::zeros({3, 6 * options_.frequencies}, torch::kFloat);
    phases_ = torch::zeros({6 * options_.frequencies}, torch::kFloat);
    for (int k = 0; k < options_.frequencies; ++k)
      for (int d = 0; d < 3; ++d) {
        bands_[d][6 * k + d] = bands_[d][6 * k + 3 + d] = M_PI * std::ldexp(1.0, k);
        phases_[6 * k + 3 + d] = M_PI / 2;
      }
  }
  for (int i = 0; i < options_.depth; ++i) {
    const int in = i == 0 ? input_width : (i == skip_at_ ? options_.width + input_width : options_.width);
    layers_.push_back(register_module("layer" + std::to_string(i), torch::nn::Linear(in, options_.width)));
  }
  auto out = register_module("output", torch::nn::Linear(options_.width, 3));
  // A near-zero initial field (identity flow) keeps the first steps' F close to I; PyTorch's default
  // (Kaiming-uniform) init elsewhere, deterministic under torch::manual_seed.
  {
    torch::NoGradGuard no_grad;
    out->weight.mul_(0.1);
    out->bias.zero_();
  }
  layers_.push_back(out);
}

torch::Tensor VelocityFieldImpl::forward(const torch::Tensor& x, const torch::Tensor& t) {
  const auto n = x.size(0);
  torch::Tensor tt = t.to(x.dtype());
  if (tt.numel() == 1) tt = tt.reshape({1, 1}).expand({n, 1});
  torch::Tensor input = torch::cat({x, tt.reshape({n, 1})}, 1);
  if (options_.frequencies > 0) {
    const auto type = x.scalar_type();  // float in training; the tests also run double
    const torch::Tensor bands = bands_.to(type), phases = phases_.to(type);
    input = torch::cat({input, torch::sin(torch::addmm(phases, x, bands))}, 1);
  }
  torch::Tensor h = input;
  const double inv_sqrt2 = 1.0 / std::sqrt(2.0);
  for (int i = 0; i < options_.depth; ++i) {
    if (i == skip_at_) h = torch::cat({h, input}, 1) * inv_sqrt2;
    h = layers_[i]->forward(h);
    if (options_.activation == Activation::relu)
      h = torch::relu(h);
    else
      h = torch::nn::functional::softplus(
          h, torch::nn::functional::SoftplusFuncOptions().beta(options_.softplus_beta).threshold(20));
  }
  return layers_.back()->forward(h);
}

// ---------------------------------------------------------------------------------------------- derivatives

torch::Tensor jacobian(const torch::Tensor& v, const torch::Tensor& x) {
  std::vector<torch::Tensor> rows;
  rows.reserve(3);
  for (int c = 0; c < 3; ++c) {
    const torch::Tensor vc = v.select(1, c);
    if (!vc.requires_grad()) {
      rows.push_back(torch::zeros_like(x));
      continue;
    }
    auto g = torch::autograd::grad({vc}, {x}, {torch::ones_like(vc)}, /*retain_graph=*/true,
                                   /*create_graph=*/true, /*allow_unused=*/true)[0];
    rows.push_back(g.defined() ? g : torch::zeros_like(x));
  }
  return torch::stack(rows, 1);  // N×3(c)×3(d)
}

torch::Tensor laplacian(const torch::Tensor& J, const torch::Tensor& x, LaplacianMode mode,
                        torch::Generator* generator) {
  std::vector<torch::Tensor> comps;
  comps.reserve(3);
  if (mode == LaplacianMode::exact) {
    for (int c = 0; c < 3; ++c) {
      torch::Tensor lap = torch::zeros({x.size(0)}, x.options());
      for (int d = 0; d < 3; ++d) lap = lap + grad_or_zero(J.select(1, c).select(1, d).sum(), x).select(1, d);
      comps.push_back(lap);
    }
  } else {
    c10::optional<at::Generator> gen;
    if (generator) gen = *generator;
    const torch::Tensor z = torch::randint(0, 2, {x.size(0), 3}, gen, torch::TensorOptions().dtype(x.dtype())) * 2 - 1;
    for (int c = 0; c < 3; ++c) {
      const torch::Tensor g = grad_or_zero((J.select(1, c) * z).sum(), x);  // ∇(∇V_c·z)
      comps.push_back((g * z).sum(1));
    }
  }
  return torch::stack(comps, 1);
}

// ---------------------------------------------------------------------------------------------- losses

namespace loss {

torch::Tensor smoothness(const torch::Tensor& v, const torch::Tensor& laplacian_v, double alpha) {
  const torch::Tensor r = v - alpha * laplacian_v;
  return (r * r).sum(1).mean();
}

torch::Tensor chamfer(const torch::Tensor& a, const torch::Tensor& b, long reverse_rows) {
  // Squared distances by expansion (≡ cdist², but without the sqrt whose gradient is undefined at 0).
  const torch::Tensor d2 = (a.pow(2).sum(1, true) + b.pow(2).sum(1).unsqueeze(0) - 2 * a.matmul(b.t())).clamp_min(0);
  const torch::Tensor back = reverse_rows > 0 ? d2.slice(1, 0, reverse_rows) : d2;
  return std::get<0>(d2.min(1)).mean() + std::get<0>(back.min(0)).mean();
}

torch::Tensor chamfer_pairs(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& ab,
                            const torch::Tensor& c, const torch::Tensor& ca) {
  return (a - b.index_select(0, ab)).pow(2).sum(1).mean() + (c - a.index_select(0, ca)).pow(2).sum(1).mean();
}

torch::Tensor normal(const torch::Tensor& transported, const torch::Tensor& target) {
  const torch::Tensor r = safe_normalize(transported) - target;
  return (r * r).sum(1).mean();
}

torch::Tensor stretching(const torch::Tensor& F, const torch::Tensor& normals) {
  const auto n = normals.size(0);
  const torch::Tensor nn = safe_normalize(normals).unsqueeze(2);  // N×3×1
  const torch::Tensor eye = torch::eye(3, F.options()).expand({n, 3, 3});
  const torch::Tensor P = eye - nn.matmul(nn.transpose(1, 2));
  const torch::Tensor C = F.transpose(1, 2).matmul(F) - eye;
  const torch::Tensor M = P.transpose(1, 2).matmul(C).matmul(P);
  // Soft Frobenius norm √(‖M‖² + ε²) − ε (4Deform's soft_norm): finite gradient at M = 0.
  constexpr double eps = 1e-6;
  return ((M * M).sum({1, 2}) + eps * eps).sqrt().sub(eps).mean();
}

torch::Tensor match(const torch::Tensor& x_end, const torch::Tensor& y, const torch::Tensor& confidence) {
  const torch::Tensor c = confidence.reshape({-1});
  const torch::Tensor d2 = (x_end - y).pow(2).sum(1);
  return (c * d2).sum() / c.sum().clamp_min(1e-12);  // all-zero confidence → 0, finite
}

torch::Tensor distortion(const torch::Tensor& J) {
  const torch::Tensor D = 0.5 * (J + J.transpose(1, 2));
  const torch::Tensor tr = D.diagonal(0, 1, 2).sum(1);
  const torch::Tensor j2 = 0.5 * (D * D).sum({1, 2}) - tr * tr / 6.0;
  return (j2 * j2).mean();
}

}  // namespace loss

// ---------------------------------------------------------------------------------------------- training

// F⁻ᵀ n up to the positive factor 1/|det F|: with rows r0, r1, r2 of F, F⁻ᵀ = [r1×r2; r2×r0; r0×r1]/det F
// (cofactor matrix), so no inverse is needed and a singular F cannot produce Inf; only det's sign is used.
torch::Tensor transport_normals(const torch::Tensor& F, const torch::Tensor& n, std::int64_t* near_singular) {
  const torch::Tensor r0 = F.select(1, 0), r1 = F.select(1, 1), r2 = F.select(1, 2);
  const torch::Tensor c0 = torch::linalg_cross(r1, r2, 1), c1 = torch::linalg_cross(r2, r0, 1),
                      c2 = torch::linalg_cross(r0, r1, 1);
  const torch::Tensor det = (r0 * c0).sum(1);
  if (near_singular) *near_singular += (det.detach() < 1e-6).sum().item<std::int64_t>();
  const torch::Tensor sign = torch::where(det.detach() < 0, -1.0, 1.0).to(n.dtype()).unsqueeze(1);
  const torch::Tensor out = torch::stack({(c0 * n).sum(1), (c1 * n).sum(1), (c2 * n).sum(1)}, 1) * sign;
  return safe_normalize(out);
}

namespace {

bool all_finite(const std::vector<torch::Tensor>& grads) {
  for (const auto& g : grads)
    if (g.defined() && !torch::isfinite(g).all().item<bool>()) return false;
  return true;
}

void check_rows(const RowPoints& a, const RowPoints& b, const char* what) {
  if (b.rows() != 0 && b.rows() != a.rows()) {
    std::ostringstream msg;
    msg << "velocity training: " << what << " has " << b.rows() << " rows, expected " << a.rows() << " or 0";
    throw std::invalid_argument(msg.str());
  }
}

}  // namespace

VelocityField fit_trajectory(const std::vector<RowPoints>& frames, const TrainOptions& o, int steps,
                             TrainReport* report) {
  const auto t_start = Clock::now();
  const int T = o.euler_steps;
  if (T < 1 || o.batch_size < 1) throw std::invalid_argument("trajectory fit: T and batch >= 1");
  if (int(frames.size()) != T + 1)
    throw std::invalid_argument("trajectory fit: " + std::to_string(frames.size()) +
                                " frames for T = " + std::to_string(T) + " (T + 1 needed)");
  const long n = long(frames.front().rows());
  if (n == 0) throw std::invalid_argument("trajectory fit: no points");
  for (const RowPoints& f : frames)
    if (f.rows() != n) throw std::invalid_argument("trajectory fit: frames differ in their number of points");
  if (o.threads > 0) torch::set_num_threads(o.threads);

  // Positions and Euler-consistent velocities per time step, stacked: rows k·n … (k + 1)·n − 1 are step k.
  std::vector<torch::Tensor> x, v, t;
  for (int k = 0; k < T; ++k) {
    const torch::Tensor a = to_tensor(frames[k]), b = to_tensor(frames[k + 1]);
    x.push_back(a);
    v.push_back((b - a) * double(T));
    t.push_back(torch::full({n, 1}, double(k) / T));
  }
  const torch::Tensor X = torch::cat(x, 0), Vt = torch::cat(v, 0), Tt = torch::cat(t, 0);
  const double scale = std::max(Vt.pow(2).sum(1).mean().item<double>(), 1e-30);

  torch::manual_seed(o.seed);
  VelocityField field(o.network);
  field->train();
  torch::Generator gen = at::detail::createCPUGenerator(o.seed + 0x51ED27u);
  torch::optim::Adam adam(field->parameters(), torch::optim::AdamOptions(o.learning_rate));
  TrainReport rep;
  double last = 0;
  const torch::Tensor offsets = torch::arange(T, torch::kLong).repeat_interleave(o.batch_size) * n;
  for (int step = 0; step < steps; ++step) {
    const torch::Tensor rows = torch::randint(0, n, {long(T) * o.batch_size}, gen, torch::kLong) + offsets;
    const torch::Tensor fit =
        (field->forward(X.index_select(0, rows), Tt.index_select(0, rows)) - Vt.index_select(0, rows))
            .pow(2)
            .sum(1)
            .mean();
    adam.zero_grad();
    fit.backward();
    adam.step();
    last = fit.item<double>();
    rep.loss_history.push_back(last);
    rep.steps = step + 1;
  }
  rep.seconds = seconds_since(t_start);
  rep.final_loss = last;
  rep.final_terms = {{"fit", last}, {"relative_fit", last / scale}};
  if (report) *report = std::move(rep);
  field->eval();
  return field;
}

namespace {

void check_training_data(const TrainingData& data, const TrainOptions& o) {
  if (data.source_points.rows() == 0 || data.target_points.rows() == 0)
    throw std::invalid_argument("velocity training: empty source or target point set");
  if (o.euler_steps < 1 || o.batch_size < 1) throw std::invalid_argument("velocity training: T and batch >= 1");
  check_rows(data.source_points, data.source_normals, "source_normals");
  check_rows(data.target_points, data.target_normals, "target_normals");
  if (data.matched_target.rows() != data.matched_source.rows())
    throw std::invalid_argument("velocity training: matched_source and matched_target differ in size");
  check_rows(data.matched_source, data.matched_source_normals, "matched_source_normals");
  check_rows(data.matched_source, data.matched_target_normals, "matched_target_normals");
  if (data.confidence.size() != 0 && data.confidence.size() != data.matched_source.rows())
    throw std::invalid_argument("velocity training: confidence size differs from the correspondences");
}

/// The training data as tensors. Missing normals are zero normals: P = I (stretching on all of R³), and the
/// normal term is off.
struct Tensors {
  torch::Tensor P0, P1, N0;  ///< source and target samples, source normals
  torch::Tensor X, Y, NX;    ///< matched source and target points, the source's normals
  torch::Tensor NY, C;       ///< matched target normals, confidences
  long n_matched = 0;
  bool have_target_normals = false;

  explicit Tensors(const TrainingData& data)
      : P0(to_tensor(data.source_points)),
        P1(to_tensor(data.target_points)),
        N0(data.source_normals.rows() ? safe_normalize(to_tensor(data.source_normals)) : torch::zeros_like(P0)),
        X(to_tensor(data.matched_source)),
        Y(to_tensor(data.matched_target)),
        n_matched(X.size(0)) {
    NX = data.matched_source_normals.rows() ? safe_normalize(to_tensor(data.matched_source_normals))
                                            : torch::zeros_like(X);
    have_target_normals = data.matched_target_normals.rows() > 0 && n_matched > 0;
    NY = have_target_normals ? safe_normalize(to_tensor(data.matched_target_normals)) : X;
    C = data.confidence.size()
            ? torch::from_blob(const_cast<float*>(data.confidence.data()), {n_matched}, torch::kFloat).clone()
            : torch::ones({n_matched}, torch::kFloat);
  }
};

/// One step's weights: the warm-up steps fit the correspondences and the smoothness alone.
struct StepWeights {
  double ws, wm, wo, wn, wst, wd;
  bool need_J;
  /// relu: L_v needs no Jacobian (see Trainer::flow).
  StepWeights(const LossWeights& w, bool warm, bool have_target_normals, bool relu)
      : ws(w.smoothness),
        wm(w.match),
        wo(warm ? 0 : w.chamfer),
        wn((warm || !have_target_normals) ? 0 : w.normal),
        wst(warm ? 0 : w.stretching),
        wd(warm ? 0 : w.distortion),
        need_J((ws > 0 && !relu) || wn > 0 || wst > 0 || wd > 0) {}
};

/// A step's batch: B source samples, then B matched points (x, n), with the matches' targets (ym, cm, nym) and
/// the target samples of L_o (y1). The first `js` source samples and the first `jm` matched points are the
/// Jacobian rows (TrainOptions::jacobian_batch_size); after the flow, `nj` holds their transported normals (the
/// js source rows, then the jm matched rows).
struct Batch {
  torch::Tensor x, n, ym, cm, nym, y1, nj;
  long js = 0, jm = 0;
};

/// The training loop of train(). Timing: forward wall time per term (the Jacobian, Laplacian and network forwards
/// have their own entries, shared by the terms that use them), plus one "backward" entry (autograd backward +
/// finiteness check) and one "optimizer" entry; backward is not split per term.
class Trainer {
 public:
  Trainer(const TrainingData& data, const TrainOptions& o, VelocityField field)
      : o_(o),
        t_(data),
        field_(std::move(field)),
        adam_(field_->parameters(), torch::optim::AdamOptions(o.learning_rate)),
        gen_(at::detail::createCPUGenerator(o.seed + 0x9E3779B97F4A7C15ull)),
        dt_(1.0 / o.euler_steps),
        B_(o.batch_size) {
    if (tree() && o.weights.chamfer > 0)
      target_index_ = std::make_unique<PointIndex>(data.target_points.cast<double>());
  }

  /// One optimisation step; the loss (NaN for a skipped step).
  double step(int step) {
    const StepWeights w(o_.weights, step < o_.warmup_steps, t_.have_target_normals,
                        o_.network.activation == Activation::relu);
    Batch b = sample();
    torch::Tensor Lv = torch::zeros({}), Ld = torch::zeros({}), Ls = torch::zeros({});
    flow(w, b, Lv, Ld, Ls);
    const long B = B_;
    auto t0 = Clock::now();
    torch::Tensor Lo = torch::zeros({}), Lm = torch::zeros({}), Ln = torch::zeros({});
    if (w.wo > 0 && tree()) {
      const torch::Tensor moved = b.x.slice(0, 0, B);
      const torch::Tensor moved_rows = moved.detach().to(torch::kDouble).contiguous();
      const PointIndex batch_index(Eigen::Map<const Points>(moved_rows.data_ptr<double>(), B, 3));
      Lo = loss::chamfer_pairs(moved, t_.P1, nearest_tensor(*target_index_, moved), b.y1,
                               nearest_tensor(batch_index, b.y1));
    } else if (w.wo > 0) {
      Lo = loss::chamfer(b.x.slice(0, 0, B), b.y1, std::min<long>(B, b.y1.size(0)));
    }
    tsec_["chamfer"] += seconds_since(t0);
    t0 = Clock::now();
    if (w.wm > 0 && t_.n_matched > 0) Lm = loss::match(b.x.slice(0, B), b.ym, b.cm);
    tsec_["match"] += seconds_since(t0);
    t0 = Clock::now();
    if (w.wn > 0 && b.jm > 0) Ln = loss::normal(b.nj.slice(0, b.js), b.nym.slice(0, 0, b.jm));
    tsec_["normal"] += seconds_since(t0);

    const int T = o_.euler_steps;
    const std::vector<std::pair<std::string, torch::Tensor>> terms = {
        {"smoothness", w.ws * Lv / T},  {"chamfer", w.wo * Lo}, {"normal", w.wn * Ln},
        {"stretching", w.wst * Ls / T}, {"match", w.wm * Lm},   {"distortion", w.wd * Ld / T}};
    torch::Tensor total = torch::zeros({});
    for (const auto& [name, value] : terms) total = total + value;
    const double value = descend(step, total);
    if (step + 1 == o_.steps) {
      last_terms_.clear();
      for (const auto& [name, term] : terms) last_terms_.emplace_back(name, term.item<double>());
    }
    return value;
  }

  VelocityField& field() { return field_; }
  TrainReport& report() { return rep_; }
  std::vector<std::pair<std::string, double>>& last_terms() { return last_terms_; }
  const std::map<std::string, double>& term_seconds() const { return tsec_; }

 private:
  bool tree() const { return o_.chamfer_search == ChamferSearch::kdtree; }

  Batch sample() {
    const auto t0 = Clock::now();
    const torch::Tensor i0 = torch::randint(0, t_.P0.size(0), {B_}, gen_, torch::kLong);
    // L_o's targets. sampled: 4× denser than the batch, so the batch → P1 distances are not floored by P1's
    // sampling (a Chamfer between two sparse random samples of one surface is not 0 and jitters the field);
    // kdtree: the batch → P1 direction searches all of P1, and B samples are matched back.
    const long target_samples = tree() ? B_ : 4 * B_;
    const torch::Tensor i1 =
        torch::randint(0, t_.P1.size(0), {std::min<long>(t_.P1.size(0), target_samples)}, gen_, torch::kLong);
    Batch b;
    b.x = t_.P0.index_select(0, i0);
    b.n = t_.N0.index_select(0, i0);
    if (t_.n_matched > 0) {
      const torch::Tensor im = torch::randint(0, t_.n_matched, {B_}, gen_, torch::kLong);
      b.x = torch::cat({b.x, t_.X.index_select(0, im)}, 0);
      b.n = torch::cat({b.n, t_.NX.index_select(0, im)}, 0);
      b.ym = t_.Y.index_select(0, im);
      b.cm = t_.C.index_select(0, im);
      b.nym = t_.NY.index_select(0, im);
    }
    b.y1 = t_.P1.index_select(0, i1);
    const long jacobian_rows = o_.jacobian_batch_size > 0 ? std::min<long>(o_.jacobian_batch_size, B_) : B_;
    b.js = jacobian_rows;
    b.jm = t_.n_matched > 0 ? jacobian_rows : 0;
    tsec_["sampling"] += seconds_since(t0);
    return b;
  }

  /// Moves the batch through the field (forward Euler), adding up the terms evaluated along the way. The Jacobian
  /// rows go through the network on their own, so the Jacobian's VJPs and their backward cover those rows only; the
  /// others are plain forward passes (positions for L_o and L_m, ‖V‖² for L_v).
  void flow(const StepWeights& w, Batch& b, torch::Tensor& Lv, torch::Tensor& Ld, torch::Tensor& Ls) {
    const long B = B_;
    const bool split = w.need_J && b.js < B;  // b.jm is b.js, or 0 without matches
    // xj: the Jacobian rows (all rows unless split), xr: the others; normals only for the Jacobian rows.
    torch::Tensor xj = b.x, xr, nj = b.n;
    if (split) {
      xj = torch::cat({b.x.slice(0, 0, b.js), b.x.slice(0, B, B + b.jm)}, 0);
      xr = torch::cat({b.x.slice(0, b.js, B), b.x.slice(0, B + b.jm)}, 0);
      nj = torch::cat({b.n.slice(0, 0, b.js), b.n.slice(0, B, B + b.jm)}, 0);
    }
    // L_v's Laplacian needs the Jacobian: a softplus field's L_v is taken on the Jacobian rows. A ReLU network is
    // piecewise linear: its Hessian, hence ΔV, is exactly 0 wherever it is defined (and autograd returns 0 there),
    // so L_v reduces to ‖V‖², taken on every row, and the second-order passes are skipped. This is also what
    // 4Deform's ReLU velocity net computes with jax.hessian. Softplus fields get the real ΔV.
    const bool relu = o_.network.activation == Activation::relu;
    const torch::Tensor eye = torch::eye(3, torch::kFloat);
    for (int k = 0; k < o_.euler_steps; ++k) {
      if (k == 0 && w.need_J) xj = xj.clone().requires_grad_(true);  // the Jacobian is taken w.r.t. it
      auto t0 = Clock::now();
      const torch::Tensor time = torch::full({1}, k * dt_);
      const torch::Tensor vj = field_->forward(xj, time);
      const torch::Tensor vr = split ? field_->forward(xr, time) : torch::Tensor();
      tsec_["network"] += seconds_since(t0);
      if (w.ws > 0 && relu) {
        t0 = Clock::now();
        const torch::Tensor v = split ? torch::cat({vj, vr}, 0) : vj;
        Lv = Lv + loss::smoothness(v, torch::zeros_like(v), o_.weights.alpha);
        tsec_["smoothness"] += seconds_since(t0);
      }
      if (w.need_J) {
        t0 = Clock::now();
        const torch::Tensor J = jacobian(vj, xj);
        const torch::Tensor F = eye + dt_ * J;
        tsec_["jacobian"] += seconds_since(t0);
        if (w.ws > 0 && !relu) {
          t0 = Clock::now();
          Lv = Lv + loss::smoothness(vj, laplacian(J, xj, o_.weights.laplacian, &gen_), o_.weights.alpha);
          tsec_["smoothness"] += seconds_since(t0);
        }
        if (w.wd > 0) {
          t0 = Clock::now();
          Ld = Ld + loss::distortion(J);
          tsec_["distortion"] += seconds_since(t0);
        }
        if (w.wst > 0) {
          t0 = Clock::now();
          Ls = Ls + loss::stretching(F, nj);
          tsec_["stretching"] += seconds_since(t0);
        }
        if (w.wn > 0) {
          t0 = Clock::now();
          nj = transport_normals(F, nj, &rep_.near_singular);
          tsec_["normal"] += seconds_since(t0);
        }
      }
      xj = xj + dt_ * vj;
      if (split) xr = xr + dt_ * vr;
    }
    // Back to the batch's order: the B source rows, then the matched rows.
    b.x = split ? torch::cat({xj.slice(0, 0, b.js), xr.slice(0, 0, B - b.js), xj.slice(0, b.js), xr.slice(0, B - b.js)},
                             0)
                : xj;
    b.nj = nj;
  }

  /// The Adam step on `total` at this step's learning rate; a NaN/Inf loss or gradient skips the step, and too
  /// many skipped steps abort the training. Returns the loss (NaN when skipped).
  double descend(int step, const torch::Tensor& total) {
    const double lr = std::max(o_.learning_rate * std::pow(o_.decay_factor, step / std::max(1, o_.decay_every)),
                               o_.min_learning_rate);
    for (auto& group : adam_.param_groups()) static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    auto t0 = Clock::now();
    adam_.zero_grad();
    const double total_value = total.item<double>();
    bool ok = std::isfinite(total_value);
    if (ok && total.requires_grad()) {
      total.backward();
      std::vector<torch::Tensor> grads;
      for (const auto& p : field_->parameters()) grads.push_back(p.grad());
      ok = all_finite(grads);
    }
    tsec_["backward"] += seconds_since(t0);
    rep_.loss_history.push_back(ok ? total_value : std::numeric_limits<double>::quiet_NaN());
    if (ok) {
      t0 = Clock::now();
      adam_.step();
      tsec_["optimizer"] += seconds_since(t0);
    } else {
      adam_.zero_grad();
      ++rep_.skipped_steps;
    }
    rep_.steps = step + 1;
    if (rep_.steps >= 20 && rep_.skipped_steps > o_.max_skipped_fraction * rep_.steps) {
      std::ostringstream msg;
      msg << "velocity training aborted: " << rep_.skipped_steps << " of " << rep_.steps
          << " steps had a NaN/Inf loss or gradient (fraction " << double(rep_.skipped_steps) / rep_.steps
          << " > max_skipped_fraction " << o_.max_skipped_fraction << ")";
      throw std::runtime_error(msg.str());
    }
    return total_value;
  }

  const TrainOptions& o_;
  Tensors t_;
  VelocityField field_;
  torch::optim::Adam adam_;
  torch::Generator gen_;
  const double dt_;
  const long B_;
  std::unique_ptr<PointIndex> target_index_;  // P1, fixed: built once
  std::map<std::string, double> tsec_;
  TrainReport rep_;
  std::vector<std::pair<std::string, double>> last_terms_;
};

}  // namespace

VelocityField train(const TrainingData& data, const TrainOptions& o, TrainReport* report,
                    const std::function<void(int, double)>& progress, VelocityField start) {
  const auto t_start = Clock::now();
  if (o.threads > 0) torch::set_num_threads(o.threads);
  check_training_data(data, o);
  torch::manual_seed(o.seed);
  VelocityField field = start ? start : VelocityField(o.network);
  field->train();
  Trainer trainer(data, o, field);
  for (int step = 0; step < o.steps; ++step) {
    const double loss = trainer.step(step);
    if (progress) progress(step + 1, loss);
  }
  TrainReport& rep = trainer.report();
  rep.seconds = seconds_since(t_start);
  rep.final_loss = rep.loss_history.empty() ? 0 : rep.loss_history.back();
  rep.final_terms = std::move(trainer.last_terms());
  for (const auto& [name, s] : trainer.term_seconds()) rep.term_seconds.emplace_back(name, s);
  if (report) *report = std::move(rep);
  field->eval();
  return field;
}

void integrate(VelocityField& field, const RowPoints& points, double t_end, int steps, int every, int threads,
               const std::function<void(int, const RowPoints&)>& record) {
  if (steps < 1) throw std::invalid_argument("integrate: steps must be >= 1");
  if (every < 1) throw std::invalid_argument("integrate: every must be >= 1");
  if (threads > 0) torch::set_num_threads(threads);
  torch::NoGradGuard no_grad;
  const double dt = t_end / steps;
  record(0, points);
  torch::Tensor x = to_tensor(points);
  for (int k = 0; k < steps; ++k) {
    x = x + dt * field->forward(x, torch::full({1}, k * dt));
    if ((k + 1) % every == 0) record((k + 1) / every, to_points(x));
  }
}

std::vector<RowPoints> integrate(VelocityField& field, const RowPoints& points, double t_end, int steps, int every,
                                 int threads) {
  std::vector<RowPoints> out;
  integrate(field, points, t_end, steps, every, threads, [&](int, const RowPoints& p) { out.push_back(p); });
  return out;
}

std::vector<RowPoints> integrate(VelocityField& field, const RowPoints& points, int frames, int threads) {
  if (frames < 1) throw std::invalid_argument("integrate: frames must be >= 1");
  return integrate(field, points, 1.0, frames, 1, threads);
}

}  // namespace twosq::velocity
