// The PCL side of pcl_descriptors: the one TU that includes PCL (a PCL features TU costs ~10 s to compile).
// No -march flags may reach this file: Debian's PCL uses 16-byte Eigen alignment, and AVX code would free
// PCL's objects with Eigen's 32/64-byte aligned allocator (a crash in ~FPFHEstimation).
#include "pcl_compute.hpp"

#include <pcl/features/fpfh_omp.h>
#include <pcl/features/shot_omp.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <limits>

#include "twosq/error.hpp"

namespace twosq::plugins::pcl_descriptors {

namespace {

// Vertices and normals as PCL clouds. The vertices are centred first: PCL works in float, and a mesh far
// from the origin would otherwise lose precision (descriptors are translation invariant, so this is free).
struct Clouds {
  pcl::PointCloud<pcl::PointXYZ>::Ptr points{new pcl::PointCloud<pcl::PointXYZ>};
  pcl::PointCloud<pcl::Normal>::Ptr normals{new pcl::PointCloud<pcl::Normal>};
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree{new pcl::search::KdTree<pcl::PointXYZ>(/*sorted=*/false)};

  Clouds(const Points& vertices, const Points& vertex_normals) {
    const Eigen::RowVector3d centre = vertices.colwise().mean();
    const auto n = std::size_t(vertices.rows());
    points->resize(n);
    normals->resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::RowVector3d p = vertices.row(Index(i)) - centre;
      (*points)[i] = pcl::PointXYZ(float(p.x()), float(p.y()), float(p.z()));
      const Eigen::RowVector3d q = vertex_normals.row(Index(i));
      (*normals)[i] = pcl::Normal(float(q.x()), float(q.y()), float(q.z()));
    }
    tree->setInputCloud(points);
  }

  /// Other vertices (itself excluded) within `radius` of each keypoint.
  std::vector<int> count_neighbours(const pcl::Indices& keypoints, double radius, int threads) const {
    const auto n = static_cast<std::ptrdiff_t>(keypoints.size());
    std::vector<int> count(std::size_t(n), 0);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 256)
    for (std::ptrdiff_t i = 0; i < n; ++i) {
      pcl::Indices ids;
      std::vector<float> d2;
      count[std::size_t(i)] = std::max(0, tree->radiusSearch(keypoints[std::size_t(i)], radius, ids, d2) - 1);
    }
    return count;
  }
};

/// The keypoints asked for, or every vertex.
pcl::IndicesPtr keypoint_indices(const std::vector<int>& keypoints, Index n) {
  pcl::IndicesPtr out(new pcl::Indices);
  if (keypoints.empty()) {
    out->resize(std::size_t(n));
    for (Index i = 0; i < n; ++i) (*out)[std::size_t(i)] = int(i);
  } else {
    out->assign(keypoints.begin(), keypoints.end());
  }
  return out;
}

void require(bool ok, const char* what) {
  if (!ok) throw Error(std::string(what) + ": PCL computed no output (see PCL's message above)");
}

}  // namespace

RawDescriptors compute_fpfh(const Points& vertices, const Points& normals, double radius, int threads,
                            const std::vector<int>& keypoints) {
  const Clouds clouds(vertices, normals);
  const pcl::IndicesPtr at = keypoint_indices(keypoints, vertices.rows());
  RawDescriptors out;
  out.neighbours = clouds.count_neighbours(*at, radius, threads);

  pcl::FPFHEstimationOMP<pcl::PointXYZ, pcl::Normal, pcl::FPFHSignature33> fpfh{unsigned(threads)};
  fpfh.setInputCloud(clouds.points);
  if (!keypoints.empty()) fpfh.setIndices(at);
  fpfh.setInputNormals(clouds.normals);
  fpfh.setSearchMethod(clouds.tree);
  fpfh.setRadiusSearch(radius);
  pcl::PointCloud<pcl::FPFHSignature33> result;
  fpfh.compute(result);
  require(result.size() == at->size(), "fpfh");

  constexpr int dim = pcl::FPFHSignature33::descriptorSize();
  out.values.resize(Index(at->size()), dim);
  for (Index i = 0; i < out.values.rows(); ++i)
    out.values.row(i) = Eigen::Map<const Eigen::RowVectorXf>(result[std::size_t(i)].histogram, dim);
  return out;
}

RawDescriptors compute_shot(const Points& vertices, const Points& normals, double radius, double lrf_radius,
                            int threads, const std::vector<int>& keypoints) {
  const Clouds clouds(vertices, normals);
  const pcl::IndicesPtr at = keypoint_indices(keypoints, vertices.rows());
  RawDescriptors out;
  out.neighbours = clouds.count_neighbours(*at, radius, threads);
  out.lrf_neighbours = lrf_radius == radius ? out.neighbours : clouds.count_neighbours(*at, lrf_radius, threads);

  constexpr int dim = pcl::SHOT352::descriptorSize();
  const Index rows = Index(at->size());
  out.values = FeatureMatrix::Constant(rows, dim, std::numeric_limits<float>::quiet_NaN());
  pcl::IndicesPtr describable(new pcl::Indices);
  std::vector<Index> row_of;
  for (Index i = 0; i < rows; ++i)
    if (out.neighbours[std::size_t(i)] + 1 >= kShotMinimumNeighbours &&
        out.lrf_neighbours[std::size_t(i)] >= kShotMinimumNeighbours)
      describable->push_back((*at)[std::size_t(i)]), row_of.push_back(i);
  if (describable->empty()) return out;

  pcl::SHOTEstimationOMP<pcl::PointXYZ, pcl::Normal, pcl::SHOT352> shot{unsigned(threads)};
  shot.setInputCloud(clouds.points);
  shot.setIndices(describable);
  shot.setInputNormals(clouds.normals);
  shot.setSearchMethod(clouds.tree);
  shot.setRadiusSearch(radius);
  shot.setLRFRadius(lrf_radius);
  pcl::PointCloud<pcl::SHOT352> result;
  shot.compute(result);
  require(result.size() == describable->size(), "shot");

  for (std::size_t k = 0; k < describable->size(); ++k)
    out.values.row(row_of[k]) = Eigen::Map<const Eigen::RowVectorXf>(result[k].descriptor, dim);
  return out;
}

}  // namespace twosq::plugins::pcl_descriptors
