// Shared measures for the benchmarks (not tests): surface distances, area statistics, timing, memory.
#pragma once
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "twosq/geometry.hpp"
#include "twosq/types.hpp"

namespace twosq::bench {

/// The folder holding the evaluation data (TOSCA_r5k_isometric, FAUST_r5k_subjects0-4, sumner_cat_lion_poses,
/// camel_gallop, flamingo_fly_morph): $TWOSQ_DATA. The data is read from there, never copied into the repository.
/// Exits with a message (status 2) when TWOSQ_DATA is not set.
inline std::filesystem::path data_root() {
  const char* root = std::getenv("TWOSQ_DATA");
  if (!root || !*root) {
    std::fprintf(stderr,
                 "set TWOSQ_DATA to the folder holding the evaluation data (TOSCA_r5k_isometric, "
                 "FAUST_r5k_subjects0-4, sumner_cat_lion_poses, camel_gallop, flamingo_fly_morph), or name it "
                 "on the command line\n");
    std::exit(2);
  }
  return root;
}

/// For every row of `a`, the distance to the nearest row of `b` (exact, blocked brute force).
inline Eigen::VectorXd nearest_distances(const Points& a, const Points& b) {
  Eigen::VectorXd out(a.rows());
  const Eigen::VectorXd bb = b.rowwise().squaredNorm();
  const Index block = 512;
  for (Index start = 0; start < a.rows(); start += block) {
    const Index n = std::min(block, a.rows() - start);
    const Points rows = a.middleRows(start, n);
    Eigen::MatrixXd d2 = (-2.0 * rows * b.transpose()).rowwise() + bb.transpose();
    d2.colwise() += rows.rowwise().squaredNorm();
    for (Index i = 0; i < n; ++i) out[start + i] = std::sqrt(std::max(0.0, d2.row(i).minCoeff()));
  }
  return out;
}

struct SurfaceDistance {
  double chamfer;    ///< ½ (mean_a d(a, B) + mean_b d(b, A)), vertex sets
  double hausdorff;  ///< max(max_a d(a, B), max_b d(b, A))
};

inline SurfaceDistance surface_distance(const Points& a, const Points& b) {
  const Eigen::VectorXd ab = nearest_distances(a, b), ba = nearest_distances(b, a);
  return {0.5 * (ab.mean() + ba.mean()), std::max(ab.maxCoeff(), ba.maxCoeff())};
}

/// Standard deviation of the surface area over the frames, relative to the mean area.
inline double relative_area_std(const Mesh& reference, const std::vector<Points>& frames) {
  std::vector<double> areas;
  Mesh m = reference;
  for (const auto& f : frames) {
    m.vertices = f;
    areas.push_back(surface_area(m));
  }
  double mean = 0, var = 0;
  for (double a : areas) mean += a / double(areas.size());
  for (double a : areas) var += (a - mean) * (a - mean) / double(areas.size());
  return std::sqrt(var) / mean;
}

inline double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Peak resident memory (MiB) since the last reset_peak_rss().
inline double peak_rss_mb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}
inline void reset_peak_rss() { std::ofstream("/proc/self/clear_refs") << "5"; }

}  // namespace twosq::bench
