#include "twosq/arap/arap_system.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"

namespace twosq::plugins::arap {

namespace {

std::string mesh_label(const Mesh& mesh) { return mesh.name.empty() ? "the source mesh" : "'" + mesh.name + "'"; }

// Union-find over vertex ids (path halving).
Index find_root(std::vector<Index>& parent, Index v) {
  while (parent[std::size_t(v)] != v) {
    parent[std::size_t(v)] = parent[std::size_t(parent[std::size_t(v)])];
    v = parent[std::size_t(v)];
  }
  return v;
}

}  // namespace

Eigen::Matrix3d closest_rotation(const Eigen::Matrix3d& covariance) {
  // Fast path (as CGAL's Deformation_Eigen_polar_closest_rotation_traits_3): with S = U Σ Vᵀ, SᵀS = V Σ² Vᵀ has a
  // closed-form eigen decomposition and R = V Uᵀ = V Σ⁻¹ Vᵀ Sᵀ. Squaring S squares its condition number, so this
  // is used only when σ_min / σ_max ≥ 1e-3 and det S > 0 (no reflection to fix); otherwise the SVD below.
  const Eigen::Matrix3d& s = covariance;
  if (s.determinant() > 0) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
    eig.computeDirect(s.transpose() * s);
    const Eigen::Vector3d& lambda = eig.eigenvalues();  // ascending
    if (lambda[0] > 1e-6 * lambda[2]) {
      const Eigen::Matrix3d& v = eig.eigenvectors();
      const Eigen::Matrix3d r = v * lambda.cwiseSqrt().cwiseInverse().asDiagonal() * v.transpose() * s.transpose();
      if (std::abs(r.squaredNorm() - 3) < 1e-6 && r.determinant() > 0) return r;
    }
  }
  // 3×3 and square: the QR preconditioner only costs time.
  const Eigen::JacobiSVD<Eigen::Matrix3d, Eigen::NoQRPreconditioner> svd(covariance,
                                                                         Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d u = svd.matrixU();
  const Eigen::Matrix3d& v = svd.matrixV();
  Eigen::Matrix3d r = v * u.transpose();
  if (r.determinant() < 0) {  // a reflection: flip the pair of the smallest singular value (sorted last)
    u.col(2) *= -1;
    r = v * u.transpose();
  }
  return r;
}

std::vector<Edge> edge_weights(const Mesh& mesh, Weighting weighting) {
  const Points& p = mesh.vertices;
  std::vector<Edge> halves;  // one entry per (triangle, edge); merged below
  halves.reserve(std::size_t(3 * mesh.num_triangles()));
  Index degenerate = 0;
  std::string first_cause;
  for (Index f = 0; f < mesh.num_triangles(); ++f) {
    if (weighting == Weighting::cotangent) {
      // Two coincident corners: the angles, hence the cotangents, are undefined.
      std::string cause;
      for (int k = 0; k < 3 && cause.empty(); ++k) {
        const Index a = mesh.triangles(f, k), b = mesh.triangles(f, (k + 1) % 3);
        if (p.row(a) == p.row(b))
          cause = "triangle " + std::to_string(f) + " of " + mesh_label(mesh) + " is degenerate (vertices " +
                  std::to_string(a) + " and " + std::to_string(b) + " coincide)";
      }
      if (!cause.empty()) {
        if (degenerate++ == 0) first_cause = cause;
        continue;
      }
    }
    for (int corner = 0; corner < 3; ++corner) {
      // The corner at v and the edge (a, b) opposite it.
      const Index v = mesh.triangles(f, corner), a = mesh.triangles(f, (corner + 1) % 3),
                  b = mesh.triangles(f, (corner + 2) % 3);
      if (a == b) continue;
      double w = 1.0;
      if (weighting == Weighting::cotangent) {
        const Eigen::RowVector3d ea = p.row(a) - p.row(v), eb = p.row(b) - p.row(v);
        const double cot = ea.dot(eb) / ea.cross(eb).norm();  // ±∞ for a flat (collinear) corner: clamped
        // NaN only when the products overflow (coordinates beyond ~1e150): no usable weight from this corner.
        w = std::isnan(cot) ? 0.0 : 0.5 * std::clamp(cot, 0.0, max_cotangent);
      }
      halves.push_back({std::min(a, b), std::max(a, b), w});
    }
  }
  if (degenerate > 0)
    throw InputError("ceres_arap: " + first_cause + ", so its cotangent weights are undefined (" +
                     std::to_string(degenerate) + " such triangle" + (degenerate == 1 ? "" : "s") +
                     "); remove them or use weights: uniform");
  std::sort(halves.begin(), halves.end(),
            [](const Edge& x, const Edge& y) { return x.i != y.i ? x.i < y.i : x.j < y.j; });
  std::vector<Edge> edges;
  for (const Edge& h : halves) {
    if (!edges.empty() && edges.back().i == h.i && edges.back().j == h.j) {
      if (weighting == Weighting::cotangent) edges.back().weight += h.weight;
    } else {
      edges.push_back(h);
    }
  }
  if (weighting == Weighting::cotangent)
    for (Edge& e : edges) e.weight = std::max(e.weight, min_edge_weight);
  return edges;
}

ArapSystem::ArapSystem(const Mesh& source, const Points& target_vertices, const Correspondences& c, Weighting weighting,
                       double constraint_weight, TargetPath path)
    : rest_(source.vertices), edges_(edge_weights(source, weighting)), path_(path) {
  const Index n = rest_.rows();

  // Both directions of every edge, grouped by vertex.
  offsets_.assign(std::size_t(n + 1), 0);
  for (const Edge& e : edges_) ++offsets_[std::size_t(e.i + 1)], ++offsets_[std::size_t(e.j + 1)];
  std::partial_sum(offsets_.begin(), offsets_.end(), offsets_.begin());
  const std::size_t directed = std::size_t(offsets_.back());
  neighbour_.resize(directed), weight_.resize(directed), rest_edge_.resize(directed);
  std::vector<Index> fill(offsets_.begin(), offsets_.end() - 1);
  auto add = [&](Index from, Index to, double w) {
    const std::size_t slot = std::size_t(fill[std::size_t(from)]++);
    neighbour_[slot] = to, weight_[slot] = w;
    rest_edge_[slot] = (rest_.row(from) - rest_.row(to)).transpose();
  };
  for (const Edge& e : edges_) add(e.i, e.j, e.weight), add(e.j, e.i, e.weight);
  rest_edge_energy_.assign(std::size_t(n), 0.0);
  weighted_edge_sum_.assign(std::size_t(n), Eigen::Vector3d::Zero());
  degree_ = Eigen::VectorXd::Zero(n);
  Eigen::VectorXd& degree = degree_;
  for (Index i = 0; i < n; ++i)
    for (Index a = offsets_[std::size_t(i)]; a < offsets_[std::size_t(i + 1)]; ++a) {
      degree[i] += weight_[std::size_t(a)];
      rest_edge_energy_[std::size_t(i)] += weight_[std::size_t(a)] * rest_edge_[std::size_t(a)].squaredNorm();
      weighted_edge_sum_[std::size_t(i)] += weight_[std::size_t(a)] * rest_edge_[std::size_t(a)];
    }
  energy_scale_ = std::accumulate(rest_edge_energy_.begin(), rest_edge_energy_.end(), 0.0);
  double stiffness = n > 0 ? 2 * degree.mean() : 0.0;  // mean(2 L_ii): the ARAP stiffness of an average vertex
  if (!(stiffness > 0)) stiffness = 1;                 // no edges at all: targets alone decide
  lambda_ = constraint_weight * stiffness;

  // Targets with positive confidence (several per vertex add up).
  Eigen::VectorXd pull = Eigen::VectorXd::Zero(n);  // Σ_k λ c_k per vertex
  for (Index k = 0; k < c.size(); ++k) {
    if (!(c.confidence[k] > 0)) continue;
    const Index s = c.source[k];
    const double w = lambda_ * double(c.confidence[k]);
    targets_.push_back({s, w, rest_.row(s), target_vertices.row(c.target[k])});
    pull[s] += w;
  }
  if (targets_.empty())
    throw InputError("ceres_arap: no correspondence has a positive confidence (all " + std::to_string(c.size()) +
                     " are 0), so nothing pulls the shape and the ARAP system is singular (free to translate)");
  matched_vertices_ = Index((pull.array() > 0).count());
  if (path_ == TargetPath::rigid) {
    Points start(Index(targets_.size()), 3), end(Index(targets_.size()), 3);
    Eigen::VectorXd w(Index(targets_.size()));
    for (std::size_t k = 0; k < targets_.size(); ++k)
      start.row(Index(k)) = targets_[k].start, end.row(Index(k)) = targets_[k].end, w[Index(k)] = targets_[k].weight;
    const RigidMotion m = best_rigid_motion(start, end, w);
    path_rotation_ = Eigen::Quaterniond(m.rotation);
    path_from_ = m.from, path_to_ = m.to;
    aligned_end_ = ((end.rowwise() - path_to_) * m.rotation).rowwise() + path_from_;  // rows: Qᵀ (q − b) + a
  }

  // Components without any target keep their rest position through a tiny regulariser.
  std::vector<Index> parent(static_cast<std::size_t>(n));
  std::iota(parent.begin(), parent.end(), Index(0));
  for (const Edge& e : edges_) parent[std::size_t(find_root(parent, e.i))] = find_root(parent, e.j);
  std::vector<char> pinned(std::size_t(n), 0), seen(std::size_t(n), 0);
  for (Index i = 0; i < n; ++i)
    if (pull[i] > 0) pinned[std::size_t(find_root(parent, i))] = 1;
  regulariser_ = Eigen::VectorXd::Zero(n);
  for (Index i = 0; i < n; ++i) {
    const Index root = find_root(parent, i);
    if (pinned[std::size_t(root)]) continue;
    regulariser_[i] = unpinned_regulariser * stiffness;
    unpinned_.push_back(i);
    if (!seen[std::size_t(root)]) seen[std::size_t(root)] = 1, ++unpinned_components_;
  }
  unpinned_vertices_ = Index(unpinned_.size());

  // A = 2L + diag(Σ λ c + ε), factorised once.
  factorisation_seconds_ = factorise(pull, regulariser_, factor_);
  if (factor_.info() != Eigen::Success)
    // Unreachable for finite input: A is symmetric, weakly diagonally dominant with positive weights and
    // anchored in every component, hence positive definite. Kept as a guard with the cause spelled out.
    throw InputError("ceres_arap: factorising the " + std::to_string(n) + "×" + std::to_string(n) +
                     " global-step matrix 2L + λ·diag(c) failed (CHOLMOD LDLᵀ: " +
                     (factor_.info() == Eigen::NumericalIssue ? "zero pivot" : "invalid input") +
                     "): the matrix is not positive definite, which needs non-finite vertex positions or weights");
  factor_nonzeros_ = Index(factor_.cholmod().lnz);
}

double ArapSystem::factorise(const Eigen::VectorXd& pull, const Eigen::VectorXd& regulariser, Factor& factor) const {
  const Index n = num_vertices();
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(std::size_t(n) + 2 * edges_.size());
  for (Index i = 0; i < n; ++i) entries.emplace_back(i, i, 2 * degree_[i] + pull[i] + regulariser[i]);
  for (const Edge& e : edges_)
    entries.emplace_back(e.i, e.j, -2 * e.weight), entries.emplace_back(e.j, e.i, -2 * e.weight);
  Eigen::SparseMatrix<double> matrix(n, n);
  matrix.setFromTriplets(entries.begin(), entries.end());
  const auto start = std::chrono::steady_clock::now();
  factor.compute(matrix);
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

Points ArapSystem::target_positions(double t) const {
  const Index m = Index(targets_.size());
  Points y(m, 3);
  if (path_ == TargetPath::linear) {
    for (Index k = 0; k < m; ++k)
      y.row(k) = (1 - t) * targets_[std::size_t(k)].start + t * targets_[std::size_t(k)].end;
    return y;
  }
  if (t == 1) {  // exact at the end (slerp and the centroid path agree with q only up to rounding)
    for (Index k = 0; k < m; ++k) y.row(k) = targets_[std::size_t(k)].end;
    return y;
  }
  const Eigen::Matrix3d q = Eigen::Quaterniond::Identity().slerp(t, path_rotation_).toRotationMatrix();
  const Eigen::RowVector3d centre = path_from_ + t * (path_to_ - path_from_);
  for (Index k = 0; k < m; ++k) {
    const Eigen::RowVector3d local =
        (1 - t) * (targets_[std::size_t(k)].start - path_from_) + t * (aligned_end_.row(k) - path_from_);
    y.row(k) = local * q.transpose() + centre;
  }
  return y;
}

Points ArapSystem::pull_of(const Points& y) const {
  Points pull = Points::Zero(num_vertices(), 3);
  for (std::size_t k = 0; k < targets_.size(); ++k)
    pull.row(targets_[k].vertex) += targets_[k].weight * y.row(Index(k));
  for (Index i : unpinned_) pull.row(i) += regulariser_[i] * rest_.row(i);
  return pull;
}

double ArapSystem::fit_rotations(const Points& x, Rotations& R, int threads) const {
  const Index n = num_vertices();
  R.resize(std::size_t(n));
  // Per-vertex energies summed serially afterwards: the total (and so early termination) must not depend on
  // how the threads' partial sums are combined.
  std::vector<double> energy(static_cast<std::size_t>(n));
#pragma omp parallel for num_threads(threads) if (threads > 1) schedule(static)
  for (Index i = 0; i < n; ++i) {
    Eigen::Matrix3d s = Eigen::Matrix3d::Zero();
    double deformed = 0;
    const Eigen::Vector3d xi = x.row(i).transpose();
    for (Index a = offsets_[std::size_t(i)]; a < offsets_[std::size_t(i + 1)]; ++a) {
      const Eigen::Vector3d e = xi - x.row(neighbour_[std::size_t(a)]).transpose();
      const double w = weight_[std::size_t(a)];
      s.noalias() += (w * rest_edge_[std::size_t(a)]) * e.transpose();
      deformed += w * e.squaredNorm();
    }
    R[std::size_t(i)] = closest_rotation(s);
    // Σ_j w ‖e' − R e‖² = Σ w‖e'‖² + Σ w‖e‖² − 2 tr(R S)
    energy[std::size_t(i)] =
        std::max(0.0, deformed + rest_edge_energy_[std::size_t(i)] - 2 * (R[std::size_t(i)] * s).trace());
  }
  return std::accumulate(energy.begin(), energy.end(), 0.0);
}

double ArapSystem::constraint_energy(const Points& x, const Points& y) const {
  double e = 0;
  for (std::size_t k = 0; k < targets_.size(); ++k)
    e += targets_[k].weight * (x.row(targets_[k].vertex) - y.row(Index(k))).squaredNorm();
  for (Index i : unpinned_) e += regulariser_[i] * (x.row(i) - rest_.row(i)).squaredNorm();
  return e;
}

FrameResult ArapSystem::energy(const Points& x, const Rotations& R, double t) const {
  FrameResult r;
  for (Index i = 0; i < num_vertices(); ++i)
    for (Index a = offsets_[std::size_t(i)]; a < offsets_[std::size_t(i + 1)]; ++a)
      r.arap_energy += weight_[std::size_t(a)] * ((x.row(i) - x.row(neighbour_[std::size_t(a)])).transpose() -
                                                  R[std::size_t(i)] * rest_edge_[std::size_t(a)])
                                                     .squaredNorm();
  r.constraint_energy = constraint_energy(x, target_positions(t));
  r.energy = r.arap_energy + r.constraint_energy;
  return r;
}

void ArapSystem::global_step(const Rotations& R, const Points& pull, Points& x, int threads) const {
  const Index n = num_vertices();
  // b_i = Σ_j w_ij (R_i + R_j)(p_i − p_j) + Σ_k λ c_k y_k + ε p_i, with Σ_j w_ij R_i (p_i − p_j) = R_i Σ_j w_ij e_ij.
  Eigen::MatrixXd b(n, 3);
#pragma omp parallel for num_threads(threads) if (threads > 1) schedule(static)
  for (Index i = 0; i < n; ++i) {
    Eigen::Vector3d acc = R[std::size_t(i)] * weighted_edge_sum_[std::size_t(i)];
    for (Index a = offsets_[std::size_t(i)]; a < offsets_[std::size_t(i + 1)]; ++a)
      acc.noalias() +=
          R[std::size_t(neighbour_[std::size_t(a)])] * (weight_[std::size_t(a)] * rest_edge_[std::size_t(a)]);
    b.row(i) = acc.transpose() + pull.row(i);
  }
  x = factor_.solve(b);
}

RigidMotion best_rigid_motion(const Points& from, const Points& to, const Eigen::VectorXd& weight) {
  RigidMotion m;
  const double total = weight.sum();
  m.from = (weight.transpose() * from) / total;
  m.to = (weight.transpose() * to) / total;
  const Eigen::Matrix3d s = (from.rowwise() - m.from).transpose() * weight.asDiagonal() * (to.rowwise() - m.to);
  const Eigen::JacobiSVD<Eigen::Matrix3d, Eigen::NoQRPreconditioner> svd(s, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d sigma = svd.singularValues();
  // Fewer than three non-collinear points leave the rotation undetermined: translate only.
  if (sigma[0] > 0 && sigma[1] > 1e-9 * sigma[0]) {
    Eigen::Matrix3d u = svd.matrixU();
    m.rotation = svd.matrixV() * u.transpose();
    if (m.rotation.determinant() < 0) {
      u.col(2) *= -1;
      m.rotation = svd.matrixV() * u.transpose();
    }
  }
  return m;
}

void ArapSystem::rigid_step(const Points& y, Points& x) const {
  // Weighted Procrustes of the pulled vertices onto their targets (plus the regularised ones onto their rest
  // positions, so that the step is exactly optimal for every non-ARAP term).
  const Index m = Index(targets_.size()), u = Index(unpinned_.size());
  Points from(m + u, 3), to(m + u, 3);
  Eigen::VectorXd w(m + u);
  for (Index k = 0; k < m; ++k)
    from.row(k) = x.row(targets_[std::size_t(k)].vertex), to.row(k) = y.row(k), w[k] = targets_[std::size_t(k)].weight;
  for (Index k = 0; k < u; ++k) {
    const Index i = unpinned_[std::size_t(k)];
    from.row(m + k) = x.row(i), to.row(m + k) = rest_.row(i), w[m + k] = regulariser_[i];
  }
  const RigidMotion motion = best_rigid_motion(from, to, w);
  x = ((x.rowwise() - motion.from) * motion.rotation.transpose()).rowwise() + motion.to;
}

FrameResult ArapSystem::solve_frame(double t, Points& x, Rotations& R, const SolveOptions& options) const {
  const bool accelerated = options.anderson_depth > 0;
  // The energy of the warm start: needed to test convergence after the first iteration and by the safeguard.
  const Points y = target_positions(t), pull = pull_of(y);
  double previous = options.tolerance > 0 || accelerated ? energy(x, R, t).energy : 0.0;
  FrameResult r;
  // Anderson history: columns are differences of consecutive residuals f = G(x) − x and of images G(x).
  const Index size = 3 * num_vertices(), depth = options.anderson_depth;
  Eigen::MatrixXd delta_f, delta_g;
  Eigen::VectorXd last_f, last_g;
  Index stored = 0, next_column = 0;
  if (accelerated) delta_f.resize(size, depth), delta_g.resize(size, depth);
  Points g;
  Rotations candidate_rotations;
  for (int it = 1; it <= options.iterations; ++it) {
    r.iterations = it;
    g = x;
    global_step(R, pull, g, options.threads);
    rigid_step(y, g);
    bool accepted = false;
    if (accelerated) {
      const Eigen::Map<const Eigen::VectorXd> gv(g.data(), size), xv(x.data(), size);
      const Eigen::VectorXd f = gv - xv;
      if (last_f.size() == size) {
        delta_f.col(next_column) = f - last_f;
        delta_g.col(next_column) = gv - last_g;
        next_column = (next_column + 1) % depth;
        stored = std::min(stored + 1, depth);
      }
      last_f = f, last_g = gv;
      if (stored > 0) {
        // θ from the normal equations of the m×m least-squares problem (relative ridge against collinear columns).
        const auto df = delta_f.leftCols(stored);
        Eigen::MatrixXd normal = df.transpose() * df;
        const double scale = normal.diagonal().maxCoeff();
        normal.diagonal().array() += 1e-12 * scale;
        Points accelerated_x(num_vertices(), 3);
        if (scale > 0)
          Eigen::Map<Eigen::VectorXd>(accelerated_x.data(), size) =
              gv - delta_g.leftCols(stored) * normal.ldlt().solve(df.transpose() * f);
        if (scale > 0 && accelerated_x.allFinite()) {
          const double arap = fit_rotations(accelerated_x, candidate_rotations, options.threads);
          const double e = arap + constraint_energy(accelerated_x, y);
          if (e < previous) {
            x = std::move(accelerated_x), R.swap(candidate_rotations);
            r.arap_energy = arap, r.constraint_energy = e - arap, r.energy = e;
            accepted = true;
          }
        }
        if (!accepted) stored = 0, next_column = 0;  // restart the history from the plain iterate
      }
    }
    if (!accepted) {
      x = g;
      r.arap_energy = fit_rotations(x, R, options.threads);
      r.constraint_energy = constraint_energy(x, y);
      r.energy = r.arap_energy + r.constraint_energy;
    }
    if (options.tolerance > 0 && previous - r.energy <= options.tolerance * previous) break;
    previous = r.energy;
  }
  return r;
}

}  // namespace twosq::plugins::arap

namespace twosq::plugins::arap {

namespace {
constexpr int kRobustIterations = 10;  // reweighted Procrustes fits of the end pose's rigid part
}  // namespace

ArapInterpolation::ArapInterpolation(const ArapSystem& system, const Points& end, const Rotations& end_rotations,
                                     double target_weight, int threads)
    : system_(system), end_(end), threads_(threads) {
  const Index n = system.num_vertices();
  const Points& p = system.rest_;

  // λ Σ_k c_k per vertex (several targets on one vertex add up; they all start at p_s and end at x¹_s); scaled by
  // target_weight and the rigidity weight below.
  pull_weight_ = Eigen::VectorXd::Zero(n);
  for (const auto& target : system.targets_) pull_weight_[target.vertex] += target.weight;
  for (Index i = 0; i < n; ++i)
    if (pull_weight_[i] > 0) pulled_.push_back(i);

  // Q, a, b: the rigid motion of the part of the shape that moves rigidly from p to x¹, by iteratively
  // reweighted Procrustes (Cauchy weights 1/(1 + (r/σ)²) on each vertex's residual r after the fit, σ their
  // weighted median). A limb that turns against the body gets a low weight: its targets' rigid path is a chord
  // through its arc, and pulling the in-betweens towards it (or centring the shape on it) would shift the body.
  const Index m = Index(pulled_.size());
  Points start(m, 3), finish(m, 3);
  Eigen::VectorXd confidence(m), w(m);
  for (Index k = 0; k < m; ++k) {
    const Index i = pulled_[std::size_t(k)];
    start.row(k) = p.row(i), finish.row(k) = end.row(i), confidence[k] = pull_weight_[i];
  }
  w = confidence;
  const double size = m > 0 ? bounding_box_diagonal(start) : 0.0;
  RigidMotion motion;
  for (int iteration = 0; iteration < kRobustIterations; ++iteration) {
    motion = best_rigid_motion(start, finish, w);
    const Eigen::VectorXd r =
        (((start.rowwise() - motion.from) * motion.rotation.transpose()).rowwise() + motion.to - finish)
            .rowwise()
            .norm();
    std::vector<Index> order{};
    order.resize(std::size_t(m));
    std::iota(order.begin(), order.end(), Index(0));
    std::sort(order.begin(), order.end(), [&](Index x, Index y) { return r[x] < r[y]; });
    double half = 0.5 * confidence.sum(), sigma = 0;
    for (Index k : order)
      if ((half -= confidence[k]) <= 0) {
        sigma = r[k];
        break;
      }
    // Half of it moves rigidly to rounding (a rigid motion, or a rigid body with moving limbs): keep this fit.
    if (!(sigma > 1e-9 * size)) break;
    w = confidence.array() / (1 + (r.array() / sigma).square());
  }
  for (Index k = 0; k < m; ++k) pull_weight_[pulled_[std::size_t(k)]] = target_weight * w[k];
  global_ = Eigen::Quaterniond(motion.rotation).normalized();
  from_ = motion.from, to_ = motion.to;
  aligned_end_ = (finish.rowwise() - to_) * motion.rotation;  // rows: Qᵀ (x¹ − b)

  // log R'_i = log(Qᵀ R¹_i) and u_ij = R¹_iᵀ (x¹_i − x¹_j).
  const Eigen::Matrix3d qt = motion.rotation.transpose();
  log_rotation_.resize(std::size_t(n));
  end_edge_.resize(system.neighbour_.size());
  reverse_.resize(system.neighbour_.size());
  for (Index i = 0; i < n; ++i) {
    const Eigen::AngleAxisd relative(qt * end_rotations[std::size_t(i)]);
    log_rotation_[std::size_t(i)] = relative.angle() * relative.axis();
    const Eigen::Matrix3d rt = end_rotations[std::size_t(i)].transpose();
    for (Index a = system.offsets_[std::size_t(i)]; a < system.offsets_[std::size_t(i + 1)]; ++a) {
      const Index j = system.neighbour_[std::size_t(a)];
      end_edge_[std::size_t(a)] = rt * (end.row(i) - end.row(j)).transpose();
      // The slot of j → i: neighbours of j are few (the CSR row is the mesh's 1-ring).
      for (Index b = system.offsets_[std::size_t(j)]; b < system.offsets_[std::size_t(j + 1)]; ++b)
        if (system.neighbour_[std::size_t(b)] == i) reverse_[std::size_t(a)] = b;
    }
  }

  // A rotation's log is defined up to turns of 2π about its axis: θn and (θ − 2π)n are the same rotation, and
  // near θ = π two neighbouring vertices can take opposite ones (179° one way, 179° the other), which would tear
  // the in-betweens apart. Unwrap them along the mesh: breadth first from the most rigid vertex of each connected
  // component, every vertex takes the branch nearest to the vertex it was reached from.
  {
    std::vector<Index> order{};
    order.resize(std::size_t(n));
    std::iota(order.begin(), order.end(), Index(0));
    std::sort(order.begin(), order.end(), [&](Index x, Index y) {
      return log_rotation_[std::size_t(x)].norm() < log_rotation_[std::size_t(y)].norm();
    });
    std::vector<char> done(std::size_t(n), 0);
    std::vector<Index> queue;
    for (Index seed : order) {
      if (done[std::size_t(seed)]) continue;
      done[std::size_t(seed)] = 1;
      queue.assign(1, seed);
      for (std::size_t head = 0; head < queue.size(); ++head) {
        const Index j = queue[head];
        for (Index a = system.offsets_[std::size_t(j)]; a < system.offsets_[std::size_t(j + 1)]; ++a) {
          const Index i = system.neighbour_[std::size_t(a)];
          if (done[std::size_t(i)]) continue;
          done[std::size_t(i)] = 1;
          queue.push_back(i);
          Eigen::Vector3d& omega = log_rotation_[std::size_t(i)];
          const double angle = omega.norm();
          if (!(angle > 0)) continue;
          const Eigen::Vector3d turn = (2 * M_PI / angle) * omega;  // one full turn about the axis
          const Eigen::Vector3d& reference = log_rotation_[std::size_t(j)];
          Eigen::Vector3d best = omega;
          for (const Eigen::Vector3d& candidate : {Eigen::Vector3d(omega - turn), Eigen::Vector3d(omega + turn)})
            if ((candidate - reference).squaredNorm() < (best - reference).squaredNorm()) best = candidate;
          omega = best;
        }
      }
    }
  }

  // A = 2L + diag(μ Σ c + ε): the system's matrix with the interpolation's target stiffness.
  factorisation_seconds_ = system.factorise(pull_weight_, system.regulariser_, factor_);
  if (factor_.info() != Eigen::Success)
    throw InputError("ceres_arap: factorising the " + std::to_string(n) + "×" + std::to_string(n) +
                     " interpolation matrix 2L + μ·diag(c) failed: the end pose or the weights are not finite");
}

Points ArapInterpolation::frame(double t) const {
  if (t <= 0) return system_.rest_;
  if (t >= 1) return end_;
  const Index n = system_.num_vertices();
  const Eigen::Matrix3d q = Eigen::Quaterniond::Identity().slerp(t, global_).toRotationMatrix();
  // d_ij(t) per directed slot.
  std::vector<Eigen::Vector3d> d(system_.neighbour_.size());
#pragma omp parallel for num_threads(threads_) if (threads_ > 1) schedule(static)
  for (Index i = 0; i < n; ++i) {
    const Eigen::Vector3d& omega = log_rotation_[std::size_t(i)];
    const double angle = omega.norm();
    const Eigen::Matrix3d r =
        angle > 0 ? Eigen::Matrix3d(q * Eigen::AngleAxisd(t * angle, omega / angle).toRotationMatrix()) : q;
    for (Index a = system_.offsets_[std::size_t(i)]; a < system_.offsets_[std::size_t(i + 1)]; ++a)
      d[std::size_t(a)] = r * ((1 - t) * system_.rest_edge_[std::size_t(a)] + t * end_edge_[std::size_t(a)]);
  }
  // b_i = Σ_j w_ij (d_ij − d_ji) + μ c y_i + ε p_i.
  Eigen::MatrixXd b(n, 3);
#pragma omp parallel for num_threads(threads_) if (threads_ > 1) schedule(static)
  for (Index i = 0; i < n; ++i) {
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();
    for (Index a = system_.offsets_[std::size_t(i)]; a < system_.offsets_[std::size_t(i + 1)]; ++a)
      acc.noalias() += system_.weight_[std::size_t(a)] * (d[std::size_t(a)] - d[std::size_t(reverse_[std::size_t(a)])]);
    b.row(i) = acc.transpose() + system_.regulariser_[i] * system_.rest_.row(i);
  }
  const Eigen::RowVector3d centre = from_ + t * (to_ - from_);
  for (std::size_t k = 0; k < pulled_.size(); ++k) {
    const Index i = pulled_[k];
    const Eigen::RowVector3d local = (1 - t) * (system_.rest_.row(i) - from_) + t * aligned_end_.row(Index(k));
    b.row(i) += pull_weight_[i] * (local * q.transpose() + centre);
  }
  return factor_.solve(b);
}

}  // namespace twosq::plugins::arap
