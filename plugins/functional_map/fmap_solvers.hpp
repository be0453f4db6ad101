// The numerical core of the `functional_map` matcher, free of plugin plumbing so it can be read against the
// papers and tested piece by piece. Conventions (pyFM / SmoothFunctionalMaps): shape 1 is the matcher's
// source, shape 2 its target; p12[i] is the vertex of 2 matched to vertex i of 1, p21[j] the vertex of 1
// matched to vertex j of 2; the functional map C12 (k×k) takes spectral coefficients of functions on 1 to
// those on 2, so that Π21 Φ1 ≈ Φ2 C12 (Π21: the n2×n1 matrix of p21).
#pragma once
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <exception>
#include <functional>
#include <memory>
#include <vector>

#include "twosq/spatial/nearest.hpp"
#include "twosq/spectral/spectral.hpp"
#include "twosq/types.hpp"

namespace twosq::fmap {

/// first() and second() side by side on two threads when threads ≥ 2 (the two shapes or the two directions of a
/// step are independent), one after the other otherwise; an exception from either is rethrown here (the first's
/// before the second's) instead of ending the process inside the parallel region.
template <class F, class G>
void side_by_side(int threads, F&& first, G&& second) {
  std::exception_ptr errors[2];
  auto guarded = [&errors](int i, auto& f) {
    try {
      f();
    } catch (...) {
      errors[i] = std::current_exception();
    }
  };
#pragma omp parallel sections num_threads(threads >= 2 ? 2 : 1)
  {
#pragma omp section
    guarded(0, first);
#pragma omp section
    guarded(1, second);
  }
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
}

using Map = std::vector<int>;
using MatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// A shape prepared for matching: its Laplace–Beltrami basis, the lumped mass, and the vertices centred and
/// scaled like the basis (unit area), which the smooth (primal) refinement embeds.
struct Shape {
  std::shared_ptr<const spectral::Basis> basis;
  Eigen::VectorXd mass;    ///< lumped mass diagonal of the scaled mesh
  Eigen::MatrixXd points;  ///< n×3, centred at the area centroid, scaled by basis->scale
  Triangles triangles;     ///< the mesh's triangles (ids into points)
  /// +1 when the triangles' winding gives outward normals (non-negative signed volume about the area
  /// centroid), −1 when inward: the orientation terms multiply every normal by it, so that they do not
  /// depend on the winding convention of either mesh.
  double outward = 1;
  Eigen::SparseMatrix<double> stiffness;     ///< W of the scaled mesh
  std::vector<std::vector<int>> neighbours;  ///< one-ring of every vertex (for the local search)
  Index size() const { return points.rows(); }
  /// First k eigenvectors (n×k).
  auto phi(int k) const { return basis->eigenvectors.leftCols(k); }
};
/// The shape of `mesh` with its (unit-area, lumped-mass) basis of `k` eigenpairs, from the spectral cache.
Shape make_shape(const Mesh& mesh, int k, int max_iterations = 1000);

/// The nearest-row search of every point-map step (twosq::nearest_rows), and whether refinements search
/// locally: after the first iteration at a spectral size, by descent from the previous match (local_descent)
/// instead of globally.
struct Search {
  NearestSearch nearest;
  bool local = false;
};
/// Descent over the data mesh's edges: from start[q], move to the neighbour nearest to query q while that
/// brings it closer (a local minimum of the distance to q over the data vertices; exact whenever the
/// distance has one basin around the start, e.g. when a map moves little between iterations).
Map local_descent(const MatrixXf& data, const MatrixXf& queries, const Map& start,
                  const std::vector<std::vector<int>>& data_neighbours, int threads);

/// Cosine (rows L2-normalised first) or L2 nearest neighbour of every row of a in b (p12) and of every row of b
/// in a (p21), exact, both from one product of the features (twosq::nearest_rows_both_ways).
struct MapPair {
  Map p12, p21;
};
MapPair most_similar(const FeatureMatrix& a, const FeatureMatrix& b, bool cosine, int threads);

/// The orientation operator of a function f (Ren et al. 2018, BCICP; pyFM's get_orientation_op) in the
/// basis Φ_k: O_f = Φ_kᵀ M Op_f Φ_k (k×k), where (Op_f g)(v) = ⟨n, ∇f × ∇g⟩ per triangle (gradients of the
/// piecewise-linear interpolants, n the outward unit normal), averaged over the triangles around v with
/// weights A_t/3 and divided by the lumped mass of v. As M is that same lumped mass,
/// (O_f)_ij = Σ_t A_t · mean_t(φ_i) · ⟨n_t × ∇f_t, ∇φ_j,t⟩.
Eigen::MatrixXd orientation_operator(const Shape& s, const Eigen::VectorXd& f, int k);
/// Op_f g at every vertex (the full-resolution operator applied to g; for tests and diagnostics).
Eigen::VectorXd apply_orientation(const Shape& s, const Eigen::VectorXd& f, const Eigen::VectorXd& g);

/// Descriptor-based functional map (Ovsjanikov et al. 2012 with the Nogneng & Ovsjanikov 2017
/// descriptor-commutativity term and the Ren et al. 2018 orientation-preserving term), pyFM's energy:
///   w_d ½‖C A − B‖² + w_l ½ Σ_ij C_ij² (λ1_j − λ2_i)² / ‖(λ1_j − λ2_i)²‖ + w_c ½ Σ_f ‖C D1_f − D2_f C‖²
///   + w_o s ½ Σ_f ‖C O1_f − O2_f C‖²
/// with A = Φ1ᵀM1F1, B = Φ2ᵀM2F2 (descriptor columns of unit M-norm), D_f = Φᵀ M diag(f) Φ and O_f the
/// orientation operator of the descriptor projected on Φ_k (Φ_k Φ_kᵀ M f: its gradient is that of a smooth
/// function). The orientation weight is relative: s = Σ_f (‖D1_f‖² + ‖D2_f‖²) / Σ_f (‖O1_f‖² + ‖O2_f‖²), so
/// that w_o = w_c gives the two commutativity terms equal strength in any units (pyFM's scale, the other terms'
/// energy over this term's at C = I, depends on the eigenvectors' signs and vanishes for a mirror pair). A map that
/// reverses orientation maps O1_f to −O2_f, so the term separates a map from its mirror image, which the other terms
/// cannot tell apart on a symmetric shape. The energy is quadratic, so it is minimised exactly by Jacobi-preconditioned
/// conjugate gradients on its normal equations.
struct DescriptorEnergy {
  double descriptor_weight = 1;
  double laplacian_weight = 1e-2;
  double commutativity_weight = 1e-1;
  /// 0.3, measured with SHOT, functional-map initialization and smooth_discrete on the TOSCA human pairs:
  /// pairs with more than 20 % of their points closer to the mirrored truth 12 of 22 without the term, 7 with
  /// it (mean error 0.158 → 0.149). On 9 of those pairs, weights 0, 0.3, 1, 3, 10, 100 flipped 4, 2, 2, 2, 3,
  /// 4 (mean error 0.126, 0.122, 0.131, 0.140, 0.154, 0.165). With WKS (intrinsic, blind to left and right)
  /// on the same 22 pairs: 17 flipped pairs without the term, 1 with it (mean error 0.221 → 0.035).
  double orientation_weight = 0.3;
  /// The orientation term for a map that reverses orientation (a mirror image): Σ_f ‖C O1_f + O2_f C‖².
  bool orientation_reversing = false;
  int max_iterations = 2000;
  double tolerance = 1e-10;  ///< relative residual
};
struct SolveReport {
  int iterations = 0;
  double relative_residual = 0;
  bool converged = false;
};
Eigen::MatrixXd descriptor_functional_map(const Shape& s1, const Shape& s2, const Eigen::MatrixXd& f1,
                                          const Eigen::MatrixXd& f2, int k, const DescriptorEnergy& energy,
                                          SolveReport* report = nullptr);

/// The point map that a functional map C12 (k2×k1) induces from 2 to 1 (ZoomOut's adjoint form):
/// p21[j] = argmin_i ‖Φ1[i] C12ᵀ − Φ2[j]‖.
Map point_map_21(const Shape& s1, const Shape& s2, const Eigen::MatrixXd& c12, const Search& search);

/// C12 = Φ2ᵀ M2 Π21 Φ1 at size k (the least-squares functional map of a point map, in the M2 inner product).
Eigen::MatrixXd functional_map_12(const Shape& s1, const Shape& s2, const Map& p21, int k);

/// The share of shape 1's area whose triangles a point map p12 turns over: triangle (a, b, c) of 1 is
/// reversed when its image (p12[a], p12[b], p12[c]), with shape 2's vertex positions, has a normal pointing
/// against shape 2's outward vertex normals there (summed over the three images). Triangles whose image is
/// degenerate (two corners on one vertex) have no orientation and are left out of both areas. The mirror
/// image of a correct map scores near 1, a map without continuity (e.g. nearest features) near 0.5, and a
/// correct refined map a little above 0 from its local noise (0.04–0.16 for smooth_discrete on the 22 TOSCA
/// human pairs, where the two maps with 33 % and 45 % of their points closer to the mirrored truth scored
/// 0.51 and 0.53).
double reversed_area_share(const Shape& s1, const Shape& s2, const Map& p12);

/// Per triangle of shape 1, how a point map p12 places it on shape 2 (the test of reversed_area_share): +1 when its
/// image keeps the orientation, −1 when it is turned over, 0 when the image is degenerate or edge-on.
std::vector<signed char> triangle_sides(const Shape& s1, const Shape& s2, const Map& p12);

/// The parts of shape 1 that a point map p12 turns over: per vertex, the area-weighted share of the surrounding
/// triangles with a turned-over image (triangle_sides; degenerate images left out), smoothed by projection on the
/// first `smoothing` eigenfunctions (a low-pass filter, so that a turned-over limb shows as a region and the local
/// noise of a correct map does not), above one half.
std::vector<char> turned_over_region(const Shape& s1, const Shape& s2, const Map& p12, int smoothing);
/// The share of shape 1's area (lumped mass) in `region`.
double area_share(const Shape& s, const std::vector<char>& region);

/// Wave kernel signatures (Aubry et al. 2011) over the first k eigenpairs at `energies` log-energies evenly spaced,
/// with pyFM's filter width σ = 0.07 (log λ_k − log λ_1) and the energies inset by 2σ: intrinsic, so every isometry
/// of the shape preserves them, its mirror symmetry included.
Eigen::MatrixXd wave_kernel_signatures(const Shape& s, int k, int energies);

/// The signs of the first `block` eigenfunctions under the shape's mirror symmetry σ (φ_j ∘ σ = ±φ_j for a simple
/// eigenvalue): the pattern, the constant's +1 and not all +1, that best explains the wave kernel signatures `wks`
/// (which σ keeps, so an odd eigenfunction carries none of them) and their orientation operators (which σ reverses,
/// so they couple only eigenfunctions of opposite signs), by trying every pattern: the energy is the share of the
/// signatures' coefficients on the eigenfunctions marked odd plus the share of the operators' entries between
/// eigenfunctions of one sign.
std::vector<int> symmetry_signs(const Shape& s, const Eigen::MatrixXd& wks, int block);

/// The intrinsic bilateral symmetry of a shape as a point map σ (σ[v]: the vertex at v's mirror image): the
/// orientation-reversing descriptor functional map of the shape to itself (the identity preserves orientation, so
/// the term rules it out) from its wave kernel signatures and its first eigenfunctions paired with themselves times
/// their signs under σ (symmetry_signs; without them a map that swaps a body's front and back, which reverses
/// orientation too, explains the signatures about as well), its point map refined by ZoomOut up to
/// `refined_size`. How well it worked: the share of the surface σ turns over (near 1 for a mirror symmetry) and
/// the mean distance from v to σ(σ(v)) (unit-area units; near 0 for an involution).
struct SymmetryReport {
  double reversed_share = 0;
  double involution_error = 0;
  double seconds = 0;
};
Map self_symmetry(const Shape& s, int fmap_size, int refined_size, const Search& search,
                  SymmetryReport* report = nullptr);

/// A functional map C12 (k×k) that keeps what a point map p21 does at low frequencies and orients the rest: the
/// descriptor energy, orientation-preserving term included, with the first `low` eigenfunctions of shape 1 (the
/// constant left out) as the descriptors of 1 and their images under the map (Φ2 C_low, C_low the map's own
/// functional map at size `low`) as those of 2. A map that sends a shape's front onto its back but its left onto
/// its left agrees with the right map at low frequencies (they follow the limbs) and reverses orientation: this
/// functional map is the orientation-preserving one of the two.
Eigen::MatrixXd oriented_functional_map(const Shape& s1, const Shape& s2, const Map& p21, int low, int k,
                                        const DescriptorEnergy& energy);

/// The wave kernel signatures that intrinsic_distortion compares: `energies` log-energies over the first k eigenpairs
/// (at most the basis), each row scaled to sum 1. They depend on the shape alone: compute them once per shape.
Eigen::MatrixXd signature_rows(const Shape& s, int k, int energies);
/// How far a pair of point maps is from preserving the shapes' wave kernel signatures w1, w2 (signature_rows;
/// intrinsic, so an isometry and its mirror image preserve them, a map that stretches does not): per vertex the L1
/// distance between its signature and its match's, mass-weighted mean, averaged over both maps. 0 for an exact
/// isometry.
double intrinsic_distortion(const Shape& s1, const Shape& s2, const Eigen::MatrixXd& w1, const Eigen::MatrixXd& w2,
                            const Map& p12, const Map& p21);

/// Shortest paths along a shape's edges (Dijkstra on a compressed-sparse-row graph of the scaled mesh, so in
/// unit-area units; an upper bound of the geodesic distance that tends to it as the mesh is refined). Vertices another
/// component holds are at +∞.
class EdgeGeodesics {
 public:
  explicit EdgeGeodesics(const Shape& s);
  ~EdgeGeodesics();
  EdgeGeodesics(const EdgeGeodesics&) = delete;
  EdgeGeodesics& operator=(const EdgeGeodesics&) = delete;
  /// Row r: the distances from sources[r] to every vertex (sources.size() × n), the sources split over `threads`.
  Eigen::MatrixXd rows(const std::vector<int>& sources, int threads) const;
  /// Farthest-point sampling: `count` vertices (at most the shape's), the first `first`, each next one the vertex
  /// farthest from those before (a vertex no sample reaches, on another component, counts as farthest); their
  /// distance rows in `distances` (count × n).
  std::vector<int> farthest_points(int count, int first, Eigen::MatrixXd* distances) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The largest mutually consistent set among candidate correspondences (spectral matching, Leordeanu & Hebert 2005):
/// pair i joins vertex first[i] of shape 1 to a vertex of shape 2; d1(i, j) is the geodesic distance between the
/// shape-1 vertices of pairs i and j, d2(i, j) that between their shape-2 vertices. Two pairs agree with weight
/// exp(−(d1 − d2)² / 2σ²), pairs of one shape-1 vertex not at all; the principal eigenvector of these weights ranks the
/// pairs, and they are taken in its order while each agrees within `tolerance` (|d1 − d2|) with every one taken and
/// shares no shape-1 vertex with one. Outliers that agree with nothing, or with each other only by chance, do not
/// outvote a consistent minority, and a set that mixes a part with its mirror image is not consistent.
std::vector<char> consistent_pairs(const Eigen::MatrixXd& d1, const Eigen::MatrixXd& d2, const std::vector<int>& first,
                                   double sigma, double tolerance);

/// Point maps from landmark pairs alone: every vertex is described by its distances to the landmarks (rows1:
/// landmarks × n1 on shape 1, rows2: their matches' distances × n2 on shape 2, +∞ replaced by `cap`), and matched to
/// the vertex of the other shape whose description is nearest (exact search, both ways from one product).
MapPair landmark_maps(const Eigen::MatrixXd& rows1, const Eigen::MatrixXd& rows2, double cap, int threads);

/// Point maps from the features' matches that agree on geodesic distances: `landmarks` farthest-point samples of
/// shape 1 (EdgeGeodesics, from vertex 0), each matched to the nearest feature row of shape 2 (cosine: rows
/// L2-normalised first), the consistent ones kept (consistent_pairs with sigma and tolerance, unit-area units) and
/// every vertex matched by its distances to them (landmark_maps). It depends on the features and the shapes alone,
/// not on any map: a refinement that settled on a wrong twin (a front on a back, a left on a right) has no say in it.
/// Empty maps when no pair is consistent.
struct ConsistencyReport {
  int landmarks = 0;   ///< landmark pairs tried
  int consistent = 0;  ///< of them kept
  double seconds = 0;
};
MapPair consistent_feature_maps(const Shape& s1, const Shape& s2, const FeatureMatrix& f1, const FeatureMatrix& f2,
                                bool cosine, int landmarks, double sigma, double tolerance, int threads,
                                ConsistencyReport* report = nullptr);

/// The spectral sizes of a refinement schedule: start, start + step, … up to end (inclusive when reached).
std::vector<int> spectral_sizes(int start, int end, int step);

/// Where a refinement spent its time and floating-point work (accumulated over calls), and how many iterations it
/// ran. The work counts 2 per multiply-add: of the dense n×k products (the k×k solves add < 1 %), of the global
/// searches' products (a local descent's few distances are not counted), and for the embeddings of the sparse
/// LDLᵀ factorisations (Σ_j c_j (c_j + 3), c_j the entries of column j of L below the diagonal) and their solves.
struct RefinementReport {
  double functional_map_seconds = 0;  ///< functional maps from point maps, and their embeddings Φ C
  double embedding_seconds = 0;       ///< smooth (RHM) embeddings: sparse factorisation + solves
  double search_seconds = 0;          ///< nearest-neighbour point-map steps
  double functional_map_flop = 0, embedding_flop = 0, search_flop = 0;
  int iterations = 0;
};

/// ZoomOut (Melzi et al. 2019), both directions independently: at each size, C from the point map, then the
/// point map from C.
void zoomout(const Shape& s1, const Shape& s2, Map& p12, Map& p21, const std::vector<int>& sizes, int inner,
             const Search& search, RefinementReport* report = nullptr);

/// Smooth discrete optimisation (Magnet et al. 2022, "Smooth Non-Rigid Shape Matching via Effective Dirichlet
/// Energy Optimization"), the reference `zoomout_rhm` recipe: at each spectral size and inner iteration,
///  1. C12, C21 from both point maps with the bijective energy ‖Φ2 C12 − Π21 Φ1‖²_M2 + w ‖Π12 Φ2 C12 − Φ1‖²_M1,
///  2. the smooth embeddings Y12 (1 placed on 2) and Y21 (RHM: a Dirichlet-energy solve coupled to the point
///     maps, with a strong bijectivity term),
///  3. both point maps by nearest neighbours in the joint primal + spectral embedding.
struct SmoothDiscrete {
  double spectral_coupling_weight = 1;     ///< sp couple_weight
  double spectral_bijectivity_weight = 1;  ///< sp bij_weight
  double spectral_reweight = 0.25;         ///< sp global_reweight (scale of the spectral embedding)
  double smooth_weight = 1;                ///< sm smooth_weight (Dirichlet energy)
  double primal_coupling_weight = 1;       ///< sm couple_weight
  double primal_bijectivity_weight = 1e4;  ///< sm bij_weight
  double primal_reweight_start = 0.15;     ///< sm_weight_range: geometric schedule of the primal embedding's
  double primal_reweight_end = 1.5;        ///< scale over the outer iterations
};
/// `step`, when given, is called after each iteration with the iterations done and their total (progress reports).
void smooth_discrete(const Shape& s1, const Shape& s2, Map& p12, Map& p21, const std::vector<int>& sizes, int inner,
                     const SmoothDiscrete& params, const Search& search, RefinementReport* report = nullptr,
                     const std::function<void(int done, int total)>& step = nullptr);

}  // namespace twosq::fmap
