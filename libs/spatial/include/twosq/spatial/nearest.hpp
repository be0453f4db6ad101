// Library twosquared::spatial. Nearest-row search, the one implementation every stage uses: feature rows
// (matchers, spectral embeddings) and 3-D points (carrying displacements to other points).
#pragma once
#include <memory>
#include <vector>

#include "twosq/enum.hpp"
#include "twosq/options.hpp"
#include "twosq/types.hpp"

namespace twosq {

/// exact: every pair, by blocked float GEMM (‖q‖² + ‖d‖² − 2 q·d: OpenBLAS's sgemm where it serves
/// libblas.so.3, Eigen's otherwise) and a vectorised argmin (AVX-512, AVX2 or SSE2, chosen at run time); kdtree: FLANN
/// randomised k-d trees (approximate, for low dimensions); hierarchical: FLANN hierarchical k-means clustering
/// (approximate, for high dimensions). FLANN 1.9 draws the approximate indices' random choices from std::random_device
/// (tree shuffles, cluster centres), which no seed controls: their results can differ between runs. Only exact is
/// reproducible.
TWOSQ_ENUM(SearchIndex, exact, kdtree, hierarchical);

/// How feature rows are compared: cosine (L2 on L2-normalised rows) or plain L2.
TWOSQ_ENUM(FeatureMetric, cosine, l2);

struct NearestSearch {
  SearchIndex index = SearchIndex::exact;
  int trees = 4;       ///< kdtree: randomised trees
  int branching = 32;  ///< hierarchical: branching factor
  int checks = 256;    ///< approximate indices: leaves checked per query
  int threads = 1;     ///< ≥ 1
};

/// The search parameters every matcher shares, one declaration: `search` (the index), `trees`, `branching` and
/// `checks` (defaults: the member's initial values). `former_search_name`: what `search` was called in that plugin
/// before (accepted for one release). The thread count is declared apart (declare_threads).
template <class O>
void declare_search(OptionSpecs<O>& specs, NearestSearch O::*member, const char* former_search_name = nullptr) {
  OptionSpecs<NearestSearch> s = specs.group(member);
  auto search = s.choice("search", &NearestSearch::index,
                         "nearest-neighbour search: exact (every pair, by blocked float GEMM; reproducible), or "
                         "FLANN's approximate kdtree (randomised k-d trees, for low dimensions) or hierarchical "
                         "(clustering, for high dimensions), whose random choices FLANN draws from "
                         "std::random_device: their matches can differ from run to run");
  if (former_search_name) search.renamed_from(former_search_name);
  s.integer("trees", &NearestSearch::trees, "randomised k-d trees (search: kdtree)").at_least(1).at_most(64);
  s.integer("branching", &NearestSearch::branching, "branching factor (search: hierarchical)")
      .at_least(2)
      .at_most(1024);
  s.integer("checks", &NearestSearch::checks, "leaves checked per query (search: kdtree, hierarchical)")
      .at_least(1)
      .at_most(1000000);
}

/// For every row of `queries`, the index of the nearest row of `data` (squared L2; both N×D, same D). Exact
/// ties go to the lowest index.
std::vector<int> nearest_rows(const FeatureMatrix& data, const FeatureMatrix& queries, const NearestSearch& search);

/// Coordinates that one direction of nearest_rows_both_ways adds to the shared ones: `a` for the rows of a, `b`
/// for the rows of b (the same number of columns, at most max_side_columns); both null for none.
struct SideCoordinates {
  const FeatureMatrix* a = nullptr;
  const FeatureMatrix* b = nullptr;
};
struct BothWays {
  std::vector<int> a_to_b;  ///< for every row i of a, the nearest row j of b
  std::vector<int> b_to_a;  ///< for every row j of b, the nearest row i of a
};
inline constexpr int max_side_columns = 16;
/// Both directions of an exact nearest-row search from one product a·bᵀ, for the cost of one:
///   a_to_b[i] = argmin_j ‖a_i − b_j‖² + ‖u_i − v_j‖²,   b_to_a[j] = argmin_i ‖a_i − b_j‖² + ‖x_i − y_j‖²
/// with (u, v) = to_b and (x, y) = to_a, each empty or a few columns (a matcher's two point-map steps share
/// their spectral coordinates and differ in 3-D ones). Exact ties go to the lowest index; the result is the same
/// for any thread count. Without side coordinates, a_to_b is nearest_rows(b, a, exact) and b_to_a
/// nearest_rows(a, b, exact), index for index.
BothWays nearest_rows_both_ways(const FeatureMatrix& a, const FeatureMatrix& b, int threads,
                                const SideCoordinates& to_b = {}, const SideCoordinates& to_a = {});

/// The k nearest sites of every point, exactly (FLANN's single k-d tree), nearest first.
struct NearestPoints {
  int k = 0;
  std::vector<Index> ids;                 ///< point i's j-th nearest site: ids[i·k + j]
  std::vector<double> squared_distances;  ///< likewise
};
NearestPoints nearest_points(const Points& sites, const Points& points, int k, int threads = 1);

/// An exact k-d tree over 3-D sites (FLANN's single k-d tree), built once and queried many times.
class PointIndex {
 public:
  explicit PointIndex(const Points& sites);
  ~PointIndex();
  PointIndex(const PointIndex&) = delete;
  PointIndex& operator=(const PointIndex&) = delete;

  /// Ball query: for each of `points`, the sites within `radius` (at most max_k of them, nearest first):
  /// point i's are ids[offsets[i] .. offsets[i + 1]).
  struct Balls {
    std::vector<Index> offsets;
    std::vector<int> ids;
  };
  Balls within(const Points& points, double radius, int max_k, int threads = 1) const;
  /// The k nearest sites of every point, exactly, nearest first (as nearest_points, without rebuilding the tree).
  NearestPoints nearest(const Points& points, int k, int threads = 1) const;
  Index size() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace twosq
