// Known-answer tests of the velocity MLP core: derivatives, losses on analytic fields, training, integration.
#include "twosq/velocity/velocity_field.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <limits>
#include <map>
#include <random>
#include <string>

#include "twosq/spatial/nearest.hpp"

namespace tv = twosq::velocity;

namespace {

tv::NetworkOptions tiny(tv::Activation act = tv::Activation::relu) {
  tv::NetworkOptions n;
  n.width = 32;
  n.depth = 2;
  n.activation = act;
  return n;
}

// Points roughly on a sphere of radius 0.5 (a slightly squashed ellipsoid, so a rotation about z is not a
// symmetry that the Chamfer term alone would accept), with their outward normals.
void sphere_cloud(int n, std::uint32_t seed, tv::RowPoints& p, tv::RowPoints& normals) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0, 1);
  p.resize(n, 3);
  normals.resize(n, 3);
  const Eigen::Vector3f axes(0.6f, 0.45f, 0.4f);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f u(g(rng), g(rng), g(rng));
    u.normalize();
    p.row(i) = u.cwiseProduct(axes).transpose();
    normals.row(i) = u.cwiseQuotient(axes).normalized().transpose();  // ∇ of Σ(x_i/a_i)²
  }
}

tv::TrainingData pair_from_map(const tv::RowPoints& p, const tv::RowPoints& n, const Eigen::Matrix3f& A) {
  tv::TrainingData d;
  d.source_points = p;
  d.source_normals = n;
  d.target_points = p * A.transpose();
  tv::RowPoints tn = n * A.inverse();  // normals transform by A⁻ᵀ: row nᵀ A⁻¹
  tn.rowwise().normalize();
  d.target_normals = tn;
  d.matched_source = p;
  d.matched_target = d.target_points;
  d.matched_source_normals = n;
  d.matched_target_normals = tn;
  d.confidence = Eigen::VectorXf::Ones(p.rows());
  return d;
}

tv::TrainOptions small_options(int steps) {
  tv::TrainOptions o;
  o.network = tiny();
  o.steps = steps;
  o.batch_size = 128;
  o.learning_rate = 2e-3;
  o.decay_every = 1000;
  o.threads = 1;  // 2 threads on this 2-core box measured >10× slower for tiny nets (oversubscription)
  o.seed = 3;
  return o;
}

torch::Tensor to_t(const tv::RowPoints& m) {
  return torch::from_blob(const_cast<float*>(m.data()), {static_cast<long>(m.rows()), 3}, torch::kFloat).clone();
}

// Mean (unweighted) stretching along the T-step Euler path of `points`, with normals transported.
double path_stretching(tv::VelocityField& f, const tv::RowPoints& points, const tv::RowPoints& normals, int T) {
  torch::Tensor x = to_t(points).requires_grad_(true), n = to_t(normals);
  double sum = 0;
  const double dt = 1.0 / T;
  for (int k = 0; k < T; ++k) {
    const torch::Tensor v = f->forward(x, torch::full({1}, k * dt));
    const torch::Tensor F = torch::eye(3) + dt * tv::jacobian(v, x);
    sum += tv::loss::stretching(F, n).item<double>();
    n = tv::transport_normals(F, n).detach();
    x = (x + dt * v).detach().requires_grad_(true);
  }
  return sum / T;
}

double mean_end_error(tv::VelocityField& f, const tv::TrainingData& d, int frames) {
  const auto path = tv::integrate(f, d.matched_source, frames);
  return (path.back() - d.matched_target).rowwise().norm().mean();
}

}  // namespace

// ------------------------------------------------------------------------------------------- derivatives

