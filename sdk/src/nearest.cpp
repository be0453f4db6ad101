#include "twosq/nearest.hpp"

#include <dlfcn.h>
#include <omp.h>

#include <algorithm>
#include <flann/flann.hpp>
#include <limits>
#include <memory>
#include <string>

#include "twosq/error.hpp"

extern "C" {
#include <cblas.h>  // Debian's header declares the functions without extern "C"
}

namespace twosq {

namespace {

/// Whether cblas_sgemm is OpenBLAS's (libblas.so.3 is the alternative libopenblas0 installs: kernels chosen for the
/// CPU at run time, AVX-512 where there is one), and not the reference BLAS, which is slower than Eigen's own GEMM.
/// Looked up in the library that holds cblas_sgemm and its dependencies, so that it also holds where this library
/// was loaded into a local scope (a plugin dlopen'ed with RTLD_LOCAL), out of RTLD_DEFAULT's reach.
bool blas_is_openblas() {
  static const bool openblas = [] {
    Dl_info info{};
    if (!dladdr(reinterpret_cast<void*>(&cblas_sgemm), &info) || !info.dli_fname) return false;
    void* library = dlopen(info.dli_fname, RTLD_LAZY | RTLD_NOLOAD);
    if (!library) return false;
    const bool found = dlsym(library, "openblas_get_config") != nullptr;
    dlclose(library);
    return found;
  }();
  return openblas;
}

/// g = queries[begin, begin + rows) · dataᵀ (rows × data.rows(), row-major).
void block_products(const FeatureMatrix& data, const FeatureMatrix& queries, Index begin, Index rows,
                    FeatureMatrix& g) {
  g.resize(rows, data.rows());
  if (blas_is_openblas() && data.cols() > 0) {
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(rows), int(data.rows()), int(data.cols()), 1.0f,
                queries.data() + begin * queries.cols(), int(queries.cols()), data.data(), int(data.cols()), 0.0f,
                g.data(), int(data.rows()));
  } else {
    g.noalias() = queries.middleRows(begin, rows) * data.transpose();
  }
}

std::vector<int> exact_rows(const FeatureMatrix& data, const FeatureMatrix& queries, int threads) {
  std::vector<int> out(std::size_t(queries.rows()));
  const Eigen::VectorXf norms = data.rowwise().squaredNorm();
  constexpr Index block = 256;
  const Index blocks = (queries.rows() + block - 1) / block;
  // OpenBLAS (OpenMP build) runs one thread per call inside an active parallel region, and otherwise as many as
  // omp_get_max_threads(): pin that to `threads` for the one-thread case, so the search never uses more cores than
  // it was given.
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (Index b = 0; b < blocks; ++b) {
    const Index begin = b * block, rows = std::min(block, queries.rows() - begin);
    FeatureMatrix g;
    block_products(data, queries, begin, rows, g);
    for (Index r = 0; r < rows; ++r) {
      Index best = 0;
      float best_d = std::numeric_limits<float>::infinity();
      for (Index j = 0; j < data.rows(); ++j) {
        const float dj = norms[j] - 2 * g(r, j);  // ‖q‖² is the same for every j
        if (dj < best_d) best_d = dj, best = j;
      }
      out[std::size_t(begin + r)] = int(best);
    }
  }
  omp_set_num_threads(saved);
  return out;
}

}  // namespace

