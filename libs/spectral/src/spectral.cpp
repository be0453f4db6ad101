// twosquared::spectral: cotangent Laplacian assembly, the Laplace–Beltrami eigenbasis (dense for small
// meshes, Spectra shift-invert Lanczos on a sparse LDLᵀ factorisation otherwise) and the process-wide cache.
//
// Factorisation. W − σM (σ < 0) is symmetric positive definite and is factorised once; Lanczos then does one
// triangular solve per step (253 for k = 100, 503 for k = 200). Measured on TOSCA_r5k_isometric/cat0.off
// (5000 vertices, Release, 2 cores): one solve takes 0.09 ms with CHOLMOD's simplicial LDLᵀ against 0.16 ms
// with Eigen's SimplicialLDLT (factorisation 6 ms vs 5 ms; CholmodSupernodalLLT: 120–150 ms and 0.21 ms).
// The whole basis takes about 0.2 s (k = 100) and 0.65 s (k = 200) with either simplicial factor — the
// Lanczos orthogonalisation dominates — so CholmodSimplicialLDLT is kept for its faster solves.
#include "twosq/spectral/spectral.hpp"

#include <Spectra/MatOp/SparseSymMatProd.h>
#include <Spectra/SymGEigsShiftSolver.h>

#include <Eigen/CholmodSupport>
#include <Eigen/Geometry>        // cross(): without it the failure shows at link time, not compile time
#include <Eigen/SparseCholesky>  // SimplicialLDLT: the inertia check
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <future>
#include <list>
#include <mutex>
#include <numeric>
#include <vector>

#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/resources.hpp"

namespace twosq::spectral {

namespace {

using Triplet = Eigen::Triplet<double>;

// ---- assembly ---------------------------------------------------------------------------------------------

/// Union-find with path halving (components of the non-isolated vertices).
struct DisjointSets {
  explicit DisjointSets(Index n) : parent(std::size_t(n)) { std::iota(parent.begin(), parent.end(), Index(0)); }
  Index find(Index i) {
    while (parent[std::size_t(i)] != i) i = parent[std::size_t(i)] = parent[std::size_t(parent[std::size_t(i)])];
    return i;
  }
  void unite(Index a, Index b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::size_t(std::max(a, b))] = std::min(a, b);
  }
  std::vector<Index> parent;
};

// ---- the eigensolvers -------------------------------------------------------------------------------------

/// Spectra's operation y = (W − σM)⁻¹ x, factorised once per shift (each Spectra solver sets the shift in its
/// constructor; a second solver with the same shift reuses the factor). Factor: an Eigen sparse LDLᵀ solver.
template <class Factor>
class ShiftInvertOp {
 public:
  using Scalar = double;
  ShiftInvertOp(const SparseMatrix& stiffness, const SparseMatrix& mass) : stiffness_(stiffness), mass_(mass) {}
  Index rows() const { return stiffness_.rows(); }
  Index cols() const { return stiffness_.cols(); }
  void set_shift(double sigma) {
    if (factored_ && sigma == sigma_) return;
    factored_ = false, sigma_ = sigma;
    const SparseMatrix shifted = stiffness_ - sigma * mass_;
    factor_.compute(shifted);
    if (factor_.info() != Eigen::Success)
      throw RunError("the sparse LDLT factorisation of W - sigma M (sigma = " + format_number(sigma, 6) +
                     ") failed; the mesh's stiffness matrix is not positive semi-definite");
    factored_ = true;
  }
  void perform_op(const double* x, double* y) const {
    Eigen::Map<Eigen::VectorXd>(y, rows()) = factor_.solve(Eigen::Map<const Eigen::VectorXd>(x, rows()));
  }

