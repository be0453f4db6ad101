// The local/global ARAP solver behind `ceres_arap` (Sorkine & Alexa 2007, "As-rigid-as-possible surface
// modeling"), with the correspondences as soft, confidence-weighted targets that move in time.
//
// Energy of one frame at time t (x: positions, R_i: one rotation per vertex, p: rest positions of S0):
//
//   E(x, R) = Σ_i Σ_{j∈N(i)} w_ij ‖(x_i − x_j) − R_i (p_i − p_j)‖²          (ARAP, both directions of every edge)
//           + Σ_k λ c_k ‖x_{s_k} − y_k(t)‖²,   y_k(t) = (1 − t) p_{s_k} + t q_{t_k}     (soft targets; or TargetPath)
//           + Σ_{i unpinned} ε ‖x_i − p_i‖²                                       (see below)
//
// Setting ∂E/∂x = 0 for fixed R gives the global step A x = b(R, t) with A = 2L + diag(Σ_k λ c_k + ε), L the
// weighted graph Laplacian (L_ii = Σ_j w_ij, L_ij = −w_ij). A depends on neither R nor t, so it is factorised
// once per deformation and every iteration of every frame is a back-substitution. The local step is the
// closest rotation to S_i = Σ_j w_ij (p_i − p_j)(x_i − x_j)ᵀ per vertex (3×3 SVD with the reflection fixed;
// computed by a closed-form polar decomposition where that is well conditioned, see closest_rotation()).
//
// A third block step is added to Sorkine & Alexa's two: after each global step the whole shape (x and every
// R_i) is moved by the rigid motion that best fits the matched vertices to their targets (weighted Procrustes).
// The ARAP term is invariant under a common rigid motion, so this never raises E; it removes the one mode that
// local/global converges on slowly when λ is small (a global rotation barely resisted by the soft targets).
//
// Pinning: ε = 1e-8 · mean(2 L_ii) is applied only to the vertices of a connected component that has no
// correspondence with positive confidence (it keeps that component at its rest position instead of leaving A
// singular up to the component's translation). With at least one positive confidence per component, A is
// symmetric positive definite by construction (clamped weights are positive, every component is anchored).
#pragma once
#include <Eigen/CholmodSupport>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SparseCore>
#include <string>
#include <vector>

#include "twosq/enum.hpp"
#include "twosq/types.hpp"

