#include "twosq/spatial/nearest.hpp"

#include <omp.h>

#include <algorithm>
#include <flann/flann.hpp>
#include <limits>
#include <memory>
#include <string>

#include "twosq/error.hpp"
#include "twosq/spatial/dense.hpp"

extern "C" {
#include <cblas.h>  // Debian's header declares the functions without extern "C"
}

namespace twosq {

namespace {

/// g = a[begin, begin + rows) · b[col0, col0 + cols)ᵀ (rows × cols, row-major).
void block_products(const FeatureMatrix& a, const FeatureMatrix& b, Index begin, Index rows, Index col0, Index cols,
                    FeatureMatrix& g) {
  g.resize(rows, cols);
  if (a.cols() == 0) {
    g.setZero();
  } else if (blas_is_openblas()) {
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, int(rows), int(cols), int(a.cols()), 1.0f,
                a.data() + begin * a.cols(), int(a.cols()), b.data() + col0 * b.cols(), int(b.cols()), 0.0f, g.data(),
                int(cols));
  } else {
    g.noalias() = a.middleRows(begin, rows) * b.middleRows(col0, cols).transpose();
  }
}

/// One tile of the scan: the rows of g (a's rows row0 …, b's columns col0 …, `cols` wide). For every row r, the
/// nearest column by bn[j] − 2 (g(r, j) + s1(r, j)) folded into (row_value[r], row_index[r]); when `columns`, for
/// every column the nearest row by an[r] − 2 (g(r, j) + s2(r, j)) folded into (col_value[j], col_index[j]). The
/// side terms s(r, j) = Σ_e p(r, e) q(e, j) are the products of the side coordinates. Strict comparisons in index
/// order keep the first of equal values: the lanes of the row argmin each keep their first, and the lanes are
/// reduced by value, then index.
struct Tile {
  const float* g;
  Index rows, cols, row0, col0;
  const float* bn;  // b's squared norms (with the a→b side coordinates), from col0
  const float* an;  // a's squared norms (with the b→a side coordinates), from row0
  float* row_value;
  int* row_index;
  float* col_value;  // from col0
  int* col_index;
};

/// One row's side coordinates p (E of them) against the data side's q (E rows of stride ld, from the tile's first
/// column). E = 1 with p = {1} also serves a side term computed beforehand (q = that row of terms).
template <int E>
struct Side {
  const float* p = nullptr;
  const float* q = nullptr;
  Index ld = 0;
  __attribute__((always_inline)) float at(Index c) const {
    float sum = 0;
    if constexpr (E > 0) {
      sum = p[0] * q[c];
      for (int e = 1; e < E; ++e) sum += p[e] * q[e * ld + c];
    }
    return sum;
  }
};

template <bool kColumns, int E1, int E2>
__attribute__((always_inline)) inline void scan_row(const Tile& t, Index r, const Side<E1>& s1, const Side<E2>& s2) {
  constexpr int W = 16;
  alignas(64) float lane_value[W];
  alignas(64) int lane_index[W];
  for (int l = 0; l < W; ++l) lane_value[l] = std::numeric_limits<float>::infinity(), lane_index[l] = 0;
  const float* g = t.g + r * t.cols;
  const float ar = kColumns ? t.an[r] : 0.0f;
  const int row = int(t.row0 + r);
  Index j = 0;
  for (; j + W <= t.cols; j += W) {
#pragma omp simd aligned(lane_value, lane_index : 64)
    for (int l = 0; l < W; ++l) {
      const Index c = j + l;
      const float d = t.bn[c] - 2 * (g[c] + s1.at(c));
      const bool better = d < lane_value[l];
      lane_value[l] = better ? d : lane_value[l];
      lane_index[l] = better ? int(c) : lane_index[l];
      if constexpr (kColumns) {
        const float e = ar - 2 * (g[c] + s2.at(c));
        const bool closer = e < t.col_value[c];
        t.col_value[c] = closer ? e : t.col_value[c];
        t.col_index[c] = closer ? row : t.col_index[c];
      }
    }
  }
  float best = lane_value[0];
  int best_index = lane_index[0];
  for (int l = 1; l < W; ++l)
    if (lane_value[l] < best || (lane_value[l] == best && lane_index[l] < best_index))
      best = lane_value[l], best_index = lane_index[l];
  for (; j < t.cols; ++j) {
    const float d = t.bn[j] - 2 * (g[j] + s1.at(j));
    if (d < best) best = d, best_index = int(j);
    if constexpr (kColumns) {
      const float e = ar - 2 * (g[j] + s2.at(j));
      if (e < t.col_value[j]) t.col_value[j] = e, t.col_index[j] = row;
    }
  }
  if (best < t.row_value[r]) t.row_value[r] = best, t.row_index[r] = int(t.col0 + best_index);
}

struct SideScan {
  const FeatureMatrix* rows = nullptr;  // the query side's coordinates (one row per row of a)
  FeatureMatrix data_t;                 // the data side's, transposed (e × columns)
  int width() const { return rows ? int(rows->cols()) : 0; }
};

/// The side term of one direction at row r of a tile: fused into the scan (E = 0 or 3 coordinates: none, or 3-D
/// points) or, for other widths, summed beforehand into `scratch` in the same order (E = 1 with p = {1}).
template <int E>
__attribute__((always_inline)) inline Side<E> side_of(const SideScan& s, const Tile& t, Index r, float* scratch) {
  static const float one = 1.0f;
  Side<E> out;
  if constexpr (E == 0) return out;
  const float* p = s.rows->data() + (t.row0 + r) * s.rows->cols();
  if (E == s.width()) {
    out.p = p, out.q = s.data_t.data() + t.col0, out.ld = s.data_t.cols();
    return out;
  }
  for (Index j = 0; j < t.cols; ++j) scratch[j] = 0;
  for (Index e = 0; e < s.data_t.rows(); ++e) {
    const float pe = p[e];
    const float* q = s.data_t.data() + e * s.data_t.cols() + t.col0;
#pragma omp simd
    for (Index j = 0; j < t.cols; ++j) scratch[j] += pe * q[j];
  }
  out.p = &one, out.q = scratch, out.ld = 0;
  return out;
}

template <bool kColumns, int E1, int E2>
__attribute__((always_inline)) inline void scan_rows(const Tile& t, const SideScan& s1, const SideScan& s2,
                                                     float* scratch1, float* scratch2) {
  for (Index r = 0; r < t.rows; ++r)
    scan_row<kColumns, E1, E2>(t, r, side_of<E1>(s1, t, r, scratch1), side_of<E2>(s2, t, r, scratch2));
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define TWOSQ_SCAN_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
#else
#define TWOSQ_SCAN_CLONES
#endif

/// The scan of one tile, compiled for AVX-512, AVX2 and SSE2 (picked by the CPU at load time).
TWOSQ_SCAN_CLONES void scan_tile(const Tile& t, bool columns, const SideScan& s1, const SideScan& s2, float* scratch1,
                                 float* scratch2) {
  // 0: no side coordinates; 3: fused; otherwise summed beforehand (1).
  auto kind = [](const SideScan& s) { return s.width() == 0 ? 0 : s.width() == 3 ? 3 : 1; };
  const int k1 = kind(s1), k2 = columns ? kind(s2) : 0;
#define TWOSQ_SCAN(C, A, B) \
  if (columns == C && k1 == A && k2 == B) return scan_rows<C, A, B>(t, s1, s2, scratch1, scratch2)
  TWOSQ_SCAN(false, 0, 0);
  TWOSQ_SCAN(false, 3, 0);
  TWOSQ_SCAN(false, 1, 0);
  TWOSQ_SCAN(true, 0, 0);
  TWOSQ_SCAN(true, 3, 3);
  TWOSQ_SCAN(true, 3, 0);
  TWOSQ_SCAN(true, 0, 3);
  TWOSQ_SCAN(true, 1, 1);
  TWOSQ_SCAN(true, 1, 0);
  TWOSQ_SCAN(true, 0, 1);
  TWOSQ_SCAN(true, 1, 3);
  TWOSQ_SCAN(true, 3, 1);
#undef TWOSQ_SCAN
}

/// The exact search: a's rows against b's (a_to_b), and when `columns` also b's rows against a's (b_to_a), from
/// the same blocks of a·bᵀ. to_b: the side coordinates of the a→b direction, to_a those of b→a.
BothWays exact_scan(const FeatureMatrix& a, const FeatureMatrix& b, int threads, bool columns,
                    const SideCoordinates& to_b, const SideCoordinates& to_a) {
  SideScan s1, s2;  // s1: a→b (u on a's rows, v on b's), s2: b→a (x on a's rows, y on b's)
  if (to_b.a) s1.rows = to_b.a, s1.data_t = to_b.b->transpose();
  if (to_a.a) s2.rows = to_a.a, s2.data_t = to_a.b->transpose();
  // The a→b distance is ‖a_i‖² + ‖u_i‖² + ‖b_j‖² + ‖v_j‖² − 2 (a_i·b_j + u_i·v_j); ‖a_i‖² + ‖u_i‖² is the same for
  // every j, so only b's norms (with v) enter, and likewise only a's (with x) for b→a.
  SideScan none;
  Eigen::VectorXf bn = b.rowwise().squaredNorm(), an;
  if (s1.width() > 0) bn += s1.data_t.colwise().squaredNorm().transpose();
  if (columns) an = a.rowwise().squaredNorm();
  if (columns && s2.width() > 0) an += s2.rows->rowwise().squaredNorm();
  const Index n = b.rows();
  constexpr Index block = 256, tile = 4096;
  const Index blocks = (a.rows() + block - 1) / block;
  BothWays out;
  out.a_to_b.assign(std::size_t(a.rows()), 0);
  const int team = int(std::max<Index>(1, std::min<Index>(threads, blocks)));
  // Per thread: the nearest row of a for every column so far (merged below by value, then index).
  std::vector<Eigen::VectorXf> col_value(columns ? std::size_t(team) : 0);
  std::vector<Eigen::VectorXi> col_index(col_value.size());
  // OpenBLAS (OpenMP build) runs one thread per call inside an active parallel region, and otherwise as many as
  // omp_get_max_threads(): pin that to `threads` for the one-thread case, so the search never uses more cores than
  // it was given.
  const int saved = omp_get_max_threads();
  omp_set_num_threads(threads);
#pragma omp parallel num_threads(team)
  {
    const int me = omp_get_thread_num();
    if (columns) {
      col_value[std::size_t(me)].setConstant(n, std::numeric_limits<float>::infinity());
      col_index[std::size_t(me)].setZero(n);
    }
    FeatureMatrix g;
    std::vector<float> scratch1(std::size_t(std::min(tile, n))), scratch2(scratch1.size());
    Eigen::VectorXf row_value(block);
#pragma omp for schedule(dynamic)
    for (Index blk = 0; blk < blocks; ++blk) {
      const Index begin = blk * block, rows = std::min(block, a.rows() - begin);
      row_value.setConstant(std::numeric_limits<float>::infinity());
      for (Index col0 = 0; col0 < n; col0 += tile) {
        const Index cols = std::min(tile, n - col0);
        block_products(a, b, begin, rows, col0, cols, g);
        const Tile t{g.data(),
                     rows,
                     cols,
                     begin,
                     col0,
                     bn.data() + col0,
                     columns ? an.data() + begin : nullptr,
                     row_value.data(),
                     out.a_to_b.data() + begin,
                     columns ? col_value[std::size_t(me)].data() + col0 : nullptr,
                     columns ? col_index[std::size_t(me)].data() + col0 : nullptr};
        scan_tile(t, columns, s1, columns ? s2 : none, scratch1.data(), scratch2.data());
      }
    }
  }
  omp_set_num_threads(saved);
  if (columns) {
    out.b_to_a.assign(std::size_t(n), 0);
    for (Index j = 0; j < n; ++j) {
      float best = col_value[0][j];
      int best_index = col_index[0][j];
      for (std::size_t m = 1; m < col_value.size(); ++m)
        if (col_value[m][j] < best || (col_value[m][j] == best && col_index[m][j] < best_index))
          best = col_value[m][j], best_index = col_index[m][j];
      out.b_to_a[std::size_t(j)] = best_index;
    }
  }
  return out;
}

void check_side(const SideCoordinates& side, const FeatureMatrix& a, const FeatureMatrix& b, const char* name) {
  if (!side.a && !side.b) return;
  const std::string what = std::string("nearest-row search (both ways): ") + name;
  if (!side.a || !side.b) throw InputError(what + " side coordinates need both the a and the b rows");
  if (side.a->rows() != a.rows() || side.b->rows() != b.rows())
    throw InputError(what + " side coordinates have " + std::to_string(side.a->rows()) + " and " +
                     std::to_string(side.b->rows()) + " rows, the searched rows " + std::to_string(a.rows()) + " and " +
                     std::to_string(b.rows()));
  if (side.a->cols() != side.b->cols())
    throw InputError(what + " side coordinates have " + std::to_string(side.a->cols()) + " and " +
                     std::to_string(side.b->cols()) + " columns");
  if (side.a->cols() > max_side_columns)
    throw InputError(what + " side coordinates have " + std::to_string(side.a->cols()) + " columns, at most " +
                     std::to_string(max_side_columns) + " are accepted");
}

}  // namespace

std::vector<int> nearest_rows(const FeatureMatrix& data, const FeatureMatrix& queries, const NearestSearch& search) {
  if (data.rows() == 0) throw InputError("nearest-row search: no data rows");
  if (data.cols() != queries.cols())
    throw InputError("nearest-row search: data rows have " + std::to_string(data.cols()) + " columns, queries " +
                     std::to_string(queries.cols()));
  const int threads = std::max(1, search.threads);
  if (search.index == SearchIndex::exact) return exact_scan(queries, data, threads, false, {}, {}).a_to_b;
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

BothWays nearest_rows_both_ways(const FeatureMatrix& a, const FeatureMatrix& b, int threads,
                                const SideCoordinates& to_b, const SideCoordinates& to_a) {
  if (a.rows() == 0 || b.rows() == 0) throw InputError("nearest-row search (both ways): no rows");
  if (a.cols() != b.cols())
    throw InputError("nearest-row search (both ways): the rows of a have " + std::to_string(a.cols()) +
                     " columns, those of b " + std::to_string(b.cols()));
  check_side(to_b, a, b, "a->b");
  check_side(to_a, a, b, "b->a");
  return exact_scan(a, b, std::max(1, threads), true, to_b, to_a);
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