 private:
  const SparseMatrix& stiffness_;
  const SparseMatrix& mass_;
  Factor factor_;
  bool factored_ = false;
  double sigma_ = 0;
};

// See the measurements at the top of the file.
using Factorisation = Eigen::CholmodSimplicialLDLT<SparseMatrix>;

struct Eigenpairs {
  Eigen::VectorXd values;   // k ascending
  Eigen::MatrixXd vectors;  // m×k, M-orthonormal
  int iterations = 0;
};

Eigenpairs solve_dense(const SparseMatrix& stiffness, const SparseMatrix& mass, int k) {
  const Eigen::MatrixXd W(stiffness), M(mass);
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> solver(W, M, Eigen::ComputeEigenvectors | Eigen::Ax_lBx);
  if (solver.info() != Eigen::Success)
    throw RunError("the dense generalized eigensolver failed on the " + std::to_string(W.rows()) +
                   "-vertex Laplacian (mass matrix not positive definite?)");
  // Eigen returns all eigenvalues ascending with eigenvectors normalised to VᵀMV = I.
  return {solver.eigenvalues().head(k), solver.eigenvectors().leftCols(k), 0};
}

/// Sylvester's law of inertia: the number of eigenvalues of W φ = λ M φ below τ is the number of negative pivots
/// of an LDLᵀ factorisation of W − τM (no pivoting is needed unless a pivot is exactly zero). −1: unknown.
Index eigenvalues_below(const SparseMatrix& stiffness, const SparseMatrix& mass, double tau) {
  const SparseMatrix shifted = stiffness - tau * mass;
  const Eigen::SimplicialLDLT<SparseMatrix> factor(shifted);
  if (factor.info() != Eigen::Success) return -1;
  return Index((factor.vectorD().array() < 0).count());
}

// Lanczos from one start vector sees one direction per distinct eigenvalue in exact arithmetic; copies of an
// exactly repeated eigenvalue (symmetric meshes: the icosphere's 3- and 5-fold groups) only appear through
// rounding, and a converged run can skip one and return a larger eigenvalue in its place (measured: k = 36 on
// icosphere(3) missed one of the l = 5 group). So every Lanczos result is checked by inertia: the count of
// eigenvalues below τ (just below the largest found, past any rounding split of its group) must equal the
// count of found ones below τ. A miss is solved again with that many more eigenpairs (plus a margin), twice
// at most. Cost: one more sparse LDLᵀ (~5 ms at 5000 vertices).
constexpr int kInertiaAttempts = 3;

Eigenpairs solve_lanczos(const SparseMatrix& stiffness, const SparseMatrix& mass, int k, const BasisOptions& o) {
  const Index m = stiffness.rows();
  auto automatic_subspace = [&](Index nev) { return std::min<Index>(m, std::max(2 * nev + 1, nev + 20)); };
  if (o.subspace > 0 && std::min<Index>(o.subspace, m) <= k)
    throw InputError("Laplace-Beltrami basis: subspace = " + std::to_string(o.subspace) +
                     " must exceed num_eigenpairs = " + std::to_string(k) + " (0 chooses " +
                     std::to_string(automatic_subspace(k)) + " here)");
  const double sigma = o.relative_shift * stiffness.diagonal().mean() / mass.diagonal().mean();
  using Op = ShiftInvertOp<Factorisation>;
  using MassOp = Spectra::SparseSymMatProd<double>;
  Op op(stiffness, mass);
  MassOp mass_op(mass);
  Eigenpairs pairs;
  Index nev = k;
  for (int attempt = 1;; ++attempt) {
    const Index subspace = o.subspace > 0 && nev == k ? std::min<Index>(o.subspace, m) : automatic_subspace(nev);
    Spectra::SymGEigsShiftSolver<Op, MassOp, Spectra::GEigsMode::ShiftInvert> solver(op, mass_op, nev, subspace, sigma);
    solver.init();  // Spectra's fixed-seed start vector: results are reproducible
    const Index converged =
        solver.compute(Spectra::SortRule::LargestMagn, o.max_iterations, o.tolerance, Spectra::SortRule::SmallestAlge);
    if (solver.info() != Spectra::CompInfo::Successful)
      throw RunError("Laplace-Beltrami basis: shift-invert Lanczos converged " + std::to_string(converged) + " of " +
                     std::to_string(nev) + " eigenpairs after " + plural(o.max_iterations, "restart") +
                     " (max_iterations = " + std::to_string(o.max_iterations) +
                     ", tolerance = " + format_number(o.tolerance, 6) + ", subspace = " + std::to_string(subspace) +
                     "); increase max_iterations or subspace, or loosen tolerance");
    // Spectra counts the initial Lanczos factorisation as one iteration; restarts are the rest.
    pairs.iterations += int(solver.num_iterations()) - 1;
    pairs.values = solver.eigenvalues().head(k);
    pairs.vectors = solver.eigenvectors().leftCols(k);

    const double largest = pairs.values[k - 1];
    const double tau = largest - 1e-6 * std::max(std::abs(largest), -sigma);
    const Index found = Index((pairs.values.array() < tau).count());
    const Index below = eigenvalues_below(stiffness, mass, tau);
    if (below <= found) return pairs;  // (below = −1: the check could not run; Lanczos' answer stands)
    if (attempt == kInertiaAttempts || nev >= m - 1)
      throw RunError("Laplace-Beltrami basis: shift-invert Lanczos missed " + std::to_string(below - found) +
                     " of the " + std::to_string(below) + " eigenvalues below " + format_number(tau, 6) +
                     " (Sylvester inertia check) with " + std::to_string(nev) +
                     " eigenpairs requested; the mesh has many repeated eigenvalues: increase subspace");
    nev = std::min<Index>(m - 1, nev + (below - found) + std::max(10, k / 10));
  }
}

/// Makes each eigenvector's sign deterministic: its entry of largest magnitude is positive. Entries within a
/// relative 1e-6 of the largest count as tied (symmetric meshes have exact ties, which rounding would otherwise
/// break either way) and the lowest index among them decides.
void fix_signs(Eigen::MatrixXd& vectors) {
  for (Index j = 0; j < vectors.cols(); ++j) {
    auto v = vectors.col(j);
    const double largest = v.cwiseAbs().maxCoeff();
    for (Index i = 0; i < v.size(); ++i)
      if (std::abs(v[i]) >= (1 - 1e-6) * largest) {
        if (v[i] < 0) v = -v;
        break;
      }
  }
}

void check_options(const BasisOptions& o) {
  auto fail = [](const std::string& message) { throw InputError("Laplace-Beltrami basis: " + message); };
  if (o.num_eigenpairs < 1)
    fail("num_eigenpairs = " + std::to_string(o.num_eigenpairs) + " violates the constraint num_eigenpairs >= 1");
  if (o.max_iterations < 1)
    fail("max_iterations = " + std::to_string(o.max_iterations) + " violates the constraint max_iterations >= 1");
  if (!(o.tolerance > 0))
    fail("tolerance = " + format_number(o.tolerance, 6) + " violates the constraint tolerance > 0");
  if (!(o.relative_shift < 0))
    fail("relative_shift = " + format_number(o.relative_shift, 6) +
         " violates the constraint relative_shift < 0 (W - sigma M must be positive definite)");
  if (o.subspace < 0) fail("subspace = " + std::to_string(o.subspace) + " violates the constraint subspace >= 0");
  if (o.dense_below < 0)
    fail("dense_below = " + std::to_string(o.dense_below) + " violates the constraint dense_below >= 0");
}

Basis compute_basis(const Points& vertices, const Triangles& triangles, const BasisOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  Laplacian laplacian = cotangent_laplacian(vertices, triangles, o.laplacian);
  Basis basis;
  basis.area = laplacian.mass.sum();  // lumped and consistent masses both sum to the total area
  basis.scale = o.unit_area ? 1.0 / std::sqrt(basis.area) : 1.0;
  // Cotangents are scale-invariant; areas scale by scale²: assembling the scaled mesh gives this W and M.
  if (o.unit_area) laplacian.mass *= basis.scale * basis.scale;
  basis.report = laplacian.report;

  // Non-isolated vertices (those with mass) and their compact ids.
  const Index n = vertices.rows();
  std::vector<Index> compact(std::size_t(n), -1);
  std::vector<Index> kept;
  const Eigen::VectorXd mass_diagonal = laplacian.mass.diagonal();
  for (Index i = 0; i < n; ++i)
    if (mass_diagonal[i] > 0) compact[std::size_t(i)] = Index(kept.size()), kept.push_back(i);
  const Index m = Index(kept.size());
  const int k = o.num_eigenpairs;
  if (k > m)
    throw InputError("Laplace-Beltrami basis: num_eigenpairs = " + std::to_string(k) + " exceeds the " +
                     std::to_string(m) + " non-isolated vertices of the mesh");

  SparseMatrix W = laplacian.stiffness, M = laplacian.mass;
  if (m < n) {
    auto restrict = [&](const SparseMatrix& full) {
      std::vector<Triplet> entries;
      entries.reserve(std::size_t(full.nonZeros()));
      for (Index c = 0; c < full.outerSize(); ++c)
        for (SparseMatrix::InnerIterator it(full, c); it; ++it)
          entries.emplace_back(compact[std::size_t(it.row())], compact[std::size_t(it.col())], it.value());
      SparseMatrix out(m, m);
      out.setFromTriplets(entries.begin(), entries.end());
      return out;
    };
    W = restrict(laplacian.stiffness), M = restrict(laplacian.mass);
  }

  // Spectra needs k < subspace ≤ m, so k = m (possible only when every vertex is wanted) goes dense too.
  const bool dense = m <= o.dense_below || k >= m;
  const double subspace = o.subspace > 0 ? o.subspace : std::min(double(m), std::max(2.0 * k + 1, k + 20.0));
  check_memory(dense ? 4.0 * double(m) * double(m) * 8 : (subspace + k) * double(m) * 8 + double(n) * k * 8,
               "Laplace-Beltrami basis", std::to_string(k) + " eigenpairs of " + std::to_string(m) + " vertices",
               "; lower the number of eigenpairs");
  Eigenpairs pairs = dense ? solve_dense(W, M, k) : solve_lanczos(W, M, k, o);
  fix_signs(pairs.vectors);

  basis.eigenvalues = std::move(pairs.values);
  if (m == n) {
    basis.eigenvectors = std::move(pairs.vectors);
  } else {
    basis.eigenvectors = Eigen::MatrixXd::Zero(n, k);
    for (Index r = 0; r < m; ++r) basis.eigenvectors.row(kept[std::size_t(r)]) = pairs.vectors.row(r);
  }
  basis.stiffness = std::move(laplacian.stiffness);
  basis.mass = std::move(laplacian.mass);
  basis.solver = dense ? "dense" : "lanczos_shift_invert";
  basis.iterations = pairs.iterations;
  basis.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return basis;
}

// ---- the cache --------------------------------------------------------------------------------------------

/// FNV-1a, 64 bit (twosq::fnv1a).
struct Hasher {
  std::uint64_t value = kFnv1aOffset;
  void bytes(const void* data, std::size_t size) { value = fnv1a(data, size, value); }
  template <class T>
  void add(const T& x) {
    bytes(&x, sizeof x);
  }
};

bool same_options_but_size(const BasisOptions& a, const BasisOptions& b) {
  return a.unit_area == b.unit_area && a.laplacian.mass == b.laplacian.mass &&
         a.laplacian.max_cotangent == b.laplacian.max_cotangent && a.relative_shift == b.relative_shift &&
         a.max_iterations == b.max_iterations && a.tolerance == b.tolerance && a.subspace == b.subspace &&
         a.dense_below == b.dense_below;
}
bool same_options(const BasisOptions& a, const BasisOptions& b) {
  return a.num_eigenpairs == b.num_eigenpairs && same_options_but_size(a, b);
}

std::uint64_t cache_hash(const Points& vertices, const Triangles& triangles, const BasisOptions& o) {
  Hasher h;
  h.add(vertices.rows()), h.add(triangles.rows());
  h.bytes(vertices.data(), std::size_t(vertices.size()) * sizeof(double));
  h.bytes(triangles.data(), std::size_t(triangles.size()) * sizeof(std::int32_t));
  h.add(o.num_eigenpairs), h.add(o.unit_area), h.add(o.laplacian.mass), h.add(o.laplacian.max_cotangent);
  h.add(o.relative_shift), h.add(o.max_iterations), h.add(o.tolerance), h.add(o.subspace), h.add(o.dense_below);
  return h.value;
}

/// A few bases, most recently used first. An entry is inserted when its solve starts (so a second caller with
/// the same mesh waits for that solve instead of repeating it) and dropped if the solve throws.
class BasisCache {
 public:
  static constexpr std::size_t kCapacity = 8;