TEST(Jacobian, MatchesCentralFiniteDifferencesOfTheNetwork) {
  torch::manual_seed(1);
  tv::NetworkOptions opt = tiny(tv::Activation::softplus);
  opt.softplus_beta = 10;  // smooth, so central differences are accurate
  tv::VelocityField f(opt);
  f->to(torch::kDouble);
  const torch::Tensor x = torch::rand({6, 3}, torch::kDouble).sub(0.5).requires_grad_(true);
  const torch::Tensor t = torch::full({1}, 0.3, torch::kDouble);
  const torch::Tensor J = tv::jacobian(f->forward(x, t), x);
  ASSERT_EQ(J.sizes(), (std::vector<int64_t>{6, 3, 3}));
  torch::NoGradGuard ng;
  const double h = 1e-5;
  for (int d = 0; d < 3; ++d) {
    torch::Tensor e = torch::zeros({1, 3}, torch::kDouble);
    e[0][d] = h;
    const torch::Tensor fd = (f->forward(x + e, t) - f->forward(x - e, t)) / (2 * h);  // N×3 = ∂V/∂x_d
    // Central-difference error ~h²·|V'''| ≈ 1e-10·(β·|W|³) ≪ 1e-7; double round-off ~1e-16/h = 1e-11.
    EXPECT_LT((fd - J.select(2, d)).abs().max().item<double>(), 1e-7) << "d=" << d;
  }
}

// The input's layout: x (3), t, then per band k sin(2ᵏπx) (3) and cos(2ᵏπx) (3). A one-layer field whose two hidden
// units read one column each (a bias keeps the ReLU in its linear part) returns those features exactly.
TEST(Network, FourierFeaturesAreTheInputsColumnsInOrder) {
  tv::NetworkOptions opt;
  opt.width = 2;
  opt.depth = 1;
  opt.frequencies = 2;
  tv::VelocityField f(opt);
  {
    torch::NoGradGuard ng;
    auto params = f->named_parameters();
    ASSERT_EQ(params["layer0.weight"].sizes(), (std::vector<int64_t>{2, 4 + 6 * 2}));
    params["layer0.weight"].zero_();
    params["layer0.weight"][0][4 + 6 * 1 + 0] = 1;      // sin(2π x)
    params["layer0.weight"][1][4 + 6 * 0 + 3 + 2] = 1;  // cos(π z)
    params["layer0.bias"].fill_(2);
    params["output.weight"].zero_();
    params["output.weight"][0][0] = 1;
    params["output.weight"][1][1] = 1;
    params["output.bias"].zero_();
  }
  torch::NoGradGuard ng;
  const torch::Tensor x = torch::rand({20, 3}).sub(0.5);
  const torch::Tensor v = f->forward(x, torch::full({1}, 0.7));
  EXPECT_LT((v.select(1, 0) - (torch::sin(2 * M_PI * x.select(1, 0)) + 2)).abs().max().item<double>(), 1e-6);
  EXPECT_LT((v.select(1, 1) - (torch::cos(M_PI * x.select(1, 2)) + 2)).abs().max().item<double>(), 1e-6);
  EXPECT_EQ(v.select(1, 2).abs().max().item<float>(), 0.0f);
  opt.frequencies = 11;
  EXPECT_THROW(tv::VelocityField{opt}, std::invalid_argument);
}

TEST(Jacobian, MatchesCentralFiniteDifferencesWithFourierFeatures) {
  torch::manual_seed(4);
  tv::NetworkOptions opt = tiny(tv::Activation::softplus);
  opt.softplus_beta = 10;
  opt.frequencies = 3;
  tv::VelocityField f(opt);
  f->to(torch::kDouble);
  const torch::Tensor x = torch::rand({6, 3}, torch::kDouble).sub(0.5).requires_grad_(true);
  const torch::Tensor t = torch::full({1}, 0.6, torch::kDouble);
  const torch::Tensor J = tv::jacobian(f->forward(x, t), x);
  torch::NoGradGuard ng;
  const double h = 1e-5;
  for (int d = 0; d < 3; ++d) {
    torch::Tensor e = torch::zeros({1, 3}, torch::kDouble);
    e[0][d] = h;
    const torch::Tensor fd = (f->forward(x + e, t) - f->forward(x - e, t)) / (2 * h);
    // The highest band (4π) scales the third derivative by about (4π)³ ≈ 2000: the difference error stays below 1e-6.
    EXPECT_LT((fd - J.select(2, d)).abs().max().item<double>(), 1e-6) << "d=" << d;
  }
}

TEST(Jacobian, OfALinearFieldIsItsMatrixExactly) {
  const torch::Tensor A = torch::tensor({0.5f, -1.0f, 2.0f, 0.25f, 3.0f, -0.75f, 1.5f, 0.0f, -2.0f}).reshape({3, 3});
  const torch::Tensor x = torch::randn({5, 3}).requires_grad_(true);
  const torch::Tensor J = tv::jacobian(x.matmul(A.t()), x);
  // Each row of J is onesᵀ·(one-hot ⊗ A): exact in float, no tolerance needed.
  EXPECT_TRUE(torch::equal(J, A.unsqueeze(0).expand({5, 3, 3})));
}