namespace twosq::plugins::arap {

TWOSQ_ENUM(Weighting, cotangent, uniform);

/// How a target moves from its source vertex p_{s_k} (t = 0) to its matched target vertex q_{t_k} (t = 1).
/// linear: y_k(t) = (1 − t) p + t q. rigid: the best rigid motion of all targets (weighted Procrustes: rotation Q
/// about the source centroid a, then onto the target centroid b) is factored out and interpolated rigidly
/// (slerp of Q, straight line of the centroid), the remainder linearly:
///   y_k(t) = Q(t) ((1 − t)(p − a) + t (p' − a)) + a + t (b − a),   p' = Qᵀ (q − b) + a,
/// so a rigidly moved target moves rigidly at every t (a straight-line blend of a turn shrinks the shape).
TWOSQ_ENUM(TargetPath, linear, rigid);

using Rotations = std::vector<Eigen::Matrix3d>;
/// The global-step matrices' factorisation (see ArapSystem::factor_).
using Factor = Eigen::CholmodSimplicialLDLT<Eigen::SparseMatrix<double>>;

/// The range of each clamped cotangent and the floor of an edge weight (see edge_weights()).
inline constexpr double max_cotangent = 57.28996163075943;  // cot(1°)
inline constexpr double min_edge_weight = 1e-3;             // ≈ ½ cot(89.9°) on each side
/// Regulariser of a component without any positive-confidence correspondence, relative to mean(2 L_ii).
inline constexpr double unpinned_regulariser = 1e-8;

/// ceres_arap's defaults, in one place: its parameters start from them, and velocity_mlp's init:
/// arap_interpolation solves its start with them.
namespace defaults {
inline constexpr double constraint_weight = 1;
inline constexpr int iterations = 10;      ///< local/global iterations per frame (at most)
inline constexpr double tolerance = 1e-6;  ///< relative energy decrease that ends a frame
inline constexpr int anderson_depth = 5;   ///< history of Anderson acceleration (Peng et al. use 5 for ARAP)
inline constexpr int frames = 10;          ///< frames solved on the way to t = 1
inline constexpr double interpolation_target_weight = 1e-4;  ///< μ / λ of the interpolation's targets
}  // namespace defaults

/// One undirected edge (i < j) with its weight.
struct Edge {
  Index i, j;
  double weight;
};

/// Undirected edges of the mesh with their ARAP weights. Cotangent: w_ij = ½ (cot α_ij + cot β_ij) over the
/// (one or two) triangles holding the edge, where each cotangent is first clamped into [0, cot 1°] (an obtuse
/// angle contributes 0 instead of a negative weight, a needle angle at most cot 1° ≈ 57.3 instead of ∞), then the
/// edge weight is raised to at least 1e-3 (so every mesh edge keeps the graph connected and L stays positive
/// semi-definite with the mesh's own null space). Uniform: w_ij = 1. Throws InputError for a triangle whose
/// cotangents are undefined (two coincident vertices) under cotangent weights.
std::vector<Edge> edge_weights(const Mesh& mesh, Weighting weighting);

struct FrameResult {
  int iterations = 0;            ///< local/global iterations run
  double energy = 0;             ///< E(x, R) at the end (ARAP + targets + regulariser)
  double arap_energy = 0;        ///< the ARAP part
  double constraint_energy = 0;  ///< the target part
};

struct SolveOptions {
  int iterations = 10;   ///< at most this many local/global iterations
  double tolerance = 0;  ///< stop when (E_prev − E) ≤ tolerance · E_prev (0: run every iteration)
  int threads = 1;       ///< threads for the local step and the right-hand side
  /// Anderson acceleration of the iteration x ↦ G(x) (G: local, global and rigid step) over the last
  /// `anderson_depth` iterates (0: plain local/global). See solve_frame().
  int anderson_depth = 0;
};

/// The prefactored ARAP system of one deformation problem (immutable once built). solve_frame is const but
/// must not run concurrently on one system (CHOLMOD's solve uses the factor's workspace).
class ArapSystem {
 public:
  /// `constraint_weight` is relative: λ = constraint_weight · mean_i(2 L_ii), i.e. a confidence-1 target on an
  /// average vertex is `constraint_weight` times as stiff as all of that vertex's ARAP springs together.
  /// Throws InputError when no correspondence has a positive confidence, for undefined cotangents, or if the
  /// factorisation fails.
  ArapSystem(const Mesh& source, const Points& target_vertices, const Correspondences& correspondences,
             Weighting weighting, double constraint_weight, TargetPath path = TargetPath::linear);

  Index num_vertices() const { return rest_.rows(); }
  const Points& rest() const { return rest_; }
  const std::vector<Edge>& edges() const { return edges_; }

  /// Matches with positive confidence: vertex s_k, absolute weight λ c_k, start p_{s_k} and end q_{t_k}.
  struct Target {
    Index vertex;
    double weight;
    Eigen::RowVector3d start, end;
  };
  const std::vector<Target>& targets() const { return targets_; }
  /// y_k(t) for every target (K×3, in the order of targets()).
  Points target_positions(double t) const;
  /// ε per vertex (0 for every vertex of a pinned component).
  const Eigen::VectorXd& regulariser() const { return regulariser_; }

  double lambda() const { return lambda_; }
  double factorisation_seconds() const { return factorisation_seconds_; }
  Index matched_vertices() const { return matched_vertices_; }
  Index unpinned_components() const { return unpinned_components_; }
  Index unpinned_vertices() const { return unpinned_vertices_; }
  Index factor_nonzeros() const { return factor_nonzeros_; }
  /// Σ_i Σ_j w_ij ‖p_i − p_j‖²: the scale of the ARAP energy (for relative measures).
  double energy_scale() const { return energy_scale_; }

