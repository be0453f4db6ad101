// Library twosquared::spectral. The Laplace–Beltrami operator of a triangle mesh (cotangent stiffness and
// mass matrices) and its first k generalized eigenpairs  W φ = λ M φ  (Spectra, shift-invert Lanczos on a
// sparse Cholesky factorisation), cached per mesh. Shared by the spectral descriptors (wks, hks) and the
// functional-map matcher, so one run computes a mesh's basis once.
#pragma once
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <memory>
#include <string>
#include <vector>

#include "twosq/enum.hpp"
#include "twosq/types.hpp"

namespace twosq::spectral {

using SparseMatrix = Eigen::SparseMatrix<double>;

TWOSQ_ENUM(MassType,
           lumped,     ///< diagonal: a third of the incident triangle areas per vertex (the usual choice)
           consistent  ///< the linear-FEM mass matrix (area/6 on the diagonal, area/12 off it, per triangle)
);

struct LaplacianOptions {
  MassType mass = MassType::lumped;
  /// |cot θ| is clamped to this: a sliver triangle (θ → 0) would otherwise put an arbitrarily large weight in
  /// the stiffness matrix and wreck its conditioning. 1e4 corresponds to an angle of about 0.006°.
  double max_cotangent = 1e4;
};

/// What assembly found about the mesh (all counts; none of these is an error by itself).
struct LaplacianReport {
  Index degenerate_triangles = 0;  ///< zero area (to the relative tolerance 1e-12 of the mean area): skipped
  Index clamped_cotangents = 0;    ///< cotangents clamped to ±max_cotangent
  Index isolated_vertices = 0;     ///< in no non-degenerate triangle: no stiffness, no mass
  Index non_manifold_edges = 0;    ///< edges shared by more than two triangles (assembled face by face)
  Index boundary_edges = 0;        ///< edges of one triangle
  Index components = 0;            ///< connected components of the non-isolated vertices
};

/// Cotangent stiffness W (symmetric positive semi-definite, W·1 = 0, off-diagonals −½(cot α + cot β)) and
/// mass M of a triangle mesh, both n×n. Isolated vertices have empty rows and columns in both.
struct Laplacian {
  SparseMatrix stiffness;
  SparseMatrix mass;
  LaplacianReport report;
};
/// Throws InputError on non-finite vertices, out-of-range triangle ids, or a mesh with no non-degenerate
/// triangle.
Laplacian cotangent_laplacian(const Points& vertices, const Triangles& triangles, const LaplacianOptions& options = {});

struct BasisOptions {
  /// k: eigenpairs wanted (the smallest eigenvalues). Must be ≤ the number of non-isolated vertices.
  int num_eigenpairs = 100;
  /// Scale the mesh to unit surface area before assembly (eigenvalues are then comparable between meshes;
  /// the functional-map literature always does this). The scale used is reported in Basis::scale.
  bool unit_area = true;
  LaplacianOptions laplacian;
  /// Shift σ of shift-invert, relative to the mean diagonal of W / M (σ < 0 keeps W − σM positive definite
  /// even with several zero eigenvalues, so it factorises by Cholesky).
  double relative_shift = -1e-3;
  /// Bound on Spectra's restarts (never a hang; non-convergence is a RunError naming what did converge).
  int max_iterations = 1000;
  double tolerance = 1e-10;
  /// Lanczos subspace size; 0 = min(n, max(2k + 1, k + 20)). A non-zero value must exceed k (InputError).
  int subspace = 0;
  /// Meshes with at most this many (non-isolated) vertices use a dense generalized eigensolver instead of
  /// Lanczos (exact, and valid for any k ≤ n; k = n always goes dense, Spectra needs k < n).
  int dense_below = 600;
};

struct Basis {
  Eigen::VectorXd eigenvalues;   ///< k ascending (the first ≈ 0, one per connected component)
  Eigen::MatrixXd eigenvectors;  ///< n×k, M-orthonormal (ΦᵀMΦ = I); rows of isolated vertices are zero
  SparseMatrix stiffness;        ///< W of the (scaled) mesh
  SparseMatrix mass;             ///< M of the (scaled) mesh
  double scale = 1;              ///< factor the vertices were multiplied by before assembly
  double area = 0;               ///< surface area of the input mesh, before scaling
  LaplacianReport report;
  std::string solver;       ///< "lanczos_shift_invert" or "dense"
  int iterations = 0;       ///< Lanczos restarts used, summed over inertia-check re-solves (0 for dense)
  double seconds = 0;       ///< wall time of assembly + factorisation + eigensolve
  bool from_cache = false;  ///< true when this result was returned by the cache

