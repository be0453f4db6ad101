// `functional_map` matcher (TwoSquared §3.2): an initial point map in both directions — from the cosine
// similarity of the features (the paper), or from a descriptor-based functional map — refined by ZoomOut or
// by smooth discrete optimisation (the reference `zoomout_rhm` recipe, the default), then the closed-loop
// check and the paper's confidence. Bases come from twosquared::spectral (cached per mesh). Both meshes are
// matched at unit area; vertices in no non-degenerate triangle are left out of the matching (they have no
// surface) and never appear in the correspondences.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "fmap_solvers.hpp"
#include "twosq/closed_loop.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/plugin.hpp"

namespace twosq::plugins {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A mesh restricted to the vertices of its non-degenerate triangles (the same rule as the spectral
// library's "isolated" vertices), with the map back to the original ids.
struct Compact {
  Mesh mesh;
  std::vector<int> original;  // compact id → original id
  std::vector<int> compact;   // original id → compact id, or −1
};

Compact compacted(const Mesh& m) {
  const Index nf = m.num_triangles();
  Eigen::VectorXd area(nf);
  for (Index f = 0; f < nf; ++f) {
    const Eigen::RowVector3d a = m.vertices.row(m.triangles(f, 0)), b = m.vertices.row(m.triangles(f, 1)),
                             c = m.vertices.row(m.triangles(f, 2));
    area[f] = 0.5 * (b - a).cross(c - a).norm();
  }
  const double tiny = 1e-12 * (nf ? area.mean() : 0.0);
  Compact out;
  out.compact.assign(std::size_t(m.num_vertices()), -1);
  std::vector<Eigen::Vector3i> faces;
  for (Index f = 0; f < nf; ++f) {
    if (!(area[f] > tiny)) continue;
    for (int j = 0; j < 3; ++j) {
      int& id = out.compact[std::size_t(m.triangles(f, j))];
      if (id < 0) {
        id = int(out.original.size());
        out.original.push_back(m.triangles(f, j));
      }
    }
    faces.emplace_back(out.compact[std::size_t(m.triangles(f, 0))], out.compact[std::size_t(m.triangles(f, 1))],
                       out.compact[std::size_t(m.triangles(f, 2))]);
  }
  out.mesh.vertices.resize(Index(out.original.size()), 3);
  for (std::size_t i = 0; i < out.original.size(); ++i)
    out.mesh.vertices.row(Index(i)) = m.vertices.row(out.original[i]);
  out.mesh.triangles.resize(Index(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f) out.mesh.triangles.row(Index(f)) = faces[f].transpose();
  return out;
}

FeatureMatrix compact_rows(const FeatureMatrix& f, const std::vector<int>& original) {
  FeatureMatrix out(Index(original.size()), f.cols());
  for (std::size_t i = 0; i < original.size(); ++i) out.row(Index(i)) = f.row(original[i]);
  return out;
}

}  // namespace

class FunctionalMap final : public Matcher {
 public:
  ParamSpecs parameters() const override {
    ParamSpecs s;
    // Basis.
    s.integer("num_eigenvectors", 0,
              "Laplace–Beltrami eigenpairs per mesh (0: as many as the recipe uses, i.e. the largest of fmap_size "
              "and spectral_end)")
        .at_least(0);
    s.integer("eigen_max_iterations", 1000, "bound on the eigensolver's Lanczos restarts").at_least(1);
    // Initial point maps.
    s.choice("initialization", "similarity", {"similarity", "functional_map"},
             "initial point maps: nearest feature in both directions (the paper), or the point maps of a "
             "descriptor-based functional map");
    s.choice("similarity", "cosine", {"cosine", "l2"}, "feature similarity for initialization: similarity");
    s.integer("fmap_size", 35, "spectral size of the descriptor-based functional map").at_least(1);
    s.real("descriptor_weight", 1.0, "descriptor preservation ‖C A − B‖²").at_least(0);
    s.real("laplacian_weight", 1e-2, "Laplacian commutativity ‖C Λ1 − Λ2 C‖² (eigenvalue gaps normalised)").at_least(0);
    s.real("descriptor_commutativity_weight", 1e-1, "descriptor commutativity Σ_f ‖C D1_f − D2_f C‖²").at_least(0);
    s.integer("num_descriptors", 20,
              "feature columns used by the functional map, evenly spaced (0: all; pyFM subsamples WKS 100 → 20)")
        .at_least(0);
    s.path("landmarks", "",
           "optional CSV (source,target[,confidence]) of landmark vertex pairs: their heat-kernel maps join the "
           "descriptors, and the point maps are pinned at them");
    s.integer("fmap_max_iterations", 2000, "conjugate-gradient iterations for the functional map").at_least(1);
    // Refinement.
    s.choice("refinement", "smooth_discrete", {"none", "zoomout", "smooth_discrete"},
             "none; ZoomOut (Melzi et al. 2019); smooth discrete optimisation with the RHM energy (Magnet et "
             "al. 2022, the reference zoomout_rhm recipe)");
    s.integer("spectral_start", 10, "first spectral size of the refinement").at_least(1);
    s.integer("spectral_end", 60, "last spectral size of the refinement").at_least(1);
    s.integer("spectral_step", 5, "spectral size increment").at_least(1);
    s.integer("inner_iterations", 5, "iterations at each spectral size").at_least(1);
    s.real("spectral_bijectivity_weight", 1.0, "smooth_discrete: bijectivity of the functional maps").at_least(0);
    s.real("spectral_reweight", 0.25, "smooth_discrete: scale of the spectral embedding").greater_than(0);
    s.real("primal_coupling_weight", 1.0, "smooth_discrete: coupling of the smooth embedding to the point map")
        .greater_than(0);
    s.real("primal_bijectivity_weight", 1e4, "smooth_discrete: bijectivity of the smooth embedding").at_least(0);
    s.real_list("primal_reweight_range", {0.15, 1.5},
                "smooth_discrete: the primal embedding's scale, geometric from the first to the last spectral size");
    // Nearest-neighbour search in embedding spaces.
    s.choice("search", "exact", {"exact", "kdtree"},
             "global nearest-neighbour search of the point-map steps: exact (blocked float GEMM), or FLANN "
             "randomised k-d trees polished by descent over the target's edges (faster, but on TOSCA cat1<-cat0 "
             "it sent the refinement into a flipped map: 0.21 vs 0.045 mean geodesic error)");
    s.boolean("local_search", true,
              "after the first iteration at each spectral size, search by descent from the previous match over the "
              "target's edges instead of globally (the map moves little between inner iterations)");
    s.integer("trees", 1, "randomised k-d trees (search: kdtree)").at_least(1).at_most(16);
    s.integer("checks", 16, "leaves checked per query (search: kdtree)").at_least(1);
    // Closed-loop check and confidence.
    s.boolean("closed_loop_check", true,
              "keep only matches whose loop source → target → source closes within δ (false: every vertex, "
              "confidence 1)");
    s.real("closed_loop_threshold", 0.05, "δ, in closed_loop_unit").greater_than(0);
    s.choice("closed_loop_unit", "sqrt_area", {"sqrt_area", "bbox_diagonal", "mean_edge_length"},
             "unit of closed_loop_threshold, measured on the source mesh");
    s.choice("closed_loop_distance", "geodesic", {"geodesic", "euclidean"},
             "loop distance: along mesh edges (≈ geodesic; ∞ across components) or a straight line");
    s.integer("threads", 0, "threads (0: the run's thread count)").at_least(0);
    return s;
  }

 private:
  void do_configure(const Params& p) override {
    num_eigenvectors_ = int(p.get_int("num_eigenvectors"));
    eigen_max_iterations_ = int(p.get_int("eigen_max_iterations"));
    fm_init_ = p.get_string("initialization") == "functional_map";
    cosine_ = p.get_string("similarity") == "cosine";
    fmap_size_ = int(p.get_int("fmap_size"));
    energy_.descriptor_weight = p.get_real("descriptor_weight");
    energy_.laplacian_weight = p.get_real("laplacian_weight");
    energy_.commutativity_weight = p.get_real("descriptor_commutativity_weight");
    energy_.max_iterations = int(p.get_int("fmap_max_iterations"));
    num_descriptors_ = int(p.get_int("num_descriptors"));
    landmarks_path_ = p.get_path("landmarks");  // empty when not given
    refinement_ = p.get_string("refinement");
    start_ = int(p.get_int("spectral_start"));
    end_ = int(p.get_int("spectral_end"));
    step_ = int(p.get_int("spectral_step"));
    inner_ = int(p.get_int("inner_iterations"));
    if (refinement_ != "none" && start_ > end_)
      throw p.error("spectral_end", "spectral_end = " + std::to_string(end_) +
                                        " is below spectral_start = " + std::to_string(start_) +
                                        "; the refinement grows the spectral size from start to end");
    sd_.spectral_bijectivity_weight = p.get_real("spectral_bijectivity_weight");
    sd_.spectral_reweight = p.get_real("spectral_reweight");
    sd_.primal_coupling_weight = p.get_real("primal_coupling_weight");
    sd_.primal_bijectivity_weight = p.get_real("primal_bijectivity_weight");
    const auto& range = p.get_real_list("primal_reweight_range");
    if (range.size() != 2 || !(range[0] > 0) || !(range[1] > 0))
      throw p.error("primal_reweight_range", "primal_reweight_range must be two positive numbers [first, last]");
    sd_.primal_reweight_start = range[0];
    sd_.primal_reweight_end = range[1];
    search_.kind = p.get_string("search") == "kdtree" ? fmap::Search::Kind::kdtree : fmap::Search::Kind::exact;
    search_.local = p.get_bool("local_search");
    search_.trees = int(p.get_int("trees"));
    search_.checks = int(p.get_int("checks"));
    check_ = p.get_bool("closed_loop_check");
    threshold_ = p.get_real("closed_loop_threshold");
    unit_ = p.get_string("closed_loop_unit");
    geodesic_ = p.get_string("closed_loop_distance") == "geodesic";
    threads_ = int(p.get_int("threads"));
  }

  int basis_size() const {
    if (num_eigenvectors_ > 0) return num_eigenvectors_;
    int k = fm_init_ ? fmap_size_ : 1;
    if (refinement_ != "none") k = std::max(k, fmap::spectral_sizes(start_, end_, step_).back());
    return k;
  }

  fmap::Shape prepare(const Mesh& mesh, const char* which, int k, Context& context) const {
    fmap::Shape s;
    try {
      s = fmap::make_shape(mesh, k, eigen_max_iterations_);
    } catch (const InputError& e) {
      throw InputError(std::string("functional_map: the ") + which + " mesh's basis: " + e.what() +
                       " (num_eigenvectors = " + std::to_string(k) +
                       (num_eigenvectors_ == 0 ? ", from fmap_size / spectral_end" : "") + ")");
    }
    context.log(std::string("functional_map: ") + which + " basis " + std::to_string(k) + " eigenpairs, " +
                std::to_string(mesh.num_vertices()) + " vertices, " + format_number(s.basis->seconds, 3) + " s" +
                (s.basis->from_cache ? " (cached)" : ""));
    context.metric(std::string(which) + "_basis_seconds", s.basis->from_cache ? 0.0 : s.basis->seconds);
    return s;
  }

  // Descriptor columns for the functional map: every num_descriptors-th feature, plus landmark heat maps.
  Eigen::MatrixXd descriptors(const FeatureMatrix& f, const fmap::Shape& s, const std::vector<int>& landmarks,
                              int k) const {
    const Index d = f.cols();
    std::vector<Index> cols;
    if (num_descriptors_ == 0 || num_descriptors_ >= d) {
      for (Index c = 0; c < d; ++c) cols.push_back(c);
    } else {
      for (int i = 0; i < num_descriptors_; ++i)
        cols.push_back(Index(std::llround(double(i) * double(d - 1) / double(std::max(1, num_descriptors_ - 1)))));
    }
    const std::vector<double> times = landmark_times(*s.basis, k);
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

  static std::vector<double> landmark_times(const spectral::Basis& b, int k) {
    // HKS's time range 4 ln 10 / λ_max … 4 ln 10 / λ_min (first non-zero eigenvalue), three samples.
    const double lmax = b.eigenvalues[k - 1];
    double lmin = lmax;
    for (int j = 0; j < k; ++j)
      if (b.eigenvalues[j] > 1e-9 * lmax) {
        lmin = b.eigenvalues[j];
        break;
      }
    const double t0 = 4 * std::log(10.0) / lmax, t1 = 4 * std::log(10.0) / lmin;
    return {t0, std::sqrt(t0 * t1), t1};
  }

  Correspondences do_match(const Mesh& source, const Mesh& target, const Features* fs, const Features* ft,
                           Context& context) override {
    const auto t_total = Clock::now();
    const int threads = threads_ > 0 ? threads_ : std::max(1, context.threads());
    // Eigen's own GEMM threading is off while matching: parallelism comes from the explicit loops (searches)
    // with `threads`; Eigen's OpenMP team on top of those oversubscribes the cores (6x slower measured on the
    // bull pair with other work on the machine).
    struct EigenThreads {
      int saved = Eigen::nbThreads();
      EigenThreads() { Eigen::setNbThreads(1); }
      ~EigenThreads() { Eigen::setNbThreads(saved); }
    } eigen_threads;
    fmap::Search search = search_;
    search.threads = threads;
    search.seed = static_cast<unsigned>(context.seed());

    const Compact cs = compacted(source), ct = compacted(target);
    const Index dropped =
        (source.num_vertices() - Index(cs.original.size())) + (target.num_vertices() - Index(ct.original.size()));
    if (cs.original.empty() || ct.original.empty())
      throw InputError(std::string("functional_map: the ") + (cs.original.empty() ? "source" : "target") +
                       " mesh has no triangle of non-zero area");
    if (dropped)
      context.log("functional_map: " + std::to_string(dropped) +
                  " vertices in no non-degenerate triangle are left out of the matching");
    context.metric("unmatched_isolated_vertices", double(dropped));

    // Landmarks (original ids → compact ids).
    std::vector<int> lm_s, lm_t;
    if (!landmarks_path_.empty()) {
      const Correspondences lm = read_correspondences_csv(landmarks_path_);
      for (Index i = 0; i < lm.size(); ++i) {
        const int a = lm.source[i], b = lm.target[i];
        auto bad = [&](const char* side, int id, Index n) {
          return InputError("functional_map: landmark " + std::to_string(i + 1) + " in " + landmarks_path_.string() +
                            ": " + side + " vertex " + std::to_string(id) + " is not a vertex of a surface triangle " +
                            "(the mesh has " + std::to_string(n) + " vertices)");
        };
        if (a < 0 || a >= source.num_vertices() || cs.compact[std::size_t(a)] < 0)
          throw bad("source", a, source.num_vertices());
        if (b < 0 || b >= target.num_vertices() || ct.compact[std::size_t(b)] < 0)
          throw bad("target", b, target.num_vertices());
        lm_s.push_back(cs.compact[std::size_t(a)]);
        lm_t.push_back(ct.compact[std::size_t(b)]);
      }
    }
    auto pin = [&](fmap::Map& p12, fmap::Map& p21) {
      for (std::size_t i = 0; i < lm_s.size(); ++i) {
        p12[std::size_t(lm_s[i])] = lm_t[i];
        p21[std::size_t(lm_t[i])] = lm_s[i];
      }
    };

    const int k = basis_size();
    auto t0 = Clock::now();
    const fmap::Shape s1 = prepare(cs.mesh, "source", k, context);
    const fmap::Shape s2 = prepare(ct.mesh, "target", k, context);
    context.metric("basis_seconds", since(t0));

    const FeatureMatrix f1 = compact_rows(fs->values, cs.original), f2 = compact_rows(ft->values, ct.original);
    t0 = Clock::now();
    fmap::Map p12, p21;
    if (!fm_init_) {
      p12 = fmap::most_similar(f1, f2, cosine_, threads);
      p21 = fmap::most_similar(f2, f1, cosine_, threads);
    } else {
      const int kf = std::min(fmap_size_, k);
      const Eigen::MatrixXd d1 = descriptors(f1, s1, lm_s, k), d2 = descriptors(f2, s2, lm_t, k);
      fmap::SolveReport r12, r21;
      const Eigen::MatrixXd c12 = fmap::descriptor_functional_map(s1, s2, d1, d2, kf, energy_, &r12);
      const Eigen::MatrixXd c21 = fmap::descriptor_functional_map(s2, s1, d2, d1, kf, energy_, &r21);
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
    context.metric("initialization_seconds", since(t0));

    t0 = Clock::now();
    fmap::RefinementReport refinement;
    if (refinement_ != "none") {
      const std::vector<int> sizes = fmap::spectral_sizes(start_, end_, step_);
      if (refinement_ == "zoomout") {
        // ZoomOut refines each direction on its own; the landmarks are pinned after every size.
        for (int size : sizes) {
          fmap::zoomout(s1, s2, p12, p21, {size}, inner_, search, &refinement);
          pin(p12, p21);
        }
      } else {
        fmap::smooth_discrete(s1, s2, p12, p21, sizes, inner_, sd_, search, &refinement);
        pin(p12, p21);
      }
    }
    context.metric("refinement_seconds", since(t0));
    context.metric("refinement_iterations", refinement.iterations);
    context.metric("refinement_functional_map_seconds", refinement.functional_map_seconds);
    context.metric("refinement_embedding_seconds", refinement.embedding_seconds);
    context.metric("refinement_search_seconds", refinement.search_seconds);

    // Back to original ids; isolated source vertices get no correspondence.
    std::vector<int> forward(std::size_t(source.num_vertices())), backward(std::size_t(target.num_vertices()));
    for (std::size_t i = 0; i < forward.size(); ++i)
      forward[i] = cs.compact[i] >= 0 ? ct.original[std::size_t(p12[std::size_t(cs.compact[i])])] : -1;
    for (std::size_t j = 0; j < backward.size(); ++j)
      backward[j] = ct.compact[j] >= 0 ? cs.original[std::size_t(p21[std::size_t(ct.compact[j])])] : -1;

    t0 = Clock::now();
    Correspondences result;
    if (!check_) {
      std::vector<int> src, dst;
      for (std::size_t i = 0; i < forward.size(); ++i)
        if (forward[i] >= 0) src.push_back(int(i)), dst.push_back(forward[i]);
      result.source = Eigen::Map<Eigen::VectorXi>(src.data(), Index(src.size()));
      result.target = Eigen::Map<Eigen::VectorXi>(dst.data(), Index(dst.size()));
      result.confidence = Eigen::VectorXf::Ones(Index(src.size()));
    } else {
      const double unit = unit_ == "sqrt_area"       ? std::sqrt(surface_area(source))
                          : unit_ == "bbox_diagonal" ? bounding_box_diagonal(source.vertices)
                                                     : mean_edge_length(source);
      const double delta = threshold_ * unit;
      // Isolated vertices map to themselves so the check sees a loop of 0 there; they are removed below.
      std::vector<int> fwd = forward, bwd = backward;
      for (auto& v : fwd) v = std::max(v, 0);
      for (std::size_t j = 0; j < bwd.size(); ++j)
        if (bwd[j] < 0) bwd[j] = 0;
      const ClosedLoopResult loop = closed_loop_check(
          source, target, fwd, bwd,
          {.threshold = delta, .distance = geodesic_ ? LoopDistance::geodesic : LoopDistance::euclidean});
      std::vector<int> src, dst;
      std::vector<float> conf;
      for (Index i = 0; i < loop.correspondences.size(); ++i) {
        const int x = loop.correspondences.source[i];
        if (forward[std::size_t(x)] < 0) continue;
        src.push_back(x);
        dst.push_back(loop.correspondences.target[i]);
        conf.push_back(loop.correspondences.confidence[i]);
      }
      result.source = Eigen::Map<Eigen::VectorXi>(src.data(), Index(src.size()));
      result.target = Eigen::Map<Eigen::VectorXi>(dst.data(), Index(dst.size()));
      result.confidence = Eigen::Map<Eigen::VectorXf>(conf.data(), Index(conf.size()));
      context.metric("closed_loop_delta", delta);
      context.metric("max_loop_distance", loop.max_loop_distance);
      if (result.size() == 0)
        throw InputError(
            "functional_map: no correspondence survived the closed-loop check (δ = " + format_number(threshold_, 4) +
            " × " + unit_ + " = " + format_number(delta, 4) + "; the smallest loop distance is " +
            (std::isfinite(loop.min_loop_distance) ? format_number(loop.min_loop_distance, 4)
                                                   : std::string("beyond δ")) +
            "); loosen 'closed_loop_threshold' or set closed_loop_check: false");
    }
    context.metric("closed_loop_seconds", since(t0));
    context.metric("survivors", double(result.size()));
    context.metric("survivor_fraction", double(result.size()) / double(source.num_vertices()));
    context.metric("match_seconds", since(t_total));
    context.log("functional_map: " + std::to_string(result.size()) + " of " + std::to_string(source.num_vertices()) +
                " source vertices matched (" + refinement_ + ", " + format_number(since(t_total), 3) + " s)");
    return result;
  }

  int num_eigenvectors_ = 0, eigen_max_iterations_ = 1000, fmap_size_ = 35, num_descriptors_ = 20;
  int start_ = 10, end_ = 60, step_ = 5, inner_ = 5, threads_ = 0;
  bool fm_init_ = false, cosine_ = true, check_ = true, geodesic_ = true;
  std::string refinement_ = "smooth_discrete", unit_ = "sqrt_area";
  std::filesystem::path landmarks_path_;
  fmap::DescriptorEnergy energy_;
  fmap::SmoothDiscrete sd_;
  fmap::Search search_;
  double threshold_ = 0.05;
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("functional_map", "0.1.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::FunctionalMap>("functional_map",
                                       "functional maps with ZoomOut / smooth discrete refinement, both directions, "
                                       "closed-loop check and confidence");
})
