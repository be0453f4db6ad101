// `nearest_neighbour` matcher: nearest neighbours in feature space (FLANN), in both directions, filtered
// by the paper's closed-loop check (twosq/closed_loop.hpp: D(x) = d(x, M_ts(M_st(x))) on the source mesh,
// survivors D < δ, and D = 0 with `mutual`, confidence C = (δ − D) / max D clamped to [0,1]).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <flann/flann.hpp>
#include <sstream>

#include "twosq/closed_loop.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/plugin.hpp"

namespace twosq::plugins {

namespace {

using FlannIndex = flann::Index<flann::L2<float>>;

// Nearest row of `database` for every row of `queries` (both row-major N×D float).
std::vector<int> nearest(const FeatureMatrix& database, const FeatureMatrix& queries,
                         const flann::IndexParams& index_params, int checks, int threads) {
  flann::Matrix<float> data(const_cast<float*>(database.data()), std::size_t(database.rows()),
                            std::size_t(database.cols()));
  FlannIndex index(data, index_params);
  index.buildIndex();
  flann::Matrix<float> q(const_cast<float*>(queries.data()), std::size_t(queries.rows()), std::size_t(queries.cols()));
  std::vector<int> ids(std::size_t(queries.rows()));
  std::vector<float> d2(std::size_t(queries.rows()));
  flann::Matrix<int> ids_m(ids.data(), ids.size(), 1);
  flann::Matrix<float> d2_m(d2.data(), d2.size(), 1);
  flann::SearchParams search(checks);
  search.cores = threads;  // FLANN: 0 would mean omp num_threads(0), not "all"
  index.knnSearch(q, ids_m, d2_m, 1, search);
  return ids;
}

}  // namespace

class NearestNeighbour final : public Matcher {
 public:
  ParamSpecs parameters() const override {
    ParamSpecs s;
    s.choice("metric", "cosine", {"cosine", "l2"}, "feature distance; cosine = L2 on L2-normalised rows");
    s.choice("index", "auto", {"auto", "linear", "kdtree", "hierarchical"},
             "FLANN index: linear (exact), kdtree (approximate, for low dimensions), hierarchical (approximate, for "
             "high dimensions); auto: kdtree up to 64 dimensions, hierarchical above (on the bull's 33-D FPFH "
             "kdtree finds the same matches as linear, 12x faster)");
    s.integer("trees", 4, "randomised k-d trees (index: kdtree)").at_least(1).at_most(64);
    s.integer("branching", 32, "branching factor (index: hierarchical)").at_least(2).at_most(1024);
    s.integer("checks", 256, "leaves checked per query by approximate indices").at_least(1);
    s.boolean("mutual", false, "keep only mutual nearest neighbours (loop distance exactly 0)");
    s.real("closed_loop_threshold", 0.05,
           "δ: a match survives if mapping it to the target and back lands within δ of where it started")
        .at_least(0);
    s.choice("closed_loop_unit", "bbox_diagonal", {"bbox_diagonal", "sqrt_area", "mean_edge_length"},
             "unit of closed_loop_threshold, measured on the source mesh");
    s.choice("closed_loop_distance", "euclidean", {"euclidean", "geodesic"},
             "loop distance: straight line, or shortest path along mesh edges (≈ geodesic; ∞ across components)");
    s.real("max_scale_ratio", 2.0, "reject a pair whose bounding-box diagonals differ by more than this factor")
        .at_least(1);
    s.integer("threads", 0, "search threads (0: the run's thread count)").at_least(0);
    return s;
  }

 private:
  void do_configure(const Params& p) override {
    cosine_ = p.get_string("metric") == "cosine";
    index_ = p.get_string("index");
    trees_ = int(p.get_int("trees"));
    branching_ = int(p.get_int("branching"));
    checks_ = int(p.get_int("checks"));
    mutual_ = p.get_bool("mutual");
    threshold_ = p.get_real("closed_loop_threshold");
    unit_ = p.get_string("closed_loop_unit");
    edges_ = p.get_string("closed_loop_distance") == "geodesic";
    max_scale_ratio_ = p.get_real("max_scale_ratio");
    threads_ = int(p.get_int("threads"));
  }