  std::shared_ptr<const Basis> get(const Points& vertices, const Triangles& triangles, const BasisOptions& o) {
    const std::uint64_t hash = cache_hash(vertices, triangles, o);
    std::unique_lock lock(mutex_);
    auto it = std::find_if(entries_.begin(), entries_.end(), [&](const Entry& e) {
      return e.hash == hash && same_options(e.options, o) && same_bytes(e.vertices, vertices) &&
             same_bytes(e.triangles, triangles);
    });
    if (it != entries_.end()) {
      entries_.splice(entries_.begin(), entries_, it);  // most recently used
      if (it->hit) return it->hit;
      const std::uint64_t id = it->id;
      std::shared_future<std::shared_ptr<const Basis>> pending = it->result;
      lock.unlock();
      const std::shared_ptr<const Basis> computed = pending.get();  // rethrows the solve's error
      lock.lock();
      // The caller that solved holds `computed` (from_cache = false); hits share one flagged copy, made once.
      auto again = find_id(id);
      if (again != entries_.end() && again->hit) return again->hit;
      auto copy = std::make_shared<Basis>(*computed);
      copy->from_cache = true;
      if (again != entries_.end()) again->hit = copy, again->result = {};
      return copy;
    }
    // A finished solve of the same mesh with more eigenpairs serves a smaller request (its first k pairs, to
    // the eigensolver's tolerance), so e.g. a 100-pair descriptor and a 60-pair matcher share one solve.
    for (auto& e : entries_) {
      if (e.options.num_eigenpairs <= o.num_eigenpairs || !same_options_but_size(e.options, o) ||
          !same_bytes(e.vertices, vertices) || !same_bytes(e.triangles, triangles))
        continue;
      const std::shared_ptr<const Basis> done =
          e.hit                                                                                         ? e.hit
          : e.result.valid() && e.result.wait_for(std::chrono::seconds(0)) == std::future_status::ready ? e.result.get()
                                                                                                        : nullptr;
      if (!done) continue;
      auto prefix = std::make_shared<Basis>(*done);
      prefix->eigenvalues.conservativeResize(o.num_eigenpairs);
      prefix->eigenvectors.conservativeResize(Eigen::NoChange, o.num_eigenpairs);
      prefix->from_cache = true;
      return prefix;
    }

    std::promise<std::shared_ptr<const Basis>> promise;
    const std::uint64_t id = next_id_++;
    entries_.push_front(Entry{id, hash, vertices, triangles, o, promise.get_future().share(), nullptr});
    while (entries_.size() > kCapacity) entries_.pop_back();
    lock.unlock();
    std::shared_ptr<const Basis> basis;
    try {
      basis = std::make_shared<const Basis>(compute_basis(vertices, triangles, o));
    } catch (...) {
      promise.set_exception(std::current_exception());
      lock.lock();
      if (auto failed = find_id(id); failed != entries_.end()) entries_.erase(failed);
      throw;
    }
    promise.set_value(basis);
    return basis;
  }

