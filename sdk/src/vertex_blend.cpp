#include "twosq/vertex_blend.hpp"

#include <algorithm>
#include <flann/flann.hpp>

#include "twosq/error.hpp"

namespace twosq {

VertexBlend::VertexBlend(const Points& sites, const Points& points, int neighbours, int threads)
    : k_(int(std::min<Index>(std::max(1, neighbours), sites.rows()))), num_sites_(sites.rows()) {
  if (sites.rows() == 0) throw InputError("vertex blend: no sites to blend from");
  Points site_copy = sites, query = points;  // FLANN wants non-const storage
  flann::Matrix<double> data(site_copy.data(), std::size_t(site_copy.rows()), 3);
  flann::Index<flann::L2_Simple<double>> index(data, flann::KDTreeSingleIndexParams(10));
  index.buildIndex();
  flann::Matrix<double> q(query.data(), std::size_t(query.rows()), 3);
  std::vector<std::vector<std::size_t>> ids;
  std::vector<std::vector<double>> d2;  // squared distances
  flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED);
  search.cores = std::max(1, threads);  // FLANN: 0 would be omp num_threads(0), not "all"
  index.knnSearch(q, ids, d2, std::size_t(k_), search);
  const double eps = 1e-12 * (1.0 + sites.squaredNorm() / double(sites.rows()));
  const std::size_t k = std::size_t(k_);
  ids_.resize(std::size_t(points.rows()) * k);
  weights_.resize(ids_.size());
  for (std::size_t i = 0; i < std::size_t(points.rows()); ++i) {
    double sum = 0;
    for (std::size_t j = 0; j < k; ++j) {
      ids_[i * k + j] = Index(ids[i][j]);
      sum += weights_[i * k + j] = 1.0 / (d2[i][j] + eps);
    }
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