TEST(Laplacian, DiagonalHessianFieldExactAndSingleHutchinsonDrawAreExact) {
  const double c = 1.7;
  const torch::Tensor x = torch::randn({50, 3}).requires_grad_(true);
  const torch::Tensor v = c * x * x;  // (x², y², z²)·c → ΔV = 2c per component
  const torch::Tensor J = tv::jacobian(v, x);
  const torch::Tensor expected = torch::full({50, 3}, 2 * c);
  EXPECT_LT((tv::laplacian(J, x, tv::LaplacianMode::exact) - expected).abs().max().item<double>(), 1e-5);
  torch::Generator gen = at::detail::createCPUGenerator(7);
  // The Hessian of each component is diagonal, so zᵀHz = Σ H_ii z_i² = tr H for any Rademacher z (z_i² = 1).
  EXPECT_LT((tv::laplacian(J, x, tv::LaplacianMode::hutchinson, &gen) - expected).abs().max().item<double>(), 1e-5);
}

// Why training skips ΔV for ReLU fields: the network is piecewise linear, so autograd's exact Laplacian is 0.
TEST(Laplacian, OfAReluNetworkIsExactlyZero) {
  torch::manual_seed(2);
  tv::VelocityField f(tiny(tv::Activation::relu));
  const torch::Tensor x = torch::randn({40, 3}).requires_grad_(true);
  const torch::Tensor v = f->forward(x, torch::full({1}, 0.5));
  const torch::Tensor lap = tv::laplacian(tv::jacobian(v, x), x, tv::LaplacianMode::exact);
  EXPECT_EQ(lap.abs().max().item<float>(), 0.0f);
}

TEST(Laplacian, HutchinsonMeanConvergesForOffDiagonalHessian) {
  const int n = 20000;
  const torch::Tensor x = torch::randn({n, 3}).requires_grad_(true);
  const torch::Tensor X = x.select(1, 0), Y = x.select(1, 1), Z = x.select(1, 2);
  // V = (x² + xy, y² + yz, z² + zx): ΔV = (2, 2, 2); one draw gives 2 + 2 z_a z_b, std 2 per point.
  const torch::Tensor v = torch::stack({X * X + X * Y, Y * Y + Y * Z, Z * Z + Z * X}, 1);
  const torch::Tensor J = tv::jacobian(v, x);
  EXPECT_LT((tv::laplacian(J, x, tv::LaplacianMode::exact) - 2).abs().max().item<double>(), 1e-5);
  torch::Generator gen = at::detail::createCPUGenerator(11);
  const torch::Tensor est = tv::laplacian(J, x, tv::LaplacianMode::hutchinson, &gen);
  const torch::Tensor m = est.mean(0);
  // Standard error of the mean 2/√20000 ≈ 0.014: 0.07 is 5σ.
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(m[c].item<double>(), 2.0, 0.07);
  EXPECT_GT((est - 2).abs().max().item<double>(), 1.0);  // individual draws are not exact
}

// ------------------------------------------------------------------------------------------- losses

namespace {
torch::Tensor rotation_z(double angle, int n) {
  const float c = std::cos(angle), s = std::sin(angle);
  return torch::tensor({c, -s, 0.f, s, c, 0.f, 0.f, 0.f, 1.f}).reshape({1, 3, 3}).expand({n, 3, 3});
}
}  // namespace

TEST(Losses, StretchingOfRotationIsZeroAndOfInPlaneStretchIsAnalytic) {
  const torch::Tensor normals = tv::transport_normals(torch::eye(3).expand({4, 3, 3}), torch::randn({4, 3}));
  // ‖RᵀR − I‖ is float round-off (~1e-7); the soft norm adds at most ε = 1e-6 smoothing.
  EXPECT_LT(tv::loss::stretching(rotation_z(0.7, 4), normals).item<double>(), 1e-5);
  const double s = 0.2;
  const torch::Tensor F = torch::diag(torch::tensor({float(1 + s), 1.f, 1.f})).expand({3, 3, 3});
  const torch::Tensor ez = torch::tensor({0.f, 0.f, 1.f}).expand({3, 3});
  // Pᵀ(FᵀF − I)P = diag((1+s)² − 1, 0, 0) → Frobenius norm 2s + s² (minus ε-level smoothing).
  EXPECT_NEAR(tv::loss::stretching(F, ez).item<double>(), 2 * s + s * s, 1e-5);
  // A stretch along the normal is invisible to the tangential measure.
  const torch::Tensor ex = torch::tensor({1.f, 0.f, 0.f}).expand({3, 3});
  EXPECT_LT(tv::loss::stretching(F, ex).item<double>(), 1e-5);
}

