// The only interface to PCL in this plugin (implemented in pcl_compute.cpp, the one TU that includes PCL):
// raw FPFH / SHOT rows for every vertex of a surface, plus the neighbour counts that decide which rows PCL
// could define. Everything else (units, undefined rows, normalisation) is plain Eigen in pcl_descriptors.cpp.
#pragma once
#include <vector>

#include "twosq/types.hpp"

namespace twosq::plugins::pcl_descriptors {

struct RawDescriptors {
  FeatureMatrix values;  ///< N×33 (FPFH) or N×352 (SHOT); rows PCL could not define are NaN or zero
  /// Per row: other vertices (itself excluded) within the support radius.
  std::vector<int> neighbours;
  /// SHOT only: other vertices within the LRF radius (empty for FPFH).
  std::vector<int> lrf_neighbours;
};

/// SHOT needs this many points (itself included) within the support radius, and this many others within the
/// LRF radius; below it PCL gives NaN. We skip such vertices up front (PCL would print one warning each).
inline constexpr int kShotMinimumNeighbours = 5;

/// FPFHEstimationOMP<PointXYZ, Normal, FPFHSignature33> with a KdTree; every vertex is surface, and the keypoints
/// (vertex ids; empty: every vertex) get rows, in their order. `threads` ≥ 1. A vertex with no neighbour gets an
/// all-zero row (PCL's behaviour).
RawDescriptors compute_fpfh(const Points& vertices, const Points& normals, double radius, int threads,
                            const std::vector<int>& keypoints = {});

/// SHOTEstimationOMP<PointXYZ, Normal, SHOT352> (SHOT LRF at `lrf_radius`), keypoints as compute_fpfh's. Keypoints
/// with too few neighbours for the descriptor or the LRF (see kShotMinimumNeighbours) are not computed and get NaN
/// rows.
RawDescriptors compute_shot(const Points& vertices, const Points& normals, double radius, double lrf_radius,
                            int threads, const std::vector<int>& keypoints = {});

}  // namespace twosq::plugins::pcl_descriptors
