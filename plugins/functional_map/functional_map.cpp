// `functional_map` matcher (TwoSquared §3.2): an initial point map in both directions — from the cosine
// similarity of the features (the paper), or from a descriptor-based functional map — refined by ZoomOut or
// by smooth discrete optimisation (the reference `zoomout_rhm` recipe, the default), the orientation check (parts
// sent onto their mirror image or seen from behind, repaired from the shapes' own symmetries or the maps' low
// frequencies), then the closed-loop check and the paper's confidence. Bases come from twosquared::spectral (cached per
// mesh). Both meshes are matched at unit area; vertices in no non-degenerate triangle are left out of the matching
// (they have no surface): they have no match in either direction and never appear in the correspondences.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "fmap_dense.hpp"
#include "fmap_solvers.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/plugin.hpp"
#include "twosq/resources.hpp"
#include "twosq/simplify/simplify.hpp"
#include "twosq/spatial/closed_loop.hpp"
#include "twosq/spatial/feature_pca.hpp"
#include "twosq/spectral/spectral.hpp"

namespace twosq::plugins {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

FeatureMatrix part_rows(const FeatureMatrix& f, const std::vector<int>& original) {
  FeatureMatrix out(Index(original.size()), f.cols());
  for (std::size_t i = 0; i < original.size(); ++i) out.row(Index(i)) = f.row(original[i]);
  return out;
}

/// Landmark pairs (lm1[i] of shape 1 with lm2[i] of shape 2) pinned in both point maps.
void pin_landmarks(const std::vector<int>& lm1, const std::vector<int>& lm2, fmap::Map& p12, fmap::Map& p21) {
  for (std::size_t i = 0; i < lm1.size(); ++i) {
    p12[std::size_t(lm1[i])] = lm2[i];
    p21[std::size_t(lm2[i])] = lm1[i];
  }
}

/// The simplified copy of a mesh's surface part, in part ids. A part that is the whole mesh (no vertex outside a
/// non-degenerate triangle) is the mesh renumbered: its copy is made from the mesh itself, as the descriptors' is, so
/// that the process's kept copy serves both.
simplify::Simplified simplified_copy(const Mesh& mesh, const spectral::SurfacePart& part, Index size,
                                     const std::vector<int>& locked) {
  if (part.isolated() > 0 || part.mesh.num_triangles() != mesh.num_triangles())
    return simplify::simplify_to_vertices(part.mesh, size, locked);
  std::vector<int> ids;
  for (const int v : locked) ids.push_back(part.original[std::size_t(v)]);
  simplify::Simplified copy = simplify::simplify_to_vertices(mesh, size, ids);
  for (int& v : copy.original) v = part.part[std::size_t(v)];
  return copy;
}

}  // namespace

/// The most eigenpairs, spectral sizes and functional-map sizes a config may ask for (the basis of a 100k-vertex
/// mesh at 1000 eigenpairs is 0.8 GB, and the solver's memory is checked against the budget too).
constexpr int kMaxEigenpairs = 1000;
/// The eigenfunctions of the orientation check's low-pass filter (see fmap::turned_over_region).
constexpr int kOrientationSmoothing = 20;
/// The orientation check's score: the share turned over + this × the relative growth of the intrinsic distortion.
constexpr double kDistortionWeight = 0.5;
/// Rounds of the orientation check at most (each makes and refines two candidates, the first also a third).
constexpr int kOrientationRounds = 2;
/// The eigenfunctions whose images the orientation check's oriented candidate keeps, and its orientation weight.
constexpr int kLowFrequencies = 10;
constexpr double kOrientedWeight = 1.0;
/// The spectral size of the functional map a shape's symmetry starts from (refined up to the basis size).
constexpr int kSymmetryFmapSize = 20;
/// The orientation check's consistent candidate (fmap::consistent_feature_maps): landmarks, the agreement weights'
/// width and the largest disagreement of two kept pairs' geodesic distances (unit-area units).
constexpr int kConsistencyLandmarks = 200;
constexpr double kConsistencySigma = 0.05;
constexpr double kConsistencyTolerance = 0.15;

TWOSQ_ENUM(Initialization, similarity, functional_map);
TWOSQ_ENUM(Refinement, none, zoomout, smooth_discrete);
TWOSQ_ENUM(KeepMaps, better, repaired);

struct FunctionalMapOptions {
  // Basis.
  int num_eigenvectors = 0;
  int eigen_max_iterations = 1000;
  // Features.
  int feature_pca = 0;
  // Initial point maps.
  Initialization initialization = Initialization::similarity;
  FeatureMetric metric = FeatureMetric::cosine;
  int fmap_size = 35;
  fmap::DescriptorEnergy energy;
  int num_descriptors = 20;
  std::filesystem::path landmarks;
  // Refinement.
  Refinement refinement = Refinement::smooth_discrete;
  int spectral_start = 10, spectral_end = 60, spectral_step = 5, inner_iterations = 5;
  fmap::SmoothDiscrete smooth;
  std::vector<double> primal_reweight_range = {0.15, 1.5};
  // Nearest-neighbour search in embedding spaces.
  NearestSearch search{.trees = 1, .checks = 16};
  bool local_search = true;
  // Orientation check of the refined maps.
  bool orientation_check = true;
  double orientation_check_threshold = 0.2;
  KeepMaps orientation_check_keep = KeepMaps::better;
  // Closed-loop check and confidence.
  bool closed_loop_check = true;
  ClosedLoopParams closed_loop;
  // Dense meshes.
  Index simplify_above = 15000;
  Index simplified_vertices = 6000;
  int threads = 0;
};