TEST(Losses, DistortionOfSkewIsZeroAndOfUniaxialIsAnalytic) {
  const torch::Tensor W = torch::tensor({0.f, -0.3f, 0.2f, 0.3f, 0.f, -0.5f, -0.2f, 0.5f, 0.f}).reshape({1, 3, 3});
  EXPECT_EQ(tv::loss::distortion(W).item<double>(), 0.0);  // D = 0 exactly
  const double a = 0.8;
  const torch::Tensor J = torch::diag(torch::tensor({float(a), 0.f, 0.f})).unsqueeze(0);
  // J2 = ½a² − a²/6 = a²/3 → (a²/3)²; float relative error ~1e-7.
  EXPECT_NEAR(tv::loss::distortion(J).item<double>(), std::pow(a * a / 3, 2), 1e-6);
  // Pure dilation (a·I) has no deviatoric part: ½·3a² − (3a)²/6 = 0.
  EXPECT_NEAR(tv::loss::distortion(torch::eye(3).mul(a).unsqueeze(0)).item<double>(), 0.0, 1e-10);
}

TEST(Losses, ChamferSelfIsZeroShiftedSinglePointIsTwiceSquaredDistance) {
  const torch::Tensor a = torch::randn({40, 3});
  EXPECT_LT(tv::loss::chamfer(a, a).item<double>(), 1e-5);  // expansion ‖a‖²+‖b‖²−2ab: float cancellation
  const double d = 0.3;
  const torch::Tensor p = torch::tensor({{0.1f, 0.2f, 0.3f}});
  // Convention: mean squared nearest distance a→b plus b→a (sum, not average) → d² + d².
  EXPECT_NEAR(tv::loss::chamfer(p, p + torch::tensor({{0.f, float(d), 0.f}})).item<double>(), 2 * d * d, 1e-6);
}

// The k-d tree Chamfer (pairs from twosq::PointIndex, gradient through their distances) is the dense Chamfer: the
// same value and the same gradient with respect to the moving points (away from ties).
TEST(Losses, ChamferFromNearestPairsEqualsTheDenseChamferAndItsGradient) {
  torch::manual_seed(3);
  const torch::Tensor b = torch::randn({300, 3});
  const torch::Tensor a0 = torch::randn({60, 3});
  auto nearest = [](const torch::Tensor& sites, const torch::Tensor& points) {
    const torch::Tensor s = sites.detach().to(torch::kDouble).contiguous(), p = points.to(torch::kDouble).contiguous();
    const twosq::PointIndex index(Eigen::Map<const twosq::Points>(s.data_ptr<double>(), s.size(0), 3));
    const auto found = index.nearest(Eigen::Map<const twosq::Points>(p.data_ptr<double>(), p.size(0), 3), 1);
    torch::Tensor out = torch::empty({p.size(0)}, torch::kLong);
    for (std::size_t i = 0; i < found.ids.size(); ++i) out[long(i)] = long(found.ids[i]);
    return out;
  };
  const torch::Tensor a = a0.clone().requires_grad_(true), a_dense = a0.clone().requires_grad_(true);
  const torch::Tensor pairs = tv::loss::chamfer_pairs(a, b, nearest(b, a), b, nearest(a, b));
  const torch::Tensor dense = tv::loss::chamfer(a_dense, b);
  EXPECT_NEAR(pairs.item<double>(), dense.item<double>(), 1e-5 * dense.item<double>());
  pairs.backward(), dense.backward();
  EXPECT_LT((a.grad() - a_dense.grad()).abs().max().item<double>(), 1e-5);
}

