// Optional Ceres refinement of a local/global frame: the same ARAP energy, but with a robust loss on the
// target residuals, so that grossly wrong correspondences stop pulling once they are far from the surface.
//
//   cost = ½ Σ_i Σ_j w_ij ‖(x_i − x_j) − R(ω_i)(p_i − p_j)‖² + ½ Σ_k λ c_k ρ(‖x_{s_k} − y_k(t)‖²) + ½ Σ ε ‖x_i − p_i‖²
//
// Parameters: every position x_i and an angle-axis rotation ω_i per vertex (AutoDiffCostFunction edge residuals,
// one per edge direction). ρ is Ceres' HuberLoss(δ) or CauchyLoss(δ) (δ in length units) or the identity.
// The problem is built once per trajectory and re-solved for each frame with the frame's targets, warm-started
// from the local/global result. Kept in its own translation unit: only this file includes Ceres.
#pragma once
#include <memory>

#include "twosq/arap/arap_system.hpp"

namespace twosq::plugins::arap {

TWOSQ_ENUM(RobustLoss, none, huber, cauchy);
TWOSQ_ENUM(CeresLinearSolver, sparse_normal_cholesky, sparse_schur, iterative_schur);

struct RefineOptions {
  RobustLoss loss = RobustLoss::cauchy;
  double scale = 1;         ///< δ of the robust loss, in length units
  int max_iterations = 50;  ///< Levenberg–Marquardt iterations per frame
  double function_tolerance = 1e-6;
  CeresLinearSolver linear_solver = CeresLinearSolver::iterative_schur;
  int threads = 1;
};

struct RefineResult {
  int iterations = 0;       ///< LM iterations (successful and unsuccessful steps)
  double initial_cost = 0;  ///< Ceres cost (½ convention) at the warm start
  double final_cost = 0;
  double seconds = 0;
};

class CeresRefinement {
 public:
  CeresRefinement(const ArapSystem& system, const RefineOptions& options);
  ~CeresRefinement();
  CeresRefinement(const CeresRefinement&) = delete;
  CeresRefinement& operator=(const CeresRefinement&) = delete;

  /// Refines the frame at time t in place: x are the positions, R the rotations (both read as the warm start,
  /// both overwritten with the refined values).
  RefineResult refine(double t, Points& x, Rotations& R);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace twosq::plugins::arap