/// Where a match spent its time.
struct MatchTimes {
  double basis_seconds = 0, initialization_seconds = 0, refinement_seconds = 0, closed_loop_seconds = 0;
  double simplify_seconds = 0, lift_seconds = 0;  ///< the dense-mesh path (simplify_above)
  double match_seconds = 0;
  double initialization_flop = 0;  ///< of the similarity's product (2 n1 n2 d; 0 for the functional map's)
  fmap::RefinementReport refinement;
  template <class F>
  void visit(F&& f) const {
    f("basis_seconds", basis_seconds), f("initialization_seconds", initialization_seconds);
    f("refinement_seconds", refinement_seconds), f("refinement_iterations", refinement.iterations);
    f("refinement_functional_map_seconds", refinement.functional_map_seconds);
    f("refinement_embedding_seconds", refinement.embedding_seconds);
    f("refinement_search_seconds", refinement.search_seconds);
    f("initialization_flop", initialization_flop);
    f("refinement_functional_map_flop", refinement.functional_map_flop);
    f("refinement_embedding_flop", refinement.embedding_flop);
    f("refinement_search_flop", refinement.search_flop);
    f("simplify_seconds", simplify_seconds), f("lift_seconds", lift_seconds);
    f("closed_loop_seconds", closed_loop_seconds), f("match_seconds", match_seconds);
  }
};