  FeatureMatrix prepared(const Features& f, Context& context) const {
    FeatureMatrix values = f.values;
    if (!cosine_) return values;
    Index zero = 0;
    for (Index i = 0; i < values.rows(); ++i) {
      const float n = values.row(i).norm();
      if (n > 0)
        values.row(i) /= n;
      else
        ++zero;
    }
    if (zero) context.log("nearest_neighbour: " + std::to_string(zero) + " all-zero feature rows (cosine undefined)");
    return values;
  }

  Correspondences do_match(const Mesh& source, const Mesh& target, const Features* fs, const Features* ft,
                           Context& context) override {
    const double ds = bounding_box_diagonal(source.vertices), dt = bounding_box_diagonal(target.vertices);
    const double ratio = std::max(ds, dt) / std::min(ds, dt);
    if (!(ratio <= max_scale_ratio_))
      throw InputError("nearest_neighbour: source and target differ in scale (bounding-box diagonals " +
                       format_number(ds, 4) + " and " + format_number(dt, 4) + ", ratio " + format_number(ratio, 3) +
                       " > max_scale_ratio " + format_number(max_scale_ratio_, 3) +
                       "); normalise both meshes (mesh_file: normalise_scale) or raise "
                       "max_scale_ratio");
    const int threads = threads_ > 0 ? threads_ : std::max(1, context.threads());
    const FeatureMatrix a = prepared(*fs, context), b = prepared(*ft, context);
    std::unique_ptr<flann::IndexParams> params;
    const std::string index = index_ != "auto" ? index_ : a.cols() <= 64 ? "kdtree" : "hierarchical";
    if (index == "linear")
      params = std::make_unique<flann::LinearIndexParams>();
    else if (index == "kdtree")
      params = std::make_unique<flann::KDTreeIndexParams>(trees_);
    else
      params =
          std::make_unique<flann::HierarchicalClusteringIndexParams>(branching_, flann::FLANN_CENTERS_RANDOM, 4, 100);
    // FLANN's randomised indices draw from rand(): seed it for reproducible approximate matches.
    std::srand(static_cast<unsigned>(context.seed()));
    const auto t0 = std::chrono::steady_clock::now();
    const std::vector<int> forward = nearest(b, a, *params, checks_, threads);   // source → target
    const std::vector<int> backward = nearest(a, b, *params, checks_, threads);  // target → source
    context.metric("search_seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());

    const double unit = unit_ == "bbox_diagonal" ? ds
                        : unit_ == "sqrt_area"   ? std::sqrt(surface_area(source))
                                                 : mean_edge_length(source);
    const double delta = threshold_ * unit;
    const ClosedLoopResult loop = closed_loop_check(
        source, target, forward, backward,
        {.threshold = delta, .distance = edges_ ? LoopDistance::geodesic : LoopDistance::euclidean, .mutual = mutual_});
    const Index n = source.num_vertices();
    const Index survivors = loop.correspondences.size();
    const double max_loop = loop.max_loop_distance;
    context.metric("survivors", double(survivors));
    context.metric("survivor_fraction", double(survivors) / double(n));
    context.metric("max_loop_distance", max_loop);
    context.metric("closed_loop_delta", delta);
    if (survivors == 0) {
      const double closest = loop.min_loop_distance;
      throw InputError(
          "nearest_neighbour: no correspondence survived the closed-loop check (δ = " + format_number(threshold_, 4) +
          " × " + unit_ + " = " + format_number(delta, 4) + "; the smallest loop distance is " +
          (std::isfinite(closest) ? format_number(closest, 4) : std::string("beyond δ")) +
          (mutual_ ? ", mutual: true" : "") + "); loosen 'closed_loop_threshold'" +
          (mutual_ ? " or set mutual: false" : ""));
    }
    context.log("nearest_neighbour: " + std::to_string(survivors) + " of " + std::to_string(n) +
                " source vertices survive the closed-loop check (δ = " + format_number(delta, 4) + ")");
    return loop.correspondences;
  }

  bool cosine_ = true, mutual_ = false, edges_ = false;
  std::string index_ = "auto", unit_ = "bbox_diagonal";
  int trees_ = 4, branching_ = 32, checks_ = 256, threads_ = 0;
  double threshold_ = 0.05, max_scale_ratio_ = 2.0;
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("nearest_neighbour", "0.1.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::NearestNeighbour>(
      "nearest_neighbour", "nearest neighbours in feature space (FLANN), both directions, closed-loop check");
})
