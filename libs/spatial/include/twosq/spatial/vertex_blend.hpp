// Library twosquared::spatial. Carries a displacement field known at a set of sites (a mesh's vertices) to
// other points — e.g. moves a full-resolution mesh with a deformation solved on a decimated one.
#pragma once
#include <vector>

#include "twosq/types.hpp"

namespace twosq {

/// Each point takes the inverse-distance-weighted displacement of its k nearest sites (exact kd-tree search,
/// FLANN), w = 1 / (d² + ε) with ε tiny at the coordinates' scale, so a point on a site moves with that site.
class VertexBlend {
 public:
  VertexBlend(const Points& sites, const Points& points, int neighbours, int threads = 1);
  /// Σ_j w_ij d_j / Σ_j w_ij for every point (`site_displacements`: one row per site).
  Points apply(const Points& site_displacements) const;

 private:
  int k_ = 0;
  Index num_sites_ = 0;
  std::vector<Index> ids_;
  std::vector<double> weights_;  // normalised per point
};

}  // namespace twosq