TEST(Losses, MatchIsConfidenceWeighted) {
  const torch::Tensor x = torch::zeros({3, 3});
  const torch::Tensor y = torch::tensor({{1.f, 0.f, 0.f}, {0.f, 2.f, 0.f}, {0.f, 0.f, 3.f}});  // d² = 1, 4, 9
  EXPECT_NEAR(tv::loss::match(x, y, torch::tensor({1.f, 1.f, 1.f})).item<double>(), 14.0 / 3, 1e-5);
  EXPECT_NEAR(tv::loss::match(x, y, torch::tensor({1.f, 0.f, 0.5f})).item<double>(), (1 + 4.5) / 1.5, 1e-5);
  EXPECT_EQ(tv::loss::match(x, y, torch::zeros({3})).item<double>(), 0.0);  // all-zero confidence: finite 0
}

TEST(Losses, SmoothnessIsSquaredNormOfVMinusAlphaLaplacian) {
  const torch::Tensor v = torch::tensor({{1.f, 2.f, 3.f}, {0.f, 0.f, 0.f}});
  const torch::Tensor lap = torch::tensor({{10.f, 0.f, 0.f}, {0.f, -100.f, 0.f}});
  // α = 0.1: rows (0, 2, 3) and (0, 10, 0) → (13 + 100) / 2.
  EXPECT_NEAR(tv::loss::smoothness(v, lap, 0.1).item<double>(), 56.5, 1e-4);
}

TEST(Losses, NormalTransportByRigidFIsZeroAndMatchesInverseTranspose) {
  const int n = 16;
  const torch::Tensor n0 =
      torch::nn::functional::normalize(torch::randn({n, 3}), torch::nn::functional::NormalizeFuncOptions().dim(1));
  const torch::Tensor R = rotation_z(0.5, n);
  const torch::Tensor target = R.matmul(n0.unsqueeze(2)).squeeze(2);  // R⁻ᵀ = R
  EXPECT_LT(tv::loss::normal(tv::transport_normals(R, n0), target).item<double>(), 1e-10);
  // A general F (det > 0) agrees with normalize(F⁻ᵀ n) from the explicit inverse.
  const torch::Tensor F = torch::eye(3) + 0.3 * torch::randn({n, 3, 3});
  const torch::Tensor ref = torch::linalg_inv(F).transpose(1, 2).matmul(n0.unsqueeze(2)).squeeze(2);
  const torch::Tensor refn = ref / ref.norm(2, {1}, true);
  const torch::Tensor sign = torch::linalg_det(F).sign().unsqueeze(1);  // cofactor form keeps det's sign
  std::int64_t singular = 0;
  EXPECT_LT((tv::transport_normals(F, n0, &singular) - refn * sign * sign).abs().max().item<double>(), 1e-4);
  // A singular F does not produce NaN/Inf and is counted.
  const torch::Tensor S = torch::diag(torch::tensor({1.f, 1.f, 0.f})).unsqueeze(0);
  singular = 0;
  EXPECT_TRUE(torch::isfinite(tv::transport_normals(S, n0.slice(0, 0, 1), &singular)).all().item<bool>());
  EXPECT_EQ(singular, 1);
}

// ------------------------------------------------------------------------------------------- training

namespace {
struct RotationFixture {
  tv::RowPoints p, n;
  tv::TrainingData data;
  RotationFixture() {
    sphere_cloud(300, 5, p, n);
    data = pair_from_map(p, n, Eigen::AngleAxisf(float(M_PI / 6), Eigen::Vector3f::UnitZ()).toRotationMatrix());
  }
};
}  // namespace