class FunctionalMap final : public WithOptions<Matcher, FunctionalMapOptions> {
 private:
  using O = FunctionalMapOptions;
  void declare(OptionSpecs<O>& s) const override {
    // Basis.
    s.integer("num_eigenvectors", &O::num_eigenvectors,
              "Laplace–Beltrami eigenpairs per mesh (0: as many as the recipe uses, i.e. the largest of fmap_size "
              "and spectral_end)")
        .at_least(0)
        .at_most(kMaxEigenpairs);
    s.integer("eigen_max_iterations", &O::eigen_max_iterations,
              "bound on the eigensolver's Lanczos restarts (not converging within it is an error saying how many "
              "eigenpairs did)")
        .at_least(1)
        .at_most(100000);
    // Initial point maps.
    s.choice("initialization", &O::initialization,
             "initial point maps: nearest feature in both directions (the paper), or the point maps of a "
             "descriptor-based functional map");
    s.choice("metric", &O::metric,
             "how feature rows are compared (initialization: similarity, the orientation "
             "check's landmarks); cosine = L2 on L2-normalised rows")
        .renamed_from("similarity");
    s.integer("feature_pca", &O::feature_pca,
              "reduce both meshes' features to this many principal components, fitted on the two together so that "
              "they share one basis (0: off; at most the features' dimension)")
        .at_least(0)
        .at_most(4096);
    s.integer("fmap_size", &O::fmap_size, "spectral size of the descriptor-based functional map")
        .at_least(1)
        .at_most(kMaxEigenpairs);
    OptionSpecs<fmap::DescriptorEnergy> energy = s.group(&O::energy);
    energy.real("descriptor_weight", &fmap::DescriptorEnergy::descriptor_weight, "descriptor preservation ‖C A − B‖²")
        .at_least(0);
    energy
        .real("laplacian_weight", &fmap::DescriptorEnergy::laplacian_weight,
              "Laplacian commutativity ‖C Λ1 − Λ2 C‖² (eigenvalue gaps normalised)")
        .at_least(0);
    energy
        .real("descriptor_commutativity_weight", &fmap::DescriptorEnergy::commutativity_weight,
              "descriptor commutativity Σ_f ‖C D1_f − D2_f C‖²")
        .at_least(0);
    energy
        .real("orientation_weight", &fmap::DescriptorEnergy::orientation_weight,
              "orientation preservation Σ_f ‖C O1_f − O2_f C‖² (Ren et al. 2018; O_f: ⟨n, ∇f × ∇g⟩ of descriptor f), "
              "relative to the descriptor commutativity's scale; tells a map from its mirror image")
        .at_least(0)
        .at_most(1e6);
    s.integer("num_descriptors", &O::num_descriptors,
              "feature columns used by the functional map, evenly spaced (0: all; pyFM subsamples WKS 100 → 20)")
        .at_least(0)
        .at_most(100000);
    s.path("landmarks", &O::landmarks,
           "optional CSV (source,target[,confidence]) of landmark vertex pairs: their heat-kernel maps join the "
           "descriptors, and the point maps are pinned at them");
    energy
        .integer("fmap_max_iterations", &fmap::DescriptorEnergy::max_iterations,
                 "conjugate-gradient iterations for the functional map")
        .at_least(1)
        .at_most(1000000);
    // Refinement.
    s.choice("refinement", &O::refinement,
             "none; ZoomOut (Melzi et al. 2019); smooth discrete optimisation with the RHM energy (Magnet et "
             "al. 2022, the reference zoomout_rhm recipe)");
    s.integer("spectral_start", &O::spectral_start, "first spectral size of the refinement")
        .at_least(1)
        .at_most(kMaxEigenpairs);
    s.integer("spectral_end", &O::spectral_end, "last spectral size of the refinement")
        .at_least(1)
        .at_most(kMaxEigenpairs);
    s.integer("spectral_step", &O::spectral_step, "spectral size increment").at_least(1).at_most(kMaxEigenpairs);
    s.integer("inner_iterations", &O::inner_iterations, "iterations at each spectral size").at_least(1).at_most(1000);
    OptionSpecs<fmap::SmoothDiscrete> smooth = s.group(&O::smooth);
    smooth
        .real("spectral_bijectivity_weight", &fmap::SmoothDiscrete::spectral_bijectivity_weight,
              "smooth_discrete: bijectivity of the functional maps")
        .at_least(0);
    smooth
        .real("spectral_reweight", &fmap::SmoothDiscrete::spectral_reweight,
              "smooth_discrete: scale of the spectral embedding")
        .greater_than(0);
    smooth
        .real("primal_coupling_weight", &fmap::SmoothDiscrete::primal_coupling_weight,
              "smooth_discrete: coupling of the smooth embedding to the point map")
        .greater_than(0);
    smooth
        .real("primal_bijectivity_weight", &fmap::SmoothDiscrete::primal_bijectivity_weight,
              "smooth_discrete: bijectivity of the smooth embedding")
        .at_least(0);
    s.real_list("primal_reweight_range", &O::primal_reweight_range,
                "smooth_discrete: the primal embedding's scale, geometric from the first to the last spectral size")
        .size(2)
        .greater_than(0);
    // Nearest-neighbour search in embedding spaces.
    declare_search(s, &O::search);  // the point-map steps' global search (approximate ones polished by descent)
    s.boolean("local_search", &O::local_search,
              "after the first iteration at each spectral size, search by descent from the previous match over the "
              "target's edges instead of globally (the map moves little between inner iterations)");
    // Orientation check.
    s.boolean("orientation_check", &O::orientation_check,
              "after the refinement, find the parts the maps turn over (a part sent onto its mirror image, such as a "
              "left limb onto the right one or the whole shape, or a front sent onto a back); where they cover more "
              "than orientation_check_threshold of either surface, refine three candidates — those parts matched to "
              "the mirror image of their match (each shape's own bilateral symmetry), the orientation-preserving "
              "functional map of the maps' low frequencies, and maps rebuilt from the features' own matches of 200 "
              "landmarks where they agree on geodesic distances — and keep the one that turns over least, counting "
              "half the relative growth of the intrinsic distortion (wave kernel signatures not preserved) against "
              "it; at most twice");
    s.real("orientation_check_threshold", &O::orientation_check_threshold,
           "orientation_check: the share of either surface's area in turned-over regions above which the "
           "candidates are made and refined")
        .greater_than(0)
        .less_than(1);
    s.choice("orientation_check_keep", &O::orientation_check_keep,
             "orientation_check: better keeps the best-scoring maps (see orientation_check); repaired keeps the maps "
             "re-seeded from the symmetries whenever they were made (for ablations)");
    // Closed-loop check and confidence.
    s.boolean("closed_loop_check", &O::closed_loop_check,
              "keep only matches whose loop source → target → source closes within δ (false: every vertex, "
              "confidence 1)");
    declare_closed_loop(s, &O::closed_loop);
    // Dense meshes.
    s.integer("simplify_above", &O::simplify_above,
              "match meshes with more vertices than this (either of the two) through simplified copies of "
              "simplified_vertices vertices each — quadric-error collapses onto the meshes' own vertices, which keep "
              "their features — and carry the copies' maps back to every vertex: a vertex goes to the image of its "
              "closest point on its copy, blended from the copy triangle's corners' matches where those lie together "
              "(0: always match the meshes themselves)")
        .at_least(0)
        .at_most(simplify::kMaxVertices);
    s.integer("simplified_vertices", &O::simplified_vertices,
              "simplify_above: the vertices of each simplified copy (a mesh with fewer is matched whole); landmarks "
              "are kept")
        .at_least(simplify::kMinCopyVertices)
        .at_most(simplify::kMaxVertices);
    declare_threads(s, &O::threads, "threads");
  }

  void check_options(O& o, const Params& p) const override {
    if (!o.landmarks.empty()) {  // readable and well-formed now; the ids are checked against the meshes at match time
      if (const std::string problem = regular_file_problem(o.landmarks, "landmarks file"); !problem.empty())
        throw p.error("landmarks", problem);
      try {
        read_correspondences_csv(o.landmarks);
      } catch (const InputError& e) {
        throw p.error("landmarks", e.what());
      }
    }
    if (o.refinement != Refinement::none && o.spectral_start > o.spectral_end)
      throw p.error("spectral_end", "spectral_end = " + std::to_string(o.spectral_end) +
                                        " is below spectral_start = " + std::to_string(o.spectral_start) +
                                        "; the refinement grows the spectral size from start to end");
    if (o.simplify_above > 0 && o.simplified_vertices >= o.simplify_above)
      throw p.error("simplified_vertices", "simplified_vertices = " + std::to_string(o.simplified_vertices) +
                                               " is not below simplify_above = " + std::to_string(o.simplify_above) +
                                               "; the copies of a dense mesh have fewer vertices than it");
    o.smooth.primal_reweight_start = o.primal_reweight_range[0];
    o.smooth.primal_reweight_end = o.primal_reweight_range[1];
  }