  /// One frame at time t: local/global iterations warm-started from (x, R), which must be consistent
  /// (R the local step of x, e.g. the previous frame's result; R = I for x = rest). Updates both.
  ///
  /// With anderson_depth m > 0 (Peng et al. 2018, "Anderson acceleration for geometry optimization and physics
  /// simulation"): with g_k = G(x_k) and residuals f_k = g_k − x_k, the next iterate is g_k − ΔG θ where θ
  /// minimises ‖f_k − ΔF θ‖ over the last m differences. The candidate is kept only if it lowers the energy
  /// E(x, R(x)) (R(x): the local step) below that of the last accepted iterate; otherwise the plain g_k is taken
  /// and the history restarts, so E never increases and a rejected step costs one extra local step.
  FrameResult solve_frame(double t, Points& x, Rotations& R, const SolveOptions& options) const;

  /// The local step: R_i = argmin Σ_j w_ij ‖(x_i − x_j) − R_i (p_i − p_j)‖² over rotations; returns the ARAP
  /// energy of (x, R).
  double fit_rotations(const Points& x, Rotations& R, int threads) const;
  /// E(x, R) split into its ARAP and target parts (the regulariser is folded into the target part).
  FrameResult energy(const Points& x, const Rotations& R, double t) const;

 private:
  friend class ArapInterpolation;
  /// Factorises A = 2L + diag(pull + regulariser) into `factor`; returns the seconds it took (the caller checks
  /// factor.info()).
  double factorise(const Eigen::VectorXd& pull, const Eigen::VectorXd& regulariser, Factor& factor) const;
  /// Σ_k λ c_k y_k + ε p per vertex: the constant part of the global step's right-hand side for targets y.
  Points pull_of(const Points& y) const;
  void global_step(const Rotations& R, const Points& pull, Points& x, int threads) const;
  void rigid_step(const Points& y, Points& x) const;
  double constraint_energy(const Points& x, const Points& y) const;

  Points rest_;
  std::vector<Edge> edges_;
  // Both directions of every edge, grouped by vertex (CSR): neighbour, weight, rest edge p_i − p_j.
  std::vector<Index> offsets_;
  std::vector<Index> neighbour_;
  std::vector<double> weight_;
  std::vector<Eigen::Vector3d> rest_edge_;
  std::vector<double> rest_edge_energy_;            // Σ_j w_ij ‖p_i − p_j‖² per vertex
  std::vector<Eigen::Vector3d> weighted_edge_sum_;  // Σ_j w_ij (p_i − p_j) per vertex
  Eigen::VectorXd degree_;                          // L_ii = Σ_j w_ij