TEST(Training, RigidRotationLandsOnTargetWithoutStretching) {
  RotationFixture fx;
  tv::TrainReport rep;
  auto o = small_options(300);
  o.weights.stretching = 10;  // a rigid target is stretch-free, so a stronger weight costs no accuracy
  auto f = tv::train(fx.data, o, &rep);
  EXPECT_EQ(rep.steps, 300);
  EXPECT_EQ(rep.skipped_steps, 0);
  const double start_err = (fx.data.matched_source - fx.data.matched_target).rowwise().norm().mean();
  const double err = mean_end_error(f, fx.data, 5);
  const double stretch = path_stretching(f, fx.p, fx.n, 5);
  std::cout << "rotation: start error " << start_err << " end error " << err << " stretching " << stretch << " in "
            << rep.seconds << " s\n";
  for (const auto& [name, s] : rep.term_seconds) std::cout << "  " << name << " " << s << " s\n";
  EXPECT_LT(err, 0.2 * start_err);  // 30° at r≈0.5: start ≈ 0.26; a tiny net after 300 steps gets ≪ that
  // Forward Euler cannot be exactly rigid: F = I + ΔtW (W skew) gives FᵀF − I = Δt²WᵀW, ≈ (Δtθ)² ≈ 0.011
  // per step for θ = π/6, T = 5, plus the tiny ReLU net's piecewise-linear fit; the 1.3× stretch pair of the
  // next test measures ≈ 0.08 with the default weight, so 0.04 still separates rigid from stretched.
  EXPECT_LT(stretch, 0.04);
  EXPECT_EQ(rep.final_terms.size(), 6u);
  EXPECT_EQ(rep.loss_history.size(), 300u);
  EXPECT_LT(rep.loss_history.back(), rep.loss_history.front());
}

TEST(Training, StretchIsPenalisedAndHigherWeightReducesIt) {
  tv::RowPoints p, n;
  sphere_cloud(300, 9, p, n);
  Eigen::Matrix3f A = Eigen::Matrix3f::Identity();
  A(0, 0) = 1.3f;
  const auto data = pair_from_map(p, n, A);
  auto o = small_options(300);
  auto f_low = tv::train(data, o);
  o.weights.stretching = 100;
  auto f_high = tv::train(data, o);
  const double s_low = path_stretching(f_low, p, n, 5), s_high = path_stretching(f_high, p, n, 5);
  std::cout << "stretch pair: stretching (w=0.7) " << s_low << " (w=100) " << s_high << "\n";
  // Per step F ≈ diag(1.3^{1/5}) → in-plane ‖·‖ up to (1.3^{2/5} − 1) ≈ 0.11 where the tangent plane holds x.
  EXPECT_GT(s_low, 0.02);
  EXPECT_LT(s_high, 0.9 * s_low);
}

TEST(Training, SameSeedGivesBitIdenticalWeights) {
  RotationFixture fx;
  auto o = small_options(25);
  o.threads = 1;
  auto a = tv::train(fx.data, o), b = tv::train(fx.data, o);
  o.seed = 4;
  auto c = tv::train(fx.data, o);
  const auto pa = a->parameters(), pb = b->parameters(), pc = c->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  bool any_diff = false;
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_TRUE(torch::equal(pa[i], pb[i])) << "parameter " << i;
    any_diff = any_diff || !torch::equal(pa[i], pc[i]);
  }
  EXPECT_TRUE(any_diff);
}

// jacobian_batch_size: the terms on positions and velocities (L_v of a ReLU field, L_o, L_m) are the whole batch's
// whatever the Jacobian rows, so they equal the unsplit step's (the rows come back in the batch's order: a mix-up
// would change L_m); the Jacobian terms are means over the subset, which differ from the whole batch's; a subset
// at least as large as the batch is the unsplit step itself, bit for bit.
TEST(Training, JacobianRowsAreASubsetAndTheOtherTermsSeeTheWholeBatch) {
  RotationFixture fx;
  auto terms = [&](int jacobian_batch, int steps, std::vector<torch::Tensor>* weights = nullptr) {
    auto o = small_options(steps);
    o.jacobian_batch_size = jacobian_batch;
    tv::TrainReport rep;
    auto f = tv::train(fx.data, o, &rep);
    if (weights)
      for (const auto& p : f->parameters()) weights->push_back(p.detach().clone());
    std::map<std::string, double> out(rep.final_terms.begin(), rep.final_terms.end());
    return out;
  };
  const auto all = terms(0, 1), subset = terms(32, 1);
  ASSERT_EQ(all.size(), 6u);
  for (const char* name : {"smoothness", "chamfer", "match"})
    EXPECT_NEAR(subset.at(name), all.at(name), 1e-5 * std::abs(all.at(name))) << name;
  for (const char* name : {"stretching", "normal"}) {
    EXPECT_TRUE(std::isfinite(subset.at(name))) << name;
    EXPECT_GT(subset.at(name), 0) << name;
    EXPECT_NE(subset.at(name), all.at(name)) << name;
  }
  std::vector<torch::Tensor> w0, w_batch, w_more;
  terms(0, 10, &w0);
  terms(128, 10, &w_batch);  // = small_options' batch_size
  terms(1000, 10, &w_more);
  ASSERT_EQ(w0.size(), w_batch.size());
  for (std::size_t i = 0; i < w0.size(); ++i) {
    EXPECT_TRUE(torch::equal(w0[i], w_batch[i])) << "parameter " << i;
    EXPECT_TRUE(torch::equal(w0[i], w_more[i])) << "parameter " << i;
  }
}

