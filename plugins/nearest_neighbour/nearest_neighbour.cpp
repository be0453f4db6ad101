// `nearest_neighbour` matcher: nearest neighbours in feature space (twosq/nearest.hpp: exact, or FLANN's
// approximate indices), in both directions, filtered by the paper's closed-loop check (twosq/closed_loop.hpp:
// D(x) = d(x, M_ts(M_st(x))) on the source mesh, survivors D < δ, and D = 0 with `mutual`, confidence
// C = (δ − D) / max D clamped to [0,1]).
#include <chrono>

#include "twosq/error.hpp"
#include "twosq/plugin.hpp"
#include "twosq/spatial/closed_loop.hpp"
#include "twosq/spatial/nearest.hpp"

namespace twosq::plugins {

struct NearestNeighbourOptions {
  FeatureMetric metric = FeatureMetric::cosine;
  NearestSearch search;  // trees 4, branching 32, checks 256
  bool mutual = false;
  ClosedLoopParams closed_loop;
  ScaleGuard scale_guard;
  int threads = 0;
};

class NearestNeighbour final : public WithOptions<Matcher, NearestNeighbourOptions> {
 private:
  using O = NearestNeighbourOptions;
  void declare(OptionSpecs<O>& s) const override {
    s.choice("metric", &O::metric, "feature distance; cosine = L2 on L2-normalised rows");
    declare_search(s, &O::search, "index");
    s.boolean("mutual", &O::mutual, "keep only mutual nearest neighbours (loop distance exactly 0)");
    declare_closed_loop(s, &O::closed_loop);
    declare_scale_guard(s, &O::scale_guard);
    declare_threads(s, &O::threads, "search threads");
  }

  FeatureMatrix prepared(const Features& f, Context& context) const {
    FeatureMatrix values = f.values;
    if (options().metric != FeatureMetric::cosine) return values;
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
    const O& o = options();
    o.scale_guard.check(source, target, "nearest_neighbour");
    const FeatureMatrix a = prepared(*fs, context), b = prepared(*ft, context);
    NearestSearch search = o.search;
    search.threads = resolve_threads(o.threads, context);
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<int> forward, backward;  // source → target, target → source
    if (search.index == SearchIndex::exact) {
      BothWays both = nearest_rows_both_ways(a, b, search.threads);  // one product for both directions
      forward = std::move(both.a_to_b), backward = std::move(both.b_to_a);
    } else {
      forward = nearest_rows(b, a, search);
      backward = nearest_rows(a, b, search);
    }
    context.metric("search_seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());

    const ClosedLoopResult loop =
        closed_loop_check(source, target, forward, backward, o.closed_loop.on(source, o.mutual));
    context.report(loop);
    if (loop.correspondences.size() == 0)
      throw no_survivors_error("nearest_neighbour", o.closed_loop, loop, o.mutual ? " or set mutual: false" : "");
    context.log("nearest_neighbour: " + std::to_string(loop.correspondences.size()) + " of " +
                std::to_string(source.num_vertices()) + " source vertices survive the closed-loop check (δ = " +
                length_text(o.closed_loop.threshold, o.closed_loop.unit) + ", " + to_string(search.index) + " search)");
    return loop.correspondences;
  }
};

}  // namespace twosq::plugins

TWOSQ_PLUGIN("nearest_neighbour", "1.2.0", [](twosq::Registrar& r) {
  r.add<twosq::plugins::NearestNeighbour>("nearest_neighbour",
                                          "nearest neighbours in feature space, both directions, closed-loop check");
})
