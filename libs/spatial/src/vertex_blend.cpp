#include "twosq/spatial/vertex_blend.hpp"

#include <algorithm>

#include "twosq/error.hpp"
#include "twosq/spatial/nearest.hpp"

namespace twosq {

VertexBlend::VertexBlend(const Points& sites, const Points& points, int neighbours, int threads)
    : num_sites_(sites.rows()) {
  if (sites.rows() == 0) throw InputError("vertex blend: no sites to blend from");
  const NearestPoints nearest = nearest_points(sites, points, neighbours, threads);
  k_ = nearest.k;
  ids_ = nearest.ids;
  const double eps = 1e-12 * (1.0 + sites.squaredNorm() / double(sites.rows()));
  const std::size_t k = std::size_t(k_);
  weights_.resize(ids_.size());
  for (std::size_t i = 0; i < std::size_t(points.rows()); ++i) {
    double sum = 0;
    for (std::size_t j = 0; j < k; ++j) sum += weights_[i * k + j] = 1.0 / (nearest.squared_distances[i * k + j] + eps);
    for (std::size_t j = 0; j < k; ++j) weights_[i * k + j] /= sum;
  }
}

Points VertexBlend::apply(const Points& site_displacements) const {
  if (site_displacements.rows() != num_sites_)
    throw Error("vertex blend: " + std::to_string(site_displacements.rows()) + " displacements for " +
                std::to_string(num_sites_) + " sites");
  const Index n = Index(ids_.size() / std::size_t(k_));
  Points out = Points::Zero(n, 3);
  for (Index i = 0; i < n; ++i)
    for (int j = 0; j < k_; ++j) {
      const std::size_t slot = std::size_t(i) * std::size_t(k_) + std::size_t(j);
      out.row(i) += weights_[slot] * site_displacements.row(ids_[slot]);
    }
  return out;
}

}  // namespace twosq