// Where every row is the same point with the same normal, every row's Jacobian term is the same: the subset's mean
// then equals the whole batch's (a sum over the subset divided by the batch size, or by the wrong count, would not).
TEST(Training, JacobianSubsetMeansAreMeansOverTheSubset) {
  tv::TrainingData d;
  const int n = 200;
  d.source_points = tv::RowPoints::Constant(n, 3, 0.1f);
  d.source_normals = tv::RowPoints::Zero(n, 3);
  d.source_normals.col(2).setOnes();
  d.target_points = d.source_points.rowwise() + Eigen::RowVector3f(0.05f, 0, 0);
  d.target_normals = d.source_normals;
  d.matched_source = d.source_points;
  d.matched_target = d.target_points;
  d.matched_source_normals = d.source_normals;
  d.matched_target_normals = tv::RowPoints::Zero(n, 3);
  d.matched_target_normals.col(0).setOnes();  // a 90° turn of the normal: L_n > 0
  d.confidence = Eigen::VectorXf::Ones(n);
  auto terms = [&](int jacobian_batch) {
    auto o = small_options(1);
    o.jacobian_batch_size = jacobian_batch;
    tv::TrainReport rep;
    tv::train(d, o, &rep);
    return std::map<std::string, double>(rep.final_terms.begin(), rep.final_terms.end());
  };
  const auto all = terms(0), subset = terms(16);
  for (const char* name : {"stretching", "normal", "smoothness", "match"}) {
    EXPECT_GT(all.at(name), 0) << name;
    EXPECT_NEAR(subset.at(name), all.at(name), 1e-5 * all.at(name)) << name;
  }
}

TEST(Training, NaNCorrespondencesAreSkippedAndAbortPastTheFraction) {
  RotationFixture fx;
  auto data = fx.data;
  for (int i = 0; i < 30; ++i) data.matched_target(i * 10, 0) = std::numeric_limits<float>::quiet_NaN();
  auto o = small_options(40);
  // 10% of rows are NaN: a 128-pair batch hits one with probability ≈ 1 → nearly every step is skipped.
  try {
    tv::train(data, o);
    FAIL() << "expected an abort";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("of 20 steps"), std::string::npos) << msg;
    EXPECT_NE(msg.find("max_skipped_fraction 0.1"), std::string::npos) << msg;
  }
  // Allowed to skip everything: no throw, all steps counted, weights stay finite.
  o.max_skipped_fraction = 1.0;
  tv::TrainReport rep;
  auto f = tv::train(data, o, &rep);
  EXPECT_GT(rep.skipped_steps, 30);
  EXPECT_TRUE(std::isnan(rep.loss_history[0]));
  for (const auto& p : f->parameters()) EXPECT_TRUE(torch::isfinite(p).all().item<bool>());
}

TEST(Training, ZeroConfidenceAndNoCorrespondencesStillTrainFinite) {
  RotationFixture fx;
  auto data = fx.data;
  data.confidence.setZero();
  tv::TrainReport rep;
  tv::train(data, small_options(20), &rep);
  EXPECT_EQ(rep.skipped_steps, 0);
  EXPECT_TRUE(std::isfinite(rep.final_loss));
  data.matched_source.resize(0, 3);
  data.matched_target.resize(0, 3);
  data.matched_source_normals.resize(0, 3);
  data.matched_target_normals.resize(0, 3);
  data.confidence.resize(0);
  tv::train(data, small_options(20), &rep);
  EXPECT_EQ(rep.skipped_steps, 0);
  EXPECT_TRUE(std::isfinite(rep.final_loss));
}