  void clear() {
    std::lock_guard lock(mutex_);
    entries_.clear();
  }

 private:
  struct Entry {
    std::uint64_t id;
    std::uint64_t hash;
    Points vertices;  // exact copies: a hash match is confirmed byte for byte
    Triangles triangles;
    BasisOptions options;
    std::shared_future<std::shared_ptr<const Basis>> result;  // the solve (pending or done)
    std::shared_ptr<const Basis> hit;                         // from_cache = true copy, after the first hit
  };

  template <class Matrix>
  static bool same_bytes(const Matrix& a, const Matrix& b) {
    return a.rows() == b.rows() &&
           std::memcmp(a.data(), b.data(), std::size_t(a.size()) * sizeof(typename Matrix::Scalar)) == 0;
  }

  std::list<Entry>::iterator find_id(std::uint64_t id) {
    return std::find_if(entries_.begin(), entries_.end(), [&](const Entry& e) { return e.id == id; });
  }

  std::mutex mutex_;
  std::list<Entry> entries_;
  std::uint64_t next_id_ = 0;
};

BasisCache& cache() {
  static BasisCache instance;
  return instance;
}

std::vector<double> triangle_areas(const Points& vertices, const Triangles& triangles) {
  std::vector<double> area(static_cast<std::size_t>(triangles.rows()));
  for (Index t = 0; t < triangles.rows(); ++t) {
    const Eigen::Vector3d a = vertices.row(triangles(t, 0)), b = vertices.row(triangles(t, 1)),
                          c = vertices.row(triangles(t, 2));
    area[std::size_t(t)] = 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

// The rule: a triangle is degenerate when its area is at most 1e-12 of the mean.
std::vector<char> non_degenerate(const std::vector<double>& area) {
  double total = 0;
  for (double a : area) total += a;
  const double threshold = area.empty() ? 0 : 1e-12 * total / double(area.size());
  std::vector<char> out(area.size());
  for (std::size_t t = 0; t < area.size(); ++t) out[t] = area[t] > threshold;
  return out;
}

}  // namespace

std::vector<char> non_degenerate_triangles(const Points& vertices, const Triangles& triangles) {
  return non_degenerate(triangle_areas(vertices, triangles));
}

SurfacePart surface_part(const Mesh& mesh) {
  const std::vector<char> surface = non_degenerate_triangles(mesh.vertices, mesh.triangles);
  SurfacePart out;
  out.part.assign(std::size_t(mesh.num_vertices()), -1);
  std::vector<Eigen::Vector3i> faces;
  for (Index f = 0; f < mesh.num_triangles(); ++f) {
    if (!surface[std::size_t(f)]) continue;
    Eigen::Vector3i face;
    for (int j = 0; j < 3; ++j) {
      int& id = out.part[std::size_t(mesh.triangles(f, j))];
      if (id < 0) {
        id = int(out.original.size());
        out.original.push_back(mesh.triangles(f, j));
      }
      face[j] = id;
    }
    faces.push_back(face);
  }
  out.mesh.vertices.resize(Index(out.original.size()), 3);
  for (std::size_t i = 0; i < out.original.size(); ++i)
    out.mesh.vertices.row(Index(i)) = mesh.vertices.row(out.original[i]);
  out.mesh.triangles.resize(Index(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f) out.mesh.triangles.row(Index(f)) = faces[f].transpose();
  return out;
}

Index zero_eigenvalue_count(const Eigen::VectorXd& eigenvalues) {
  const Index k = eigenvalues.size();
  if (k == 0) return 0;
  const double zero = 1e-6 * std::max(1.0, eigenvalues[k - 1]);
  Index zeros = 0;
  while (zeros < k && eigenvalues[zeros] <= zero) ++zeros;
  return zeros;
}

HeatTimes heat_time_range(const Eigen::VectorXd& eigenvalues, Index k) {
  if (k < 1 || k > eigenvalues.size())
    throw InputError("heat_time_range: k = " + std::to_string(k) + " is not in [1, " +
                     std::to_string(eigenvalues.size()) + "]");
  const Eigen::VectorXd head = eigenvalues.head(k);
  const Index zeros = zero_eigenvalue_count(head);
  const double largest = head[k - 1], first = zeros < k ? head[zeros] : largest;
  return {4 * std::log(10.0) / largest, 4 * std::log(10.0) / first};
}

Eigen::MatrixXd wave_kernel_signature(const Eigen::VectorXd& eigenvalues, const Eigen::MatrixXd& squared, Index count,
                                      double sigma, bool scaled) {
  const Index k = eigenvalues.size();
  if (k < 2 || squared.cols() != k || count < 1 || !(sigma > 0) || !(eigenvalues.array() > 0).all())
    throw InputError(
        "wave_kernel_signature: needs at least 2 positive eigenvalues, one column of squared "
        "eigenvectors each, count >= 1 and sigma > 0 (got " +
        std::to_string(k) + " eigenvalues, " + std::to_string(squared.cols()) + " columns, count " +
        std::to_string(count) + ", sigma " + format_number(sigma, 6) + ")");
  const Eigen::ArrayXd log_lambda = eigenvalues.array().log();
  const double first = log_lambda[0] + 2 * sigma, last = log_lambda[k - 1] - 2 * sigma;
  const Eigen::VectorXd energies = count == 1 ? Eigen::VectorXd(Eigen::VectorXd::Constant(1, first))
                                              : Eigen::VectorXd(Eigen::VectorXd::LinSpaced(count, first, last));
  Eigen::MatrixXd weights(count, k);  // weights(e, j) = exp(−(e − log λ_j)² / 2σ²), shifted per row when scaled
  for (Index e = 0; e < count; ++e) {
    const Eigen::ArrayXd exponent = -(energies[e] - log_lambda).square() / (2 * sigma * sigma);
    weights.row(e) = (scaled ? exponent - exponent.maxCoeff() : exponent).exp().matrix().transpose();
  }
  Eigen::MatrixXd out = squared * weights.transpose();
  if (scaled) out *= weights.rowwise().sum().cwiseInverse().asDiagonal();
  return out;
}

Laplacian cotangent_laplacian(const Points& vertices, const Triangles& triangles, const LaplacianOptions& options) {
  if (!(options.max_cotangent > 0))
    throw InputError("cotangent Laplacian: max_cotangent = " + format_number(options.max_cotangent, 6) +
                     " violates the constraint max_cotangent > 0");
  const Index n = vertices.rows(), num_triangles = triangles.rows();
  if (n == 0 || num_triangles == 0)
    throw InputError("cotangent Laplacian: the mesh has " + std::to_string(n) + (n == 1 ? " vertex" : " vertices") +
                     " and " + plural(num_triangles, "triangle"));
  for (Index i = 0; i < n; ++i)
    if (!vertices.row(i).allFinite())
      throw InputError("cotangent Laplacian: vertex " + std::to_string(i) + " is not finite (" +
                       format_number(vertices(i, 0), 6) + ", " + format_number(vertices(i, 1), 6) + ", " +
                       format_number(vertices(i, 2), 6) + ")");
  for (Index t = 0; t < num_triangles; ++t)
    for (int j = 0; j < 3; ++j)
      if (triangles(t, j) < 0 || triangles(t, j) >= n)
        throw InputError("cotangent Laplacian: triangle " + std::to_string(t) + " has vertex id " +
                         std::to_string(triangles(t, j)) + ", out of range for " + std::to_string(n) +
                         (n == 1 ? " vertex" : " vertices") + " (ids 0 to " + std::to_string(n - 1) + ")");

  const std::vector<double> area = triangle_areas(vertices, triangles);
  const std::vector<char> surface = non_degenerate(area);

  Laplacian out;
  LaplacianReport& report = out.report;
  std::vector<Triplet> stiffness, mass;
  stiffness.reserve(std::size_t(num_triangles) * 6);
  mass.reserve(std::size_t(num_triangles) * (options.mass == MassType::lumped ? 3 : 9));
  Eigen::VectorXd diagonal = Eigen::VectorXd::Zero(n);
  std::vector<char> used(std::size_t(n), 0);
  std::vector<std::uint64_t> edges;
  edges.reserve(std::size_t(num_triangles) * 3);
  DisjointSets sets(n);
  for (Index t = 0; t < num_triangles; ++t) {
    const double A = area[std::size_t(t)];
    if (!surface[std::size_t(t)]) {
      ++report.degenerate_triangles;
      continue;
    }
    const int id[3] = {triangles(t, 0), triangles(t, 1), triangles(t, 2)};
    for (int c = 0; c < 3; ++c) {
      // Corner c: the angle at vertex id[c], opposite the edge (id[c+1], id[c+2]).
      const int i = id[c], j = id[(c + 1) % 3], l = id[(c + 2) % 3];
      const Eigen::Vector3d u = vertices.row(j) - vertices.row(i), v = vertices.row(l) - vertices.row(i);
      double cot = u.dot(v) / u.cross(v).norm();  // |u × v| = 2A > 0
      if (std::abs(cot) > options.max_cotangent)
        cot = std::copysign(options.max_cotangent, cot), ++report.clamped_cotangents;
      const double w = 0.5 * cot;
      stiffness.emplace_back(j, l, -w), stiffness.emplace_back(l, j, -w);
      diagonal[j] += w, diagonal[l] += w;
      used[std::size_t(i)] = 1;
      edges.push_back(std::uint64_t(std::min(j, l)) << 32 | std::uint64_t(std::max(j, l)));
      sets.unite(i, j);
      if (options.mass == MassType::lumped) {
        mass.emplace_back(i, i, A / 3);
      } else {
        mass.emplace_back(i, i, A / 6);
        mass.emplace_back(j, l, A / 12), mass.emplace_back(l, j, A / 12);
      }
    }
  }
  if (edges.empty())
    throw InputError("cotangent Laplacian: the mesh has no non-degenerate triangle (" +
                     plural(num_triangles, "triangle") + ", all of zero area)");
  for (Index i = 0; i < n; ++i)
    if (used[std::size_t(i)]) stiffness.emplace_back(i, i, diagonal[i]);
  out.stiffness.resize(n, n), out.mass.resize(n, n);
  out.stiffness.setFromTriplets(stiffness.begin(), stiffness.end());
  out.mass.setFromTriplets(mass.begin(), mass.end());

  std::sort(edges.begin(), edges.end());
  for (std::size_t e = 0; e < edges.size();) {
    std::size_t run = e;
    while (run < edges.size() && edges[run] == edges[e]) ++run;
    report.boundary_edges += run - e == 1;
    report.non_manifold_edges += run - e > 2;
    e = run;
  }
  for (Index i = 0; i < n; ++i) {
    if (!used[std::size_t(i)])
      ++report.isolated_vertices;
    else
      report.components += sets.find(i) == i;
  }
  return out;
}

Eigen::MatrixXd Basis::project(const Eigen::MatrixXd& f, int k) const {
  if (f.rows() != num_vertices())
    throw InputError("Basis::project: f has " + std::to_string(f.rows()) + " rows for a basis of " +
                     std::to_string(num_vertices()) + " vertices");
  if (k < 0 || k > size())
    throw InputError("Basis::project: k = " + std::to_string(k) + " is not in [0, " + std::to_string(size()) +
                     "] (the basis has " + std::to_string(size()) + " eigenpairs)");
  return eigenvectors.leftCols(k).transpose() * (mass * f);
}

std::shared_ptr<const Basis> laplace_beltrami_basis(const Points& vertices, const Triangles& triangles,
                                                    const BasisOptions& options) {
  check_options(options);
  return cache().get(vertices, triangles, options);
}

void clear_basis_cache() { cache().clear(); }

}  // namespace twosq::spectral
