// The CGAL baseline of twosq_bench_arap, behind a plain interface so that only arap_bench_cgal.cpp includes
// CGAL (it is slow to compile).
#pragma once
#include <string>
#include <vector>

#include "twosq/types.hpp"

namespace twosq::bench {

struct CgalArapRun {
  std::string variant;       ///< "ORIGINAL_ARAP" or "SRE_ARAP"
  double seconds = 0;        ///< deformation object, ROI, factorisation and every frame's deform()
  double setup_seconds = 0;  ///< the Surface_mesh built from our Mesh (not in `seconds`)
  Points last;               ///< positions after the last frame
  bool ok = false;           ///< preprocess() (factorisation) succeeded
};

/// CGAL::Surface_mesh_deformation over `frames` frames: for k = 1 … frames the handles are set to
/// (1 − t) p + t q at t = k / frames and deform(iterations, tolerance) runs, warm-started from the previous frame
/// (CGAL keeps its solution and rotations between calls). The whole mesh is the region of interest.
CgalArapRun run_cgal_arap(const Mesh& source, const Mesh& target, const std::vector<int>& handles, int frames,
                          int iterations, double tolerance, bool sre);

}  // namespace twosq::bench