  int basis_size() const {
    const O& o = options();
    if (o.num_eigenvectors > 0) return o.num_eigenvectors;
    // The orientation check's symmetries start from a functional map.
    int k = o.initialization == Initialization::functional_map || o.orientation_check ? o.fmap_size : 1;
    if (o.refinement != Refinement::none)
      k = std::max(k, fmap::spectral_sizes(o.spectral_start, o.spectral_end, o.spectral_step).back());
    return k;
  }

  fmap::Shape prepare(const Mesh& mesh, const char* which, int k) const {
    try {
      return fmap::make_shape(mesh, k, options().eigen_max_iterations);
    } catch (const InputError& e) {
      throw InputError(std::string("functional_map: the ") + which + " mesh's basis: " + e.what() +
                       " (num_eigenvectors = " + std::to_string(k) +
                       (options().num_eigenvectors == 0 ? ", from fmap_size / spectral_end" : "") + ")");
    }
  }
  void report(const fmap::Shape& s, const Mesh& mesh, const char* which, int k, Context& context) const {
    context.log(std::string("functional_map: ") + which + " basis " + std::to_string(k) + " eigenpairs, " +
                std::to_string(mesh.num_vertices()) + " vertices, " + format_number(s.basis->seconds, 3) + " s" +
                (s.basis->from_cache ? " (cached)" : ""));
    context.metric(std::string(which) + "_basis_seconds", s.basis->from_cache ? 0.0 : s.basis->seconds);
  }

  // Descriptor columns for the functional map: every num_descriptors-th feature, plus landmark heat maps.
  Eigen::MatrixXd descriptors(const FeatureMatrix& f, const fmap::Shape& s, const std::vector<int>& landmarks,
                              int k) const {
    const Index d = f.cols();
    const int wanted = options().num_descriptors;
    std::vector<Index> cols;
    if (wanted == 0 || wanted >= d) {
      for (Index c = 0; c < d; ++c) cols.push_back(c);
    } else {
      for (int i = 0; i < wanted; ++i)
        cols.push_back(Index(std::llround(double(i) * double(d - 1) / double(std::max(1, wanted - 1)))));
    }
    // Heat-kernel maps of the landmarks at three times over HKS's range.
    const spectral::HeatTimes range = spectral::heat_time_range(s.basis->eigenvalues, k);
    const std::vector<double> times = {range.min, std::sqrt(range.min * range.max), range.max};
    Eigen::MatrixXd out(f.rows(), Index(cols.size() + landmarks.size() * times.size()));
    for (std::size_t c = 0; c < cols.size(); ++c) out.col(Index(c)) = f.col(cols[c]).cast<double>();
    // Heat-kernel map of landmark l at time t: Σ_j e^{−tλ_j} φ_j(l) φ_j.
    Index c = Index(cols.size());
    const auto phi = s.phi(k);
    for (int l : landmarks)
      for (double t : times) {
        const Eigen::VectorXd w =
            (-t * s.basis->eigenvalues.head(k).array()).exp().matrix().cwiseProduct(phi.row(l).transpose());
        out.col(c++) = phi * w;
      }
    return out;
  }

  /// The landmark pairs of the options' CSV in part ids (both vertices must lie on a surface triangle).
  std::pair<std::vector<int>, std::vector<int>> landmarks(const Mesh& source, const Mesh& target,
                                                          const spectral::SurfacePart& ps,
                                                          const spectral::SurfacePart& pt) const {
    std::vector<int> lm_s, lm_t;
    const std::filesystem::path& path = options().landmarks;
    if (path.empty()) return {lm_s, lm_t};
    const Correspondences lm = read_correspondences_csv(path);
    for (Index i = 0; i < lm.size(); ++i) {
      const int a = lm.source[i], b = lm.target[i];
      auto bad = [&](const char* side, int id, Index n) {
        return InputError("functional_map: landmark " + std::to_string(i + 1) + " in " + path.string() + ": " + side +
                          " vertex " + std::to_string(id) + " is not a vertex of a surface triangle " +
                          "(the mesh has " + std::to_string(n) + " vertices)");
      };
      if (a < 0 || a >= source.num_vertices() || ps.part[std::size_t(a)] < 0)
        throw bad("source", a, source.num_vertices());
      if (b < 0 || b >= target.num_vertices() || pt.part[std::size_t(b)] < 0)
        throw bad("target", b, target.num_vertices());
      lm_s.push_back(ps.part[std::size_t(a)]);
      lm_t.push_back(pt.part[std::size_t(b)]);
    }
    return {lm_s, lm_t};
  }

