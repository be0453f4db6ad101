// Quality and speed of the classical stages (issue: fpfh/shot + nearest_neighbour + ceres_arap).
//
//   twosq_bench_classical [SHARED_DATA_DIR] [EXAMPLE_DIR]
//
// Pairs with identity ground truth: Sumner's cat reference → cat-01 … cat-09 (7207 vertices) and the
// shipped bull example (6200 vertices). For each descriptor: mean Euclidean error of the matched target
// vertices relative to the target's bounding-box diagonal, and the fraction surviving the closed-loop
// check. For ceres_arap (and linear_interpolation) driven by ground-truth and by estimated matches:
// Chamfer and Hausdorff distance of the last frame to S1 (relative to the diagonal) and the standard
// deviation of surface area over 10 frames (relative to the mean). Then stage timings on the bull.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>

#include "bench_common.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/harness.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::create;

namespace {

struct Pair {
  std::string name;
  Mesh source, target;
};

Mesh load(const fs::path& p) {
  Mesh m = read_mesh(p);
  m.name = p.filename().string();
  m.normals = vertex_normals(m);
  return m;
}

Features describe(const std::string& type, const Mesh& m, double* seconds = nullptr) {
  auto d = create<Descriptor>(type);
  BasicContext context({}, 0, 2);
  const auto t0 = std::chrono::steady_clock::now();
  Features f = d->describe(m, context);
  if (seconds) *seconds = bench::seconds_since(t0);
  return f;
}

Correspondences match(const Pair& p, const Features& fs, const Features& ft, double* seconds = nullptr) {
  auto m = create<Matcher>("nearest_neighbour", "{closed_loop_threshold: 0.02}");
  BasicContext context({}, 0, 2);
  const auto t0 = std::chrono::steady_clock::now();
  Correspondences c = m->match(p.source, p.target, &fs, &ft, context);
  if (seconds) *seconds = bench::seconds_since(t0);
  return c;
}

void deformation_row(const Pair& p, const std::string& deformer, const std::string& params, const std::string& label,
                     const Correspondences& c) {
  auto d = create<Deformer>(deformer, params);
  BasicContext context({}, 0, 2);
  const auto t0 = std::chrono::steady_clock::now();
  const auto deformation = d->deform(p.source, p.target, c, context);
  const auto frames = deformation->trajectory(p.source.vertices, 10);
  const double seconds = bench::seconds_since(t0);
  const double diag = bounding_box_diagonal(p.target.vertices);
  const auto sd = bench::surface_distance(frames.back(), p.target.vertices);
  std::printf("  %-22s %-26s %-14s CD %.5f  HD %.5f  area std %.5f  (%.2f s)\n", deformer.c_str(), params.c_str(),
              label.c_str(), sd.chamfer / diag, sd.hausdorff / diag, bench::relative_area_std(p.source, frames),
              seconds);
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path data = argc > 1 ? fs::path(argv[1]) : bench::data_root();
  const fs::path example = argc > 2 ? fs::path(argv[2]) : fs::path(TWOSQ_EXAMPLE_DATA);
  std::vector<Pair> pairs;
  const fs::path cats = data / "sumner_cat_lion_poses" / "cat-poses";
  const Mesh cat = load(cats / "cat-reference.obj");
  for (int k = 1; k <= 9; ++k)
    pairs.push_back({"cat-0" + std::to_string(k), cat, load(cats / ("cat-0" + std::to_string(k) + ".obj"))});
  pairs.push_back({"bull example", load(example / "bull_s0.off"), load(example / "bull_s1.off")});

  std::printf("== correspondence accuracy (mean error of matched vertices / bbox diagonal; surviving fraction)\n");
  std::map<std::string, std::map<std::string, Correspondences>> estimated;
  for (const auto& p : pairs) {
    const double diag = bounding_box_diagonal(p.target.vertices);
    for (const std::string type : {"fpfh", "shot"}) {
      const Features fs = describe(type, p.source), ft = describe(type, p.target);
      const Correspondences c = match(p, fs, ft);
      double err = 0;
      for (Index k = 0; k < c.size(); ++k)
        err += (p.target.vertices.row(c.target[k]) - p.target.vertices.row(c.source[k])).norm();
      std::printf("  %-12s %-5s+nn  error %.5f  surviving %.3f  (%lld matches)\n", p.name.c_str(), type.c_str(),
                  err / double(c.size()) / diag, double(c.size()) / double(p.source.num_vertices()),
                  static_cast<long long>(c.size()));
      estimated[p.name][type] = c;
    }
  }

  std::printf("\n== deformation (last frame vs S1, relative to the bbox diagonal; area std over 10 frames / mean)\n");
  for (const auto& p : pairs) {
    if (p.name != "cat-01" && p.name != "cat-05" && p.name != "bull example") continue;
    std::printf(" %s\n", p.name.c_str());
    const Correspondences gt = twosq::testing::identity_correspondences(p.source.num_vertices());
    // ceres_arap with its defaults, with rigidly interpolated targets, and with softer targets.
    const std::vector<std::pair<std::string, std::string>> variants = {{"ceres_arap", "{}"},
                                                                       {"ceres_arap", "{target_path: rigid}"},
                                                                       {"ceres_arap", "{constraint_weight: 0.1}"},
                                                                       {"linear_interpolation", "{}"}};
    for (const auto& [deformer, params] : variants) {
      deformation_row(p, deformer, params, "ground truth", gt);
      deformation_row(p, deformer, params, "fpfh+nn", estimated[p.name]["fpfh"]);
    }
  }

  std::printf("\n== stage timings on the bull example (%lld vertices, 2 threads)\n",
              static_cast<long long>(pairs.back().source.num_vertices()));
  const Pair& bull = pairs.back();
  for (const std::string type : {"fpfh", "shot"}) {
    double t_source = 0, t_target = 0, t_match = 0;
    bench::reset_peak_rss();
    const Features fs = describe(type, bull.source, &t_source), ft = describe(type, bull.target, &t_target);
    match(bull, fs, ft, &t_match);
    std::printf("  %-5s %.3f s per mesh   nearest_neighbour (both directions, %lld-D) %.3f s   peak %.0f MiB\n",
                type.c_str(), 0.5 * (t_source + t_target), static_cast<long long>(fs.dimension()), t_match,
                bench::peak_rss_mb());
  }
  return 0;
}
