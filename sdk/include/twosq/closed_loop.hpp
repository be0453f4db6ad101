// Library twosquared::spatial. The paper's closed-loop check (TwoSquared §3.2): a source vertex x is mapped
// to t = M_st(x) and back to x' = M_ts(t); its loop distance D(x) = d(x, x') is measured on the source mesh.
// Matches with D < δ survive with confidence C = (δ − D) / max D, clamped to [0, 1].
#pragma once
#include <vector>

#include "twosq/types.hpp"

namespace twosq {

enum class LoopDistance {
  euclidean,  ///< straight line between x and x'
  geodesic,   ///< geodesic, as the shortest path along mesh edges (Dijkstra: an upper bound that converges
              ///< to the geodesic as the mesh is refined; ∞ across components)
};

struct ClosedLoopOptions {
  double threshold = 0;  ///< δ, absolute (in the source mesh's units)
  LoopDistance distance = LoopDistance::euclidean;
  bool mutual = false;  ///< keep only loops of length exactly 0
};

struct ClosedLoopResult {
  Correspondences correspondences;  ///< survivors, source → target, with the paper's confidence
  Eigen::VectorXd loop_distance;    ///< D per source vertex (+∞ where the edge search stopped at δ)
  double max_loop_distance = 0;     ///< max D over the finite loop distances (the paper's max_j D)
  double min_loop_distance = 0;     ///< min D (for messages when nothing survives)
};

/// `forward[x]` is the target vertex of source vertex x, `backward[t]` the source vertex of target vertex t.
/// Throws InputError on sizes that do not match the meshes or ids out of range. An empty survivor set is
/// not an error here (the caller names its own parameters in that message).
ClosedLoopResult closed_loop_check(const Mesh& source, const Mesh& target, const std::vector<int>& forward,
                                   const std::vector<int>& backward, const ClosedLoopOptions& options);

}  // namespace twosq