  /// The point maps between two surface meshes (shape 1: the source): bases, initial maps, refinement and the
  /// orientation check, landmarks (vertex ids of m1, m2) pinned. Its metrics and log lines are of these meshes.
  fmap::MapPair match_surfaces(const Mesh& m1, const Mesh& m2, FeatureMatrix f1, FeatureMatrix f2,
                               const std::vector<int>& lm_s, const std::vector<int>& lm_t, int threads,
                               const fmap::Search& search, MatchTimes& times, Context& context) const {
    const O& o = options();
    auto pin = [&](fmap::Map& p12, fmap::Map& p21) { pin_landmarks(lm_s, lm_t, p12, p21); };
    const int k = basis_size();
    auto t0 = Clock::now();
    // One basis after the other: side by side they were no faster on 2 cores (0.12–0.18 s for a 5k pair against
    // 0.14–0.19 s), their solvers already sharing the cores.
    const fmap::Shape s1 = prepare(m1, "source", k), s2 = prepare(m2, "target", k);
    report(s1, m1, "source", k, context);
    report(s2, m2, "target", k, context);
    times.basis_seconds = since(t0);

    if (o.feature_pca > 0) {
      const double dim = double(f1.cols());
      check_memory(8.0 * 3.0 * dim * dim + 4.0 * double(f1.rows() + f2.rows()) * (dim + o.feature_pca),
                   "functional_map", "feature_pca's scatter matrix and eigenvectors");
      if (o.feature_pca > f1.cols())
        throw InputError("functional_map: feature_pca = " + std::to_string(o.feature_pca) + " exceeds the features' " +
                         std::to_string(f1.cols()) + " dimensions");
      t0 = Clock::now();
      JointPca pca = joint_pca(f1, f2, o.feature_pca);
      f1 = std::move(pca.a), f2 = std::move(pca.b);
      context.metric("feature_pca_explained", pca.explained.sum());
      context.metric("feature_pca_seconds", since(t0));
    }
    // The initial point maps of one initialization (landmarks pinned).
    auto initialize = [&](Initialization init, fmap::Map& p12, fmap::Map& p21) {
      if (init == Initialization::similarity) {
        const bool cosine = o.metric == FeatureMetric::cosine;
        fmap::MapPair maps = fmap::most_similar(f1, f2, cosine, threads);
        p12 = std::move(maps.p12), p21 = std::move(maps.p21);
      } else {
        const int kf = std::min(o.fmap_size, k);
        const Eigen::MatrixXd d1 = descriptors(f1, s1, lm_s, k), d2 = descriptors(f2, s2, lm_t, k);
        fmap::SolveReport r12, r21;
        const Eigen::MatrixXd c12 = fmap::descriptor_functional_map(s1, s2, d1, d2, kf, o.energy, &r12);
        const Eigen::MatrixXd c21 = fmap::descriptor_functional_map(s2, s1, d2, d1, kf, o.energy, &r21);
        for (const auto* r : {&r12, &r21})
          if (!r->converged)
            context.log("functional_map: the functional-map solve stopped after " + std::to_string(r->iterations) +
                        " iterations at relative residual " + format_number(r->relative_residual, 3) +
                        " (raise fmap_max_iterations for an exact minimiser)");
        context.metric("fmap_iterations", double(std::max(r12.iterations, r21.iterations)));
        p21 = fmap::point_map_21(s1, s2, c12, search);
        p12 = fmap::point_map_21(s2, s1, c21, search);
      }
      pin(p12, p21);
    };
    auto refine = [&](fmap::Map& p12, fmap::Map& p21) {
      if (o.refinement == Refinement::none) return;
      const std::vector<int> sizes = fmap::spectral_sizes(o.spectral_start, o.spectral_end, o.spectral_step);
      if (o.refinement == Refinement::zoomout) {
        // ZoomOut refines each direction on its own; the landmarks are pinned after every size.
        for (std::size_t i = 0; i < sizes.size(); ++i) {
          fmap::zoomout(s1, s2, p12, p21, {sizes[i]}, o.inner_iterations, search, &times.refinement);
          pin(p12, p21);
          context.progress("refinement sizes", std::int64_t(i + 1), std::int64_t(sizes.size()), "");
        }
      } else {
        fmap::smooth_discrete(s1, s2, p12, p21, sizes, o.inner_iterations, o.smooth, search, &times.refinement,
                              [&](int done, int total) { context.progress("refinement iterations", done, total, ""); });
        pin(p12, p21);
      }
    };
    // The share of the surface the maps turn over, averaged over both directions (see reversed_area_share).
    auto reversed = [&](const fmap::Map& p12, const fmap::Map& p21) {
      return 0.5 * (fmap::reversed_area_share(s1, s2, p12) + fmap::reversed_area_share(s2, s1, p21));
    };

    t0 = Clock::now();
    fmap::Map p12, p21;
    initialize(o.initialization, p12, p21);
    times.initialization_seconds = since(t0);
    if (o.initialization == Initialization::similarity)
      times.initialization_flop = 2.0 * double(f1.rows()) * double(f2.rows()) * double(f1.cols());

    t0 = Clock::now();
    refine(p12, p21);
    double turned = reversed(p12, p21);
    context.metric("reversed_area_share", turned);
    // The orientation check (see the orientation_check parameter). A refined map can send a part onto the wrong
    // twin in two ways, and both turn that part's triangles over: onto its mirror image (a left limb onto the right
    // one, or the whole shape), or — a front onto a back — onto the part itself seen from behind, its left still
    // left. Where the maps turn over more of either surface than the threshold (as regions: turned_over_region's
    // low-pass filter ignores a correct map's local noise), three candidates are made and refined: the turned-over
    // regions re-seeded from the shapes' own symmetries (each vertex matched to the mirror image of its match), the
    // orientation-preserving functional map of the maps' own low frequencies (oriented_functional_map), and maps
    // rebuilt from the features' matches of landmarks that agree on geodesic distances (consistent_feature_maps:
    // where the refinement settled on a wrong twin everywhere, so that neither of the first two has a right part to
    // keep, the features still hold enough right matches, and those agree with each other while the wrong ones
    // do not). A map
    // is scored by the share it turns over plus half the relative growth of its intrinsic distortion over the
    // refined maps': re-seeded from the symmetries, a front sent onto a back becomes a left sent onto a right,
    // which turns over little but stretches more. The best-scoring maps are kept, and the check runs once more on
    // them while they still turn over regions above the threshold.
    if (o.orientation_check && o.refinement != Refinement::none) {
      // The distortion and the features' agreement are only needed once a region is turned over (computed then).
      double original_distortion = NAN;
      Eigen::MatrixXd w1, w2;  // the shapes' signature rows, computed with the first distortion
      auto distortion = [&](const fmap::Map& a12, const fmap::Map& a21) {
        if (w1.size() == 0) w1 = fmap::signature_rows(s1, k, 50), w2 = fmap::signature_rows(s2, k, 50);
        return fmap::intrinsic_distortion(s1, s2, w1, w2, a12, a21);
      };
      auto agreement = [&](const fmap::Map& a12, const fmap::Map& a21) {  // mean cosine of matched features
        auto one = [](const FeatureMatrix& a, const FeatureMatrix& b, const fmap::Map& p) {
          double sum = 0;
          for (Index i = 0; i < a.rows(); ++i) {
            const double na = a.row(i).norm(), nb = b.row(p[std::size_t(i)]).norm();
            if (na > 0 && nb > 0) sum += a.row(i).dot(b.row(p[std::size_t(i)])) / (na * nb);
          }
          return sum / double(std::max<Index>(1, a.rows()));
        };
        return 0.5 * (one(f1, f2, a12) + one(f2, f1, a21));
      };
      auto score = [&](double turned_over, double d) {
        return turned_over + kDistortionWeight * (d / original_distortion - 1);
      };
      double current_score = NAN, current_distortion = NAN, current_agreement = NAN;
      std::optional<std::pair<fmap::Map, fmap::Map>> symmetries;
      struct Candidate {
        const char* name = "";
        fmap::Map p12, p21;
        bool refined = false;  // refined and scored
        double turned = 0, distortion = 0, score = 0, agreement = 0;
      };
      auto refine_and_score = [&](Candidate& c) {
        refine(c.p12, c.p21);
        c.turned = reversed(c.p12, c.p21), c.distortion = distortion(c.p12, c.p21);
        c.score = score(c.turned, c.distortion);
        c.agreement = agreement(c.p12, c.p21);
        c.refined = true;
      };
      std::optional<Candidate> consistent;
      std::string kept;
      int tries = 0;
      // A shape whose basis has too few non-zero eigenvalues for its wave kernel signatures (many components, a
      // tiny basis) is left as the refinement made it.
      try {
        for (int round = 0; round < kOrientationRounds; ++round) {
          const std::vector<char> r1 = fmap::turned_over_region(s1, s2, p12, kOrientationSmoothing),
                                  r2 = fmap::turned_over_region(s2, s1, p21, kOrientationSmoothing);
          const double share1 = fmap::area_share(s1, r1), share2 = fmap::area_share(s2, r2);
          if (round == 0) context.metric("turned_over_region_share", std::max(share1, share2));
          if (std::max(share1, share2) <= o.orientation_check_threshold) break;
          ++tries;
          if (round == 0) {
            original_distortion = current_distortion = distortion(p12, p21);
            current_score = score(turned, original_distortion);
            current_agreement = agreement(p12, p21);
          }
          if (!symmetries) {
            const auto ts = Clock::now();
            fmap::SymmetryReport q1, q2;
            symmetries.emplace(fmap::self_symmetry(s1, kSymmetryFmapSize, k, search, &q1),
                               fmap::self_symmetry(s2, kSymmetryFmapSize, k, search, &q2));
            context.metric("symmetry_seconds", since(ts));
            context.metric("source_symmetry_reversed_share", q1.reversed_share);
            context.metric("target_symmetry_reversed_share", q2.reversed_share);
            context.metric("source_symmetry_involution_error", q1.involution_error);
            context.metric("target_symmetry_involution_error", q2.involution_error);
          }
          const auto& [sym1, sym2] = *symmetries;
          std::vector<Candidate> candidates(2);
          candidates[0].name = "symmetric";
          candidates[0].p12 = p12, candidates[0].p21 = p21;
          for (std::size_t i = 0; i < p12.size(); ++i)
            if (r1[i]) candidates[0].p12[i] = sym2[std::size_t(p12[i])];
          for (std::size_t j = 0; j < p21.size(); ++j)
            if (r2[j]) candidates[0].p21[j] = sym1[std::size_t(p21[j])];
          {
            fmap::DescriptorEnergy energy = o.energy;
            energy.orientation_weight = kOrientedWeight;
            const int kf = std::min(o.fmap_size, k), low = std::min(kLowFrequencies, kf);
            candidates[1].name = "oriented";
            candidates[1].p21 =
                fmap::point_map_21(s1, s2, fmap::oriented_functional_map(s1, s2, p21, low, kf, energy), search);
            candidates[1].p12 =
                fmap::point_map_21(s2, s1, fmap::oriented_functional_map(s2, s1, p12, low, kf, energy), search);
          }
          // The third depends on the shapes and features alone: made and refined once, offered in every round.
          if (!consistent) {
            const auto tc = Clock::now();
            fmap::ConsistencyReport q;
            fmap::MapPair maps =
                fmap::consistent_feature_maps(s1, s2, f1, f2, o.metric == FeatureMetric::cosine, kConsistencyLandmarks,
                                              kConsistencySigma, kConsistencyTolerance, threads, &q);
            consistent.emplace();
            consistent->name = "consistent";
            context.metric("consistent_landmarks", double(q.consistent));
            if (!maps.p12.empty()) {
              consistent->p12 = std::move(maps.p12), consistent->p21 = std::move(maps.p21);
              pin(consistent->p12, consistent->p21);
              refine_and_score(*consistent);
            }
            context.metric("consistent_seconds", since(tc));
          }
          if (!consistent->p12.empty()) candidates.push_back(*consistent);
          Candidate* best = nullptr;
          std::string summary;
          for (Candidate& c : candidates) {
            if (!c.refined) refine_and_score(c);
            summary += std::string("; ") + c.name + ": turned over " + format_number(c.turned, 3) + ", distortion " +
                       format_number(c.distortion, 3) + ", feature agreement " + format_number(c.agreement, 4);
            if (o.orientation_check_keep == KeepMaps::repaired ? &c == &candidates[0]
                                                               : c.score < (best ? best->score : current_score))
              best = &c;
          }
          for (const Candidate& c : candidates)
            if (&c != best)
              context.metric("rejected_reversed_area_share", c.turned),
                  context.metric("rejected_intrinsic_distortion", c.distortion);
          context.log("functional_map: the maps turn over " + format_number(turned, 3) + " of the surface (" +
                      format_number(share1, 3) + " and " + format_number(share2, 3) +
                      " of the two shapes in turned-over regions), distortion " + format_number(current_distortion, 3) +
                      ", feature agreement " + format_number(current_agreement, 4) + summary +
                      "; kept: " + (best ? best->name : "the maps as they were"));
          if (!best) break;
          kept += std::string(kept.empty() ? "" : "+") + best->name;
          p12 = std::move(best->p12), p21 = std::move(best->p21);
          turned = best->turned, current_distortion = best->distortion, current_score = best->score;
          current_agreement = best->agreement;
        }
      } catch (const InputError& e) {
        context.log(std::string("functional_map: orientation check skipped: ") + e.what());
      }
      context.metric("orientation_check_rounds", double(tries));
      context.metric("orientation_repaired", kept.empty() ? 0.0 : 1.0);
      context.metric("orientation_repaired_by_symmetry", kept.find("symmetric") != std::string::npos ? 1.0 : 0.0);
      context.metric("orientation_repaired_by_orientation", kept.find("oriented") != std::string::npos ? 1.0 : 0.0);
      context.metric("orientation_repaired_by_consistency", kept.find("consistent") != std::string::npos ? 1.0 : 0.0);
      context.metric("reversed_area_share", turned);
      if (tries) context.metric("intrinsic_distortion", current_distortion);
      if (!kept.empty()) context.log("functional_map: orientation check kept " + kept);
    }
    times.refinement_seconds = since(t0);
    return {std::move(p12), std::move(p21)};
  }