std::vector<int> nearest_rows(const FeatureMatrix& data, const FeatureMatrix& queries, const NearestSearch& search) {
  if (data.rows() == 0) throw InputError("nearest-row search: no data rows");
  if (data.cols() != queries.cols())
    throw InputError("nearest-row search: data rows have " + std::to_string(data.cols()) + " columns, queries " +
                     std::to_string(queries.cols()));
  const int threads = std::max(1, search.threads);
  if (search.index == SearchIndex::exact) return exact_rows(data, queries, threads);
  std::unique_ptr<flann::IndexParams> params;
  if (search.index == SearchIndex::kdtree)
    params = std::make_unique<flann::KDTreeIndexParams>(search.trees);
  else
    params = std::make_unique<flann::HierarchicalClusteringIndexParams>(search.branching, flann::FLANN_CENTERS_RANDOM,
                                                                        4, 100);
  flann::Matrix<float> d(const_cast<float*>(data.data()), std::size_t(data.rows()), std::size_t(data.cols()));
  flann::Index<flann::L2<float>> index(d, *params);
  index.buildIndex();
  std::vector<int> out(std::size_t(queries.rows()));
  std::vector<float> d2(out.size());
  flann::Matrix<float> q(const_cast<float*>(queries.data()), std::size_t(queries.rows()), std::size_t(queries.cols()));
  flann::Matrix<int> ids_m(out.data(), out.size(), 1);
  flann::Matrix<float> d2_m(d2.data(), d2.size(), 1);
  flann::SearchParams sp(search.checks);
  sp.cores = threads;  // FLANN: 0 would mean omp num_threads(0), not "all"
  index.knnSearch(q, ids_m, d2_m, 1, sp);
  return out;
}

NearestPoints nearest_points(const Points& sites, const Points& points, int k, int threads) {
  if (sites.rows() == 0) throw InputError("nearest-point search: no sites");
  return PointIndex(sites).nearest(points, k, threads);
}

struct PointIndex::Impl {
  Points sites;
  std::unique_ptr<flann::Index<flann::L2_Simple<double>>> index;
};

PointIndex::PointIndex(const Points& sites) : impl_(std::make_unique<Impl>()) {
  if (sites.rows() == 0) throw InputError("point index: no sites");
  impl_->sites = sites;
  flann::Matrix<double> data(impl_->sites.data(), std::size_t(sites.rows()), 3);
  impl_->index = std::make_unique<flann::Index<flann::L2_Simple<double>>>(data, flann::KDTreeSingleIndexParams(10));
  impl_->index->buildIndex();
}

PointIndex::~PointIndex() = default;

PointIndex::Balls PointIndex::within(const Points& points, double radius, int max_k, int threads) const {
  Balls out;
  out.offsets.assign(std::size_t(points.rows()) + 1, 0);
  if (points.rows() == 0) return out;
  Points query = points;  // FLANN wants non-const storage
  flann::Matrix<double> q(query.data(), std::size_t(query.rows()), 3);
  std::vector<std::vector<std::size_t>> ids;
  std::vector<std::vector<double>> d2;
  flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED);
  search.cores = std::max(1, threads);
  search.max_neighbors = std::max(1, max_k);
  search.sorted = true;
  impl_->index->radiusSearch(q, ids, d2, float(radius * radius), search);
  for (std::size_t i = 0; i < ids.size(); ++i) out.offsets[i + 1] = out.offsets[i] + Index(ids[i].size());
  out.ids.reserve(std::size_t(out.offsets.back()));
  for (const auto& row : ids)
    for (std::size_t id : row) out.ids.push_back(int(id));
  return out;
}

Index PointIndex::size() const { return impl_->sites.rows(); }

NearestPoints PointIndex::nearest(const Points& points, int k, int threads) const {
  NearestPoints out;
  out.k = int(std::min<Index>(std::max(1, k), size()));
  out.ids.resize(std::size_t(points.rows()) * std::size_t(out.k));
  out.squared_distances.resize(out.ids.size());
  if (points.rows() == 0) return out;
  Points query = points;  // FLANN wants non-const storage
  flann::Matrix<double> q(query.data(), std::size_t(query.rows()), 3);
  std::vector<std::vector<std::size_t>> ids;
  std::vector<std::vector<double>> d2;
  flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED);
  search.cores = std::max(1, threads);
  impl_->index->knnSearch(q, ids, d2, std::size_t(out.k), search);
  const std::size_t kk = std::size_t(out.k);
  for (std::size_t i = 0; i < std::size_t(points.rows()); ++i)
    for (std::size_t j = 0; j < kk; ++j) {
      out.ids[i * kk + j] = Index(ids[i][j]);
      out.squared_distances[i * kk + j] = d2[i][j];
    }
  return out;
}

}  // namespace twosq
