// The numerical core of the `velocity_mlp` deformer (TwoSquared §3.3–3.4, with the details the paper leaves
// open as the authors' 4Deform code has them): a velocity MLP V(x, t) integrated by forward Euler, its six
// losses, and the training loop. Free of plugin plumbing (no SDK types beyond Eigen and the enum names), so the
// losses can be tested against analytic fields. All geometry here is in the normalised training frame.
#pragma once
#include <torch/torch.h>

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "twosq/enum.hpp"

namespace twosq::velocity {

using RowPoints = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;

TWOSQ_ENUM(Activation, relu, softplus);

struct NetworkOptions {
  int width = 256;
  int depth = 8;  ///< hidden layers
  Activation activation = Activation::relu;
  double softplus_beta = 100;  ///< softplus(βx)/β (4Deform's implicit-net choice), only for softplus
  /// The input (x, y, z, t) is concatenated into the middle hidden layer (index depth/2), divided by √2
  /// (IGR / 4Deform); 0 disables the skip.
  bool skip = true;
  /// Fourier features of the position: sin(2ᵏπx), cos(2ᵏπx) of each coordinate for k = 0 … frequencies − 1 are
  /// appended to the input (x, y, z, t), 6 per band (the skip re-injects them too); 0: the plain input. At most 10
  /// (float32 keeps the phase of the highest band, up to 2⁹π · the extent, to 1e-4).
  int frequencies = 0;
};

/// V(x, t): R³ × [0, 1] → R³, a velocity (the Euler step multiplies it by Δt, so any step count integrates
/// the same continuous field).
class VelocityFieldImpl : public torch::nn::Module {
 public:
  explicit VelocityFieldImpl(const NetworkOptions& options);
  /// x: N×3, t: N×1 (or a broadcastable scalar tensor) → N×3.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& t);
  const NetworkOptions& options() const { return options_; }