  std::vector<Target> targets_;
  TargetPath path_ = TargetPath::linear;
  // The rigid path: rotation, centroids and every target's end in S0's frame (p' above).
  Eigen::Quaterniond path_rotation_ = Eigen::Quaterniond::Identity();
  Eigen::RowVector3d path_from_ = Eigen::RowVector3d::Zero(), path_to_ = Eigen::RowVector3d::Zero();
  Points aligned_end_;
  Eigen::VectorXd regulariser_;
  std::vector<Index> unpinned_;  // vertices with ε > 0
  double lambda_ = 0;
  double energy_scale_ = 0;
  Index matched_vertices_ = 0, unpinned_components_ = 0, unpinned_vertices_ = 0, factor_nonzeros_ = 0;
  double factorisation_seconds_ = 0;
  // CHOLMOD's simplicial LDLᵀ: its solve takes the three coordinate columns in one pass over the factor
  // (0.32 ms on the 7207-vertex cat vs 0.81 ms for Eigen's SimplicialLDLT, factorisation 9–14 ms vs 8–20 ms;
  // CholmodSupernodalLLT: 50 ms and 0.9 ms). Its solve is not reentrant: one solve at a time per system.
  Factor factor_;
};

/// As-rigid-as-possible interpolation between the rest shape (t = 0) and a solved end pose (x¹, R¹) at t = 1
/// (gradient-domain shape interpolation: Alexa et al. 2000, Xu et al. 2005, on ARAP's per-vertex frames).
///
/// The end pose's global rotation Q (centroids a → b) is the rigid motion of the part of the shape that moves
/// rigidly (iteratively reweighted Procrustes of the matched vertices p_s → x¹_s, Cauchy weights on the
/// residuals), factored out of every vertex rotation: R¹_i = Q R'_i. The logs of the R'_i are unwrapped along the
/// mesh (each takes the 2π branch nearest its neighbour's, so rotations near π do not split). Each directed
/// edge's end is written in its vertex's rotated frame, u_ij = R¹_iᵀ (x¹_i − x¹_j) (= e_ij = p_i − p_j where vertex
/// i only turned). At time t every edge gets the interpolated rotation applied to the linearly interpolated
/// stretch,
///   d_ij(t) = Q(t) exp(t log R'_i) ((1 − t) e_ij + t u_ij),   Q(t) = slerp(I, Q, t),
/// and the frame is the one global solve
///   x(t) = argmin Σ_i Σ_j w_ij ‖(x_i − x_j) − d_ij(t)‖² + Σ_s μ_s ‖x_s − y_s(t)‖² (+ ε ‖x_i − p_i‖² unpinned)
/// with the matched vertices' rigid-path positions y_s(t) = Q(t)((1 − t)(p − a) + t Qᵀ(x¹ − b)) + a + t (b − a)
/// as soft targets, μ_s = target_weight · λ Σ c · (the vertex's rigidity weight): they place the shape by its
/// rigidly moving part (the edges fix it up to a translation), and a limb that turns against the body, whose
/// rigid path is a chord through its arc, barely pulls. Rotations are interpolated, stretch linearly, so a rigid
/// motion gives rigid frames at every t and a bent limb turns about its joint instead of shortening along the
/// chord. x(0) = rest and x(1) = x¹ exactly (the edges and targets agree there). One back-substitution per frame;
/// not reentrant (the factor's solve): one frame() at a time.
class ArapInterpolation {
 public:
  ArapInterpolation(const ArapSystem& system, const Points& end, const Rotations& end_rotations, double target_weight,
                    int threads);
  Points frame(double t) const;
  /// Q: the end pose's global rotation.
  const Eigen::Quaterniond& global_rotation() const { return global_; }
  double factorisation_seconds() const { return factorisation_seconds_; }

 private:
  const ArapSystem& system_;
  Points end_;
  int threads_ = 1;
  Eigen::Quaterniond global_ = Eigen::Quaterniond::Identity();
  Eigen::RowVector3d from_ = Eigen::RowVector3d::Zero(), to_ = Eigen::RowVector3d::Zero();
  std::vector<Eigen::Vector3d> log_rotation_;  // log R'_i (axis · angle) per vertex
  std::vector<Eigen::Vector3d> end_edge_;      // u_ij per directed edge slot
  std::vector<Index> reverse_;                 // slot of j → i for the slot of i → j
  std::vector<Index> pulled_;                  // vertices with a target (λ Σ c > 0)
  Eigen::VectorXd pull_weight_;                // μ_s per vertex
  Points aligned_end_;                         // Qᵀ (x¹_i − b) per pulled vertex (rows in pulled_ order)
  double factorisation_seconds_ = 0;
  Factor factor_;
};

/// x ↦ rotation · (x − from) + to, the weighted least-squares rigid motion of the rows of `from` onto `to`
/// (Procrustes; translation only when fewer than three non-collinear points fix no rotation).
struct RigidMotion {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::RowVector3d from = Eigen::RowVector3d::Zero(), to = Eigen::RowVector3d::Zero();
};
RigidMotion best_rigid_motion(const Points& from, const Points& to, const Eigen::VectorXd& weight);

/// The rotation R maximising tr(R S) for a covariance S = Σ_j w_ij e_ij e'_ijᵀ: R = V Uᵀ for S = U Σ Vᵀ, with the
/// last singular pair's sign flipped when det(V Uᵀ) < 0 (Sorkine & Alexa, eq. 6 and the reflection fix).
Eigen::Matrix3d closest_rotation(const Eigen::Matrix3d& covariance);

}  // namespace twosq::plugins::arap
