// Library twosquared::spatial. The paper's closed-loop check (TwoSquared §3.2): a source vertex x is mapped
// to t = M_st(x) and back to x' = M_ts(t); its loop distance D(x) = d(x, x') is measured on the source mesh.
// Matches with D < δ survive with confidence C = (δ − D) / max D, clamped to [0, 1].
#pragma once
#include <string_view>
#include <vector>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/options.hpp"
#include "twosq/types.hpp"

namespace twosq {

TWOSQ_ENUM(LoopDistance,
           euclidean,  ///< straight line between x and x'
           geodesic    ///< geodesic, as the shortest path along mesh edges (Dijkstra: an upper bound that
                       ///< converges to the geodesic as the mesh is refined; ∞ across components)
);

/// The check with an absolute threshold.
struct ClosedLoopOptions {
  double threshold = 0;  ///< δ, absolute (in the source mesh's units)
  LoopDistance distance = LoopDistance::euclidean;
  bool mutual = false;  ///< keep only loops of length exactly 0
};

/// The check as every matcher's parameters give it (keys closed_loop_threshold, closed_loop_unit,
/// closed_loop_distance; declare_closed_loop): δ relative to the source mesh.
struct ClosedLoopParams {
  double threshold = 0.05;
  LengthUnit unit = LengthUnit::sqrt_area;
  LoopDistance distance = LoopDistance::geodesic;
  /// The options on this source mesh: δ = threshold × one `unit` of it.
  ClosedLoopOptions on(const Mesh& source, bool mutual = false) const;
};

template <class O>
void declare_closed_loop(OptionSpecs<O>& specs, ClosedLoopParams O::*member) {
  OptionSpecs<ClosedLoopParams> s = specs.group(member);
  s.real("closed_loop_threshold", &ClosedLoopParams::threshold,
         "δ, in closed_loop_unit: a match survives if mapping it to the target and back lands within δ of where "
         "it started")
      .greater_than(0);
  s.choice("closed_loop_unit", &ClosedLoopParams::unit, "unit of closed_loop_threshold, measured on the source mesh");
  s.choice("closed_loop_distance", &ClosedLoopParams::distance,
           "loop distance: along mesh edges (geodesic; ∞ across components) or a straight line (euclidean)");
}

struct ClosedLoopResult {
  Correspondences correspondences;  ///< survivors, source → target, with the paper's confidence
  Eigen::VectorXd loop_distance;    ///< D per source vertex (+∞ where unmatched or the edge search stopped at δ)
  double delta = 0;                 ///< δ used
  double max_loop_distance = 0;     ///< max D over the finite loop distances (the paper's max_j D)
  double min_loop_distance = 0;     ///< min D (for messages when nothing survives)

  /// Metrics: survivors, survivor_fraction (of the source vertices), closed_loop_delta, max_loop_distance.
  template <class F>
  void visit(F&& f) const {
    const double n = double(loop_distance.size());
    f("survivors", double(correspondences.size()));
    f("survivor_fraction", n > 0 ? double(correspondences.size()) / n : 0.0);
    f("closed_loop_delta", delta);
    f("max_loop_distance", max_loop_distance);
  }
};

/// `forward[x]` is the target vertex of source vertex x, `backward[t]` the source vertex of target vertex t;
/// −1 means "no match" (the vertex then has no loop and does not survive). Throws InputError on sizes that do
/// not match the meshes or ids out of range. An empty survivor set is not an error here (see
/// no_survivors_error).
ClosedLoopResult closed_loop_check(const Mesh& source, const Mesh& target, const std::vector<int>& forward,
                                   const std::vector<int>& backward, const ClosedLoopOptions& options);

/// The error of a matcher (`who`) none of whose matches survived, naming the parameters to change; `hint` is
/// appended to "loosen 'closed_loop_threshold'" (e.g. " or set mutual: false").
InputError no_survivors_error(std::string_view who, const ClosedLoopParams& params, const ClosedLoopResult& result,
                              std::string_view hint = {});

}  // namespace twosq