  Correspondences do_match(const Mesh& source, const Mesh& target, const Features* fs, const Features* ft,
                           Context& context) override {
    const O& o = options();
    const auto t_total = Clock::now();
    MatchTimes times;
    const int threads = resolve_threads(o.threads, context);
    // Eigen's own GEMM threading is off while matching: parallelism comes from the explicit loops (searches)
    // with `threads`; Eigen's OpenMP team on top of those oversubscribes the cores (6x slower measured on the
    // bull pair with other work on the machine).
    struct EigenThreads {
      int saved = Eigen::nbThreads();
      EigenThreads() { Eigen::setNbThreads(1); }
      ~EigenThreads() { Eigen::setNbThreads(saved); }
    } eigen_threads;
    fmap::Search search;
    search.nearest = o.search;
    search.nearest.threads = threads;
    search.local = o.local_search;

    // Matching happens on the surface parts; isolated vertices (in no non-degenerate triangle) have no
    // basis and get no correspondence.
    const spectral::SurfacePart ps = spectral::surface_part(source), pt = spectral::surface_part(target);
    if (ps.original.empty() || pt.original.empty())
      throw InputError(std::string("functional_map: the ") + (ps.original.empty() ? "source" : "target") +
                       " mesh has no triangle of non-zero area");
    const Index isolated = ps.isolated() + pt.isolated();
    if (isolated)
      context.log("functional_map: " + std::to_string(isolated) +
                  " vertices in no non-degenerate triangle are left out of the matching");
    context.metric("unmatched_isolated_vertices", double(isolated));

    const auto [lm_s, lm_t] = landmarks(source, target, ps, pt);
    auto pin = [&](fmap::Map& p12, fmap::Map& p21) { pin_landmarks(lm_s, lm_t, p12, p21); };

    FeatureMatrix f1 = part_rows(fs->values, ps.original), f2 = part_rows(ft->values, pt.original);
    fmap::Map p12, p21;
    const Index largest = std::max(ps.mesh.num_vertices(), pt.mesh.num_vertices());
    if (o.simplify_above == 0 || largest <= o.simplify_above) {
      fmap::MapPair maps =
          match_surfaces(ps.mesh, pt.mesh, std::move(f1), std::move(f2), lm_s, lm_t, threads, search, times, context);
      p12 = std::move(maps.p12), p21 = std::move(maps.p21);
    } else {
      // Dense meshes: matched through simplified copies on some of their own vertices, the maps carried back.
      auto t0 = Clock::now();
      simplify::Simplified c1, c2;
      fmap::side_by_side(
          threads, [&] { c1 = simplified_copy(source, ps, o.simplified_vertices, lm_s); },
          [&] { c2 = simplified_copy(target, pt, o.simplified_vertices, lm_t); });
      times.simplify_seconds = since(t0);
      for (const auto* c : {&c1, &c2})
        if (c->refused_triangles)
          context.log("functional_map: " + std::to_string(c->refused_triangles) + " non-manifold triangles of the " +
                      (c == &c1 ? "source" : "target") + " are left out of its simplified copy");
      context.log(
          "functional_map: matching through simplified copies (simplify_above = " + std::to_string(o.simplify_above) +
          "): source " + std::to_string(ps.mesh.num_vertices()) + " → " + std::to_string(c1.mesh.num_vertices()) +
          " vertices, target " + std::to_string(pt.mesh.num_vertices()) + " → " +
          std::to_string(c2.mesh.num_vertices()) + ", " + format_number(times.simplify_seconds, 3) + " s");
      context.metric("source_simplified_vertices", double(c1.mesh.num_vertices()));
      context.metric("target_simplified_vertices", double(c2.mesh.num_vertices()));
      // Landmarks are locked into the copies; one only on triangles OpenMesh refused is on none.
      auto copy_ids = [&](const simplify::Simplified& c, const spectral::SurfacePart& part,
                          const std::vector<int>& ids) {
        std::vector<int> id(std::size_t(part.mesh.num_vertices()), -1), out;
        for (std::size_t i = 0; i < c.original.size(); ++i) id[std::size_t(c.original[i])] = int(i);
        for (const int v : ids) {
          if (id[std::size_t(v)] < 0)  // only on triangles OpenMesh refused (non-manifold)
            throw InputError("functional_map: landmark vertex " + std::to_string(part.original[std::size_t(v)]) +
                             " is on no triangle of its mesh's simplified copy (only on non-manifold ones); set "
                             "simplify_above: 0 or move the landmark");
          out.push_back(id[std::size_t(v)]);
        }
        return out;
      };
      const fmap::MapPair copies =
          match_surfaces(c1.mesh, c2.mesh, part_rows(f1, c1.original), part_rows(f2, c2.original),
                         copy_ids(c1, ps, lm_s), copy_ids(c2, pt, lm_t), threads, search, times, context);
      t0 = Clock::now();
      std::vector<std::vector<int>> rings1, rings2;
      simplify::Embedding e1, e2;
      fmap::side_by_side(
          threads,
          [&] {
            rings1 = simplify::one_rings(ps.mesh);
            e1 = simplify::embed(ps.mesh, rings1, c1, 1);
          },
          [&] {
            rings2 = simplify::one_rings(pt.mesh);
            e2 = simplify::embed(pt.mesh, rings2, c2, 1);
          });
      p12 = fmap::lift_map(c1.mesh, e1, pt.mesh, c2.mesh, c2.original, rings2, copies.p12, threads);
      p21 = fmap::lift_map(c2.mesh, e2, ps.mesh, c1.mesh, c1.original, rings1, copies.p21, threads);
      pin(p12, p21);
      times.lift_seconds = since(t0);
    }

    // Back to original ids; isolated vertices have no match (−1).
    std::vector<int> forward(std::size_t(source.num_vertices()), -1), backward(std::size_t(target.num_vertices()), -1);
    for (std::size_t i = 0; i < forward.size(); ++i)
      if (ps.part[i] >= 0 && p12[std::size_t(ps.part[i])] >= 0)
        forward[i] = pt.original[std::size_t(p12[std::size_t(ps.part[i])])];
    for (std::size_t j = 0; j < backward.size(); ++j)
      if (pt.part[j] >= 0 && p21[std::size_t(pt.part[j])] >= 0)
        backward[j] = ps.original[std::size_t(p21[std::size_t(pt.part[j])])];

    auto t0 = Clock::now();
    Correspondences result;
    if (!o.closed_loop_check) {
      std::vector<int> src, dst;
      for (std::size_t i = 0; i < forward.size(); ++i)
        if (forward[i] >= 0) src.push_back(int(i)), dst.push_back(forward[i]);
      result.source = Eigen::Map<Eigen::VectorXi>(src.data(), Index(src.size()));
      result.target = Eigen::Map<Eigen::VectorXi>(dst.data(), Index(dst.size()));
      result.confidence = Eigen::VectorXf::Ones(Index(src.size()));
      context.metric("survivors", double(result.size()));
      context.metric("survivor_fraction", double(result.size()) / double(source.num_vertices()));
    } else {
      const ClosedLoopResult loop = closed_loop_check(source, target, forward, backward, o.closed_loop.on(source));
      context.report(loop);
      if (loop.correspondences.size() == 0)
        throw no_survivors_error("functional_map", o.closed_loop, loop, " or set closed_loop_check: false");
      result = loop.correspondences;
    }
    times.closed_loop_seconds = since(t0);
    times.match_seconds = since(t_total);
    context.report(times);
    context.log("functional_map: " + std::to_string(result.size()) + " of " + std::to_string(source.num_vertices()) +
                " source vertices matched (" + to_string(o.refinement) + ", " + format_number(times.match_seconds, 3) +
                " s)");
    return result;
  }
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("functional_map", "1.4.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::FunctionalMap>("functional_map",
                                       "functional maps with ZoomOut / smooth discrete refinement, both directions, "
                                       "closed-loop check and confidence");
})
