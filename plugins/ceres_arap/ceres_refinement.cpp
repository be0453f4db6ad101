#include "ceres_refinement.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <chrono>
#include <cmath>

namespace twosq::plugins::arap {

namespace {

// √w ((x_i − x_j) − R(ω_i) (p_i − p_j)): one direction of one edge.
struct ArapEdgeResidual {
  ArapEdgeResidual(const Eigen::Vector3d& rest_edge, double weight)
      : rest_edge_(rest_edge), sqrt_weight_(std::sqrt(weight)) {}

  template <class T>
  bool operator()(const T* xi, const T* xj, const T* omega, T* residual) const {
    const T e[3] = {T(rest_edge_[0]), T(rest_edge_[1]), T(rest_edge_[2])};
    T rotated[3];
    ceres::AngleAxisRotatePoint(omega, e, rotated);
    for (int c = 0; c < 3; ++c) residual[c] = T(sqrt_weight_) * ((xi[c] - xj[c]) - rotated[c]);
    return true;
  }

  Eigen::Vector3d rest_edge_;
  double sqrt_weight_;
};

// x − y for a target y stored outside (updated per frame); the weight λ c_k lives in the loss.
class TargetResidual final : public ceres::SizedCostFunction<3, 3> {
 public:
  explicit TargetResidual(const double* target) : target_(target) {}
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    for (int c = 0; c < 3; ++c) residuals[c] = parameters[0][c] - target_[c];
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(jacobians[0]).setIdentity();
    }
    return true;
  }

 private:
  const double* target_;
};

ceres::LinearSolverType to_ceres(CeresLinearSolver s) {
  switch (s) {
    case CeresLinearSolver::sparse_normal_cholesky:
      return ceres::SPARSE_NORMAL_CHOLESKY;
    case CeresLinearSolver::sparse_schur:
      return ceres::SPARSE_SCHUR;
    case CeresLinearSolver::iterative_schur:
      return ceres::ITERATIVE_SCHUR;
  }
  return ceres::SPARSE_SCHUR;
}

}  // namespace

struct CeresRefinement::Impl {
  const ArapSystem& system;
  RefineOptions options;
  Points x;                                     // n×3 parameter storage (row-major: vertex i at x.data() + 3i)
  Points omega;                                 // n×3 angle-axis rotations
  Points y;                                     // K×3 targets of the current frame
  std::unique_ptr<ceres::LossFunction> robust;  // shared by every ScaledLoss (not owned by them)
  std::unique_ptr<ceres::Problem> problem;
  std::shared_ptr<ceres::ParameterBlockOrdering> ordering = std::make_shared<ceres::ParameterBlockOrdering>();

  Impl(const ArapSystem& s, const RefineOptions& o)
      : system(s), options(o), x(s.rest()), omega(Points::Zero(s.num_vertices(), 3)), y(s.target_positions(0)) {
    switch (options.loss) {
      case RobustLoss::none:
        break;
      case RobustLoss::huber:
        robust = std::make_unique<ceres::HuberLoss>(options.scale);
        break;
      case RobustLoss::cauchy:
        robust = std::make_unique<ceres::CauchyLoss>(options.scale);
        break;
    }
    problem = std::make_unique<ceres::Problem>();
    const Points& rest = system.rest();
    for (const Edge& e : system.edges()) {
      const Eigen::Vector3d pij = (rest.row(e.i) - rest.row(e.j)).transpose();
      auto add = [&](Index i, Index j, const Eigen::Vector3d& rest_edge) {
        problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<ArapEdgeResidual, 3, 3, 3, 3>(new ArapEdgeResidual(rest_edge, e.weight)),
            nullptr, x.data() + 3 * i, x.data() + 3 * j, omega.data() + 3 * i);
      };
      add(e.i, e.j, pij), add(e.j, e.i, -pij);
    }
    const auto& targets = system.targets();
    for (std::size_t k = 0; k < targets.size(); ++k)
      problem->AddResidualBlock(new TargetResidual(y.data() + 3 * k),
                                new ceres::ScaledLoss(robust.get(), targets[k].weight, ceres::DO_NOT_TAKE_OWNERSHIP),
                                x.data() + 3 * targets[k].vertex);
    const Eigen::VectorXd& eps = system.regulariser();
    for (Index i = 0; i < system.num_vertices(); ++i)
      if (eps[i] > 0)
        problem->AddResidualBlock(new TargetResidual(rest.data() + 3 * i),
                                  new ceres::ScaledLoss(nullptr, eps[i], ceres::TAKE_OWNERSHIP), x.data() + 3 * i);
    // Rotations first: they form an independent set (no residual holds two of them), so a Schur solver
    // eliminates them exactly and is left with the positions.
    for (Index i = 0; i < system.num_vertices(); ++i) {
      if (problem->HasParameterBlock(omega.data() + 3 * i)) ordering->AddElementToGroup(omega.data() + 3 * i, 0);
      if (problem->HasParameterBlock(x.data() + 3 * i)) ordering->AddElementToGroup(x.data() + 3 * i, 1);
    }
  }
};

CeresRefinement::CeresRefinement(const ArapSystem& system, const RefineOptions& options)
    : impl_(std::make_unique<Impl>(system, options)) {}

CeresRefinement::~CeresRefinement() = default;

RefineResult CeresRefinement::refine(double t, Points& x, Rotations& R) {
  Impl& m = *impl_;
  const auto start = std::chrono::steady_clock::now();
  // Copy into the existing storage: the problem holds pointers into x, omega and y (a move would swap them away).
  m.x.array() = x.array();
  const Points y = m.system.target_positions(t);
  m.y.array() = y.array();
  for (Index i = 0; i < m.system.num_vertices(); ++i) {
    const Eigen::Matrix3d& r = R[std::size_t(i)];  // column-major, as Ceres expects
    ceres::RotationMatrixToAngleAxis(r.data(), m.omega.data() + 3 * i);
  }
  ceres::Solver::Options options;
  options.linear_solver_type = to_ceres(m.options.linear_solver);
  if (options.linear_solver_type != ceres::SPARSE_NORMAL_CHOLESKY) options.linear_solver_ordering = m.ordering;
  options.max_num_iterations = m.options.max_iterations;
  options.function_tolerance = m.options.function_tolerance;
  options.num_threads = std::max(1, m.options.threads);
  options.logging_type = ceres::SILENT;
  options.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  ceres::Solve(options, m.problem.get(), &summary);
  x = m.x;
  for (Index i = 0; i < m.system.num_vertices(); ++i)
    ceres::AngleAxisToRotationMatrix(m.omega.data() + 3 * i, R[std::size_t(i)].data());
  RefineResult r;
  r.iterations = int(summary.iterations.size()) - 1;  // iteration 0 is the starting point
  r.initial_cost = summary.initial_cost;
  r.final_cost = summary.final_cost;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return r;
}

}  // namespace twosq::plugins::arap