  Index num_vertices() const { return eigenvectors.rows(); }
  int size() const { return int(eigenvalues.size()); }
  /// Spectral coefficients of the columns of `f` (n×m) in the first k eigenvectors: Φ_kᵀ M f (k×m).
  Eigen::MatrixXd project(const Eigen::MatrixXd& f, int k) const;
};

/// The first options.num_eigenpairs Laplace–Beltrami eigenpairs of the mesh. Results are cached in-process,
/// keyed by the exact vertex/triangle bytes and the options (a few meshes; least recently used dropped), so
/// a descriptor and a matcher on the same mesh share one solve (concurrent callers of one key wait for a single
/// solve; failures are not cached). Thread-safe. A Lanczos result is verified by Sylvester's inertia (no
/// eigenvalue below the k-th may be missing, which single-vector Lanczos can do on exactly repeated
/// eigenvalues of symmetric meshes) and re-solved with more eigenpairs if one is. Throws InputError when k is
/// 0, or larger than the non-isolated vertex count (naming both), or for invalid options, and RunError when
/// Lanczos does not converge within options.max_iterations.
std::shared_ptr<const Basis> laplace_beltrami_basis(const Points& vertices, const Triangles& triangles,
                                                    const BasisOptions& options);
/// Drops every cached basis (tests; memory).
void clear_basis_cache();

/// Triangles of non-zero area (above 1e-12 of the mean triangle area; the Laplacian skips the others).
std::vector<char> non_degenerate_triangles(const Points& vertices, const Triangles& triangles);

/// The part of a mesh the Laplacian sees: the vertices of its non-degenerate triangles and those triangles,
/// renumbered. The other ("isolated") vertices have no stiffness and no mass, so zero eigenvector rows.
struct SurfacePart {
  Mesh mesh;                  ///< vertices and triangles only
  std::vector<int> original;  ///< part id → original id
  std::vector<int> part;      ///< original id → part id, or −1 for an isolated vertex
  Index isolated() const { return Index(part.size() - original.size()); }
};
SurfacePart surface_part(const Mesh& mesh);

/// How many of the ascending eigenvalues are the zero eigenvalues of the locally constant functions (one per
/// connected component): those at or below 1e-6 × max(1, the largest). On a unit-area surface they come out
/// at ~1e-12 and the first non-zero one is far larger (8π on a sphere, 6.4 on TOSCA's cat).
Index zero_eigenvalue_count(const Eigen::VectorXd& eigenvalues);

/// The heat kernel signature's diffusion times over the first k eigenpairs: from 4 ln 10 / λ_k to
/// 4 ln 10 / λ_first, λ_first the first non-zero eigenvalue (λ_k when none is).
struct HeatTimes {
  double min = 0, max = 0;
};
HeatTimes heat_time_range(const Eigen::VectorXd& eigenvalues, Index k);

/// The wave kernel signature over K non-zero eigenpairs: WKS(x, e) = Σ_j φ_j(x)² exp(−(e − log λ_j)² / 2σ²) at
/// `count` log-energies e evenly spaced from log λ_1 + 2σ to log λ_K − 2σ (log λ_1 + 2σ alone when count is 1).
/// `eigenvalues`: the K ≥ 2 non-zero ones, ascending; `squared`: their eigenvectors squared (n × K); σ > 0.
/// `scaled`: each column is divided by the sum of its filter (a weighted mean of the φ_j²), computed with each
/// filter shifted by its largest exponent so that a far-off energy cannot underflow to 0/0. n × count.
Eigen::MatrixXd wave_kernel_signature(const Eigen::VectorXd& eigenvalues, const Eigen::MatrixXd& squared, Index count,
                                      double sigma, bool scaled);

}  // namespace twosq::spectral