 private:
  NetworkOptions options_;
  std::vector<torch::nn::Linear> layers_;  // hidden layers, then the 3-wide output
  int skip_at_ = -1;
  // Fourier features as one product: sin(x Bᵀ + c), B's rows 2ᵏπ·e_d, c 0 for the sines and π/2 for the cosines.
  torch::Tensor bands_, phases_;
};
TORCH_MODULE(VelocityField);

/// Per-point Jacobian ∂V/∂x (N×3×3, J[n][c][d] = ∂V_c/∂x_d) by autograd, kept in the graph (create_graph) so
/// losses on it train the network. `x` must require grad and `v` be V(x, ·).
torch::Tensor jacobian(const torch::Tensor& v, const torch::Tensor& x);
/// Per-point Laplacian ΔV (N×3): exact (trace of each component's Hessian by autograd, 9 extra backward
/// passes) or Hutchinson's unbiased estimate zᵀ∇(∇V_c·z) with one Rademacher z per point (3 passes).
TWOSQ_ENUM(LaplacianMode, exact, hutchinson);
torch::Tensor laplacian(const torch::Tensor& jacobian, const torch::Tensor& x, LaplacianMode mode,
                        torch::Generator* generator = nullptr);

/// One normal transport step n′ = normalize(F⁻ᵀ n) for N×3×3 F and N×3 n, computed from the cofactor matrix
/// (F⁻ᵀ = cof F / det F, so a singular F gives no Inf; only det's sign is used). Adds the number of points with
/// det F < 1e-6 (near-singular or inverted) to *near_singular when given.
torch::Tensor transport_normals(const torch::Tensor& F, const torch::Tensor& n, std::int64_t* near_singular = nullptr);

/// The six losses, each a mean over points (and over Euler steps where it is per step).
namespace loss {
/// L_v: ‖(I − αΔ)V‖² per point (summed over xyz).
torch::Tensor smoothness(const torch::Tensor& v, const torch::Tensor& laplacian_v, double alpha);
/// L_o: symmetric Chamfer distance (mean squared nearest distance, both ways) between point sets a and b;
/// with reverse_rows > 0 only the first reverse_rows points of b are matched back to a.
torch::Tensor chamfer(const torch::Tensor& a, const torch::Tensor& b, long reverse_rows = 0);
/// L_o from given nearest pairs: mean ‖a_i − b_{ab_i}‖² + mean ‖c_j − a_{ca_j}‖² (ab: for every row of a the index
/// of its nearest row of b; ca: for every row of c, the index of its nearest row of a). The indices come from a
/// search without gradient; the gradient flows through the pairs' distances (the nearest pairs do not move under
/// an infinitesimal change, except at ties).
torch::Tensor chamfer_pairs(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& ab,
                            const torch::Tensor& c, const torch::Tensor& ca);
/// L_n: normals transported by n′ ∝ F⁻ᵀ n (F = I + Δt J per step), compared with target normals:
/// mean ‖n′/‖n′‖ − n_target‖².
torch::Tensor normal(const torch::Tensor& transported, const torch::Tensor& target);
/// L_s: stretching ‖Pᵀ(FᵀF − I)P‖_F (Frobenius norm, not squared), P = I − nnᵀ the tangent projector of the
/// current normal n, F = I + Δt J.
torch::Tensor stretching(const torch::Tensor& F, const torch::Tensor& normals);
/// L_m: confidence-weighted correspondence Σ C_i ‖x_T,i − y_i‖² / Σ C_i.
torch::Tensor match(const torch::Tensor& x_end, const torch::Tensor& y, const torch::Tensor& confidence);
/// L_d: distortion (½ tr(D²) − ⅙ tr(D)²)², D = ½(J + Jᵀ).
torch::Tensor distortion(const torch::Tensor& J);
}  // namespace loss

/// How L_o finds nearest points. kdtree: each advected batch point's nearest point of all of P1 (an exact k-d tree
/// over P1, built once: the target cloud is fixed) and each of as many P1 samples' nearest batch point (a k-d tree
/// over the batch, built per step), the gradient flowing through those pairs' distances only; O((B + B) log)
/// per step. sampled: the dense B × 4B distance matrix between the batch and 4B random P1 samples (the first B
/// of them matched back), O(B²).
TWOSQ_ENUM(ChamferSearch, kdtree, sampled);

/// Weights (0 disables a term; that is how the ablations run). Defaults: see the plugin's documentation.
struct LossWeights {
  double smoothness = 20, chamfer = 100, normal = 1, stretching = 0.7, match = 100, distortion = 30;
  double alpha = 0.01;  ///< α of L_v
  LaplacianMode laplacian = LaplacianMode::hutchinson;
};

/// Training data in the normalised frame.
struct TrainingData {
  RowPoints source_points, source_normals;   ///< P0: surface samples + vertices, unit normals
  RowPoints target_points, target_normals;   ///< P1
  RowPoints matched_source, matched_target;  ///< correspondences (x_i, y_i)
  Eigen::VectorXf confidence;                ///< C_i ∈ [0, 1]
  RowPoints matched_target_normals;          ///< target normal at y_i (for L_n)
  RowPoints matched_source_normals;          ///< source normal at x_i
};

struct TrainOptions {
  NetworkOptions network;
  LossWeights weights;
  int euler_steps = 5;    ///< T
  int steps = 2000;       ///< optimiser steps
  int batch_size = 1024;  ///< points per step from P0 (and as many matched pairs, and from P1 for L_o)
  /// Of each step's batch_size P0 points and as many matched points, how many carry the Jacobian: the terms built
  /// on ∇V (L_s, L_n, L_d, and a softplus field's L_v) are means over those rows, the others over all rows; the
  /// rest of the batch goes through the network without the Jacobian's passes. 0 (or ≥ batch_size): every row.
  int jacobian_batch_size = 0;
  double learning_rate = 5e-4;
  int decay_every = 2000;  ///< lr × decay_factor every this many steps
  double decay_factor = 0.5;
  double min_learning_rate = 5e-6;
  int warmup_steps = 0;  ///< steps with only L_m and L_v (matching and smoothness) before the others join
  ChamferSearch chamfer_search = ChamferSearch::kdtree;
  double max_skipped_fraction = 0.1;  ///< abort (RunError) when more steps than this had a NaN loss/gradient
  std::uint64_t seed = 0;
  int threads = 1;
};

/// Time spent and state reached, for logs, metrics and benches.
struct TrainReport {
  int steps = 0, skipped_steps = 0;
  /// Per-point Euler steps whose F = I + Δt J had det F below 1e-6 (near-singular or inverted; the normal
  /// transport then uses the cofactor direction with det's sign), summed over all steps.
  std::int64_t near_singular = 0;
  double seconds = 0;
  double final_loss = 0;
  std::vector<double> loss_history;                          ///< total loss per step (NaN steps recorded as NaN)
  std::vector<std::pair<std::string, double>> final_terms;   ///< weighted loss terms at the last step
  std::vector<std::pair<std::string, double>> term_seconds;  ///< time spent per loss term (forward+backward share)
};

/// Trains a field with the six losses: a fresh one (seeded with options.seed), or `start` (e.g. from
/// fit_trajectory), whose parameters are trained in place and returned. `progress(step, loss)` is called after every
/// step (1-based) when set.
VelocityField train(const TrainingData& data, const TrainOptions& options, TrainReport* report = nullptr,
                    const std::function<void(int, double)>& progress = {}, VelocityField start = nullptr);

/// A field fitted to a given trajectory (beyond the paper: a start for train()). `frames` holds T + 1 positions
/// of the same N points at t = k/T (T = options.euler_steps, the first the points themselves); every step draws
/// options.batch_size points at each k and minimises the mean of ‖V(x_k, k/T) − T (x_{k+1} − x_k)‖² (Adam,
/// options.learning_rate, no decay), so a field with zero loss moves those points along the trajectory exactly under
/// train()'s and integrate()'s T-step forward Euler. `report` gets the steps, seconds and the last loss (relative
/// to the mean squared target velocity in final_terms' "relative_fit").
VelocityField fit_trajectory(const std::vector<RowPoints>& frames, const TrainOptions& options, int steps,
                             TrainReport* report = nullptr);

/// Positions of `points` (normalised frame) at times k/frames for k = 0..frames, by forward Euler with
/// Δt = 1/frames on the trained field (no gradient). Returns frames + 1 arrays. `threads` > 0 calls
/// torch::set_num_threads first (0 leaves the current setting).
std::vector<RowPoints> integrate(VelocityField& field, const RowPoints& points, int frames, int threads = 0);
/// The same integration from t = 0 to t_end in `steps` steps of Δt = t_end / steps, recording the positions
/// every `every` steps: 1 + steps / every arrays, the start first.
std::vector<RowPoints> integrate(VelocityField& field, const RowPoints& points, double t_end, int steps, int every,
                                 int threads = 0);
/// The same, handing each recorded array to `record(r, positions)` (r = 0 … steps / every) instead of keeping
/// them: memory stays at one array whatever the step count.
void integrate(VelocityField& field, const RowPoints& points, double t_end, int steps, int every, int threads,
               const std::function<void(int, const RowPoints&)>& record);

}  // namespace twosq::velocity