// A turn of 120° about z, sampled at t = k/T: the fitted field carries the points along the arc (not the chord, which
// would shrink the midpoint to cos 60° = ½ of its radius), and train() continues from that field when given it.
TEST(Training, FitTrajectoryFollowsAGivenTurnAndTrainStartsFromIt) {
  tv::RowPoints p, n;
  sphere_cloud(300, 9, p, n);
  auto o = small_options(0);
  o.euler_steps = 5;
  o.batch_size = 128;
  std::vector<tv::RowPoints> frames;
  for (int k = 0; k <= o.euler_steps; ++k) {
    const Eigen::Matrix3f R =
        Eigen::AngleAxisf(float(2 * M_PI / 3 * k / o.euler_steps), Eigen::Vector3f::UnitZ()).toRotationMatrix();
    frames.push_back(p * R.transpose());
  }
  tv::TrainReport fit;
  auto f = tv::fit_trajectory(frames, o, 1500, &fit);
  EXPECT_EQ(fit.steps, 1500);
  ASSERT_EQ(fit.final_terms.size(), 2u);
  EXPECT_EQ(fit.final_terms[1].first, "relative_fit");
  const auto path = tv::integrate(f, p, o.euler_steps);
  ASSERT_EQ(path.size(), frames.size());
  const double radius = p.rowwise().norm().mean();
  for (std::size_t k = 1; k < path.size(); ++k) {
    const double err = (path[k] - frames[k]).rowwise().norm().mean();
    std::cout << "fit: frame " << k << " mean error " << err / radius << " of the radius\n";
    // The chord's midpoint error is ½ of the radius; a 2×32 ReLU net fitted the arc to 0.2–0.5 % of it.
    EXPECT_LT(err, 0.02 * radius) << "frame " << k;
  }
  EXPECT_LT(fit.final_terms[1].second, 0.01);

  // train() with no steps returns the start itself: the same module, the same motion.
  auto trained = tv::train(pair_from_map(p, n, Eigen::Matrix3f::Identity()), o, nullptr, {}, f);
  EXPECT_EQ(trained.ptr(), f.ptr());
  EXPECT_TRUE(tv::integrate(trained, p, o.euler_steps).back().isApprox(path.back()));

  EXPECT_THROW(tv::fit_trajectory({frames.begin(), frames.end() - 1}, o, 10), std::invalid_argument);
}

TEST(Integrate, FrameCountChangesOnlyTheDiscretisation) {
  RotationFixture fx;
  auto f = tv::train(fx.data, small_options(200));
  const auto p5 = tv::integrate(f, fx.p, 5), p10 = tv::integrate(f, fx.p, 10);
  ASSERT_EQ(p5.size(), 6u);
  ASSERT_EQ(p10.size(), 11u);
  EXPECT_TRUE(p5[0].isApprox(fx.p));
  const double diff = (p5.back() - p10.back()).rowwise().norm().mean();
  const double disp = (p10.back() - fx.p).rowwise().norm().mean();
  std::cout << "integrate: displacement " << disp << ", 5 vs 10 frames differ by " << diff << "\n";
  // Euler error is O(Δt): halving Δt changes the end by a fraction of the displacement (a rotation's
  // Euler path spirals outward by ~θ²/2T ≈ 3%); a missing Δt would double the displacement (diff ≈ disp).
  EXPECT_LT(diff, 0.15 * disp);
  const double r5 = p5.back().rowwise().norm().mean(), r10 = p10.back().rowwise().norm().mean();
  EXPECT_NEAR(r5 / r10, 1.0, 0.05);
}

// Timing probe for the CPU preset (not part of the suite): --gtest_also_run_disabled_tests.
TEST(Timing, DISABLED_StepTimeAtBatch1024) {
  tv::RowPoints p, n;
  sphere_cloud(5000, 1, p, n);
  const auto data = pair_from_map(p, n, Eigen::AngleAxisf(0.5f, Eigen::Vector3f::UnitZ()).toRotationMatrix());
  for (int threads : {1, 2})
    for (auto [w, d] : {std::pair{128, 4}, std::pair{256, 8}}) {
      tv::TrainOptions o;
      o.network.width = w;
      o.network.depth = d;
      o.steps = 4;
      o.batch_size = 1024;
      o.threads = threads;
      tv::TrainReport rep;
      tv::train(data, o, &rep);
      std::cout << w << "x" << d << " threads " << threads << ": " << 1000 * rep.seconds / o.steps << " ms/step\n";
      for (const auto& [name, s] : rep.term_seconds) std::cout << "  " << name << " " << 1000 * s / o.steps << " ms\n";
    }
}
