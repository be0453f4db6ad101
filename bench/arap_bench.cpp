// ceres_arap against CGAL's Surface_mesh_deformation (the speed bar it has to beat): not a test, it prints
// figures.
//
//   twosq_bench_arap [SHARED_DATA_DIR] [--ceres] [--repeats N]
//
// Sumner's cat: cat-reference.obj → cat-01.obj (7207 vertices, identical connectivity). Handles are the
// vertices with id % 20 == 0 (361), moved on straight lines to their cat-01 positions over 10 frames
// (t = 0.1, 0.2, …, 1), 10 ARAP iterations per frame, each frame warm-started from the previous one, no
// energy-based early stop. CGAL holds the handles exactly (hard constraints); ceres_arap gets them as
// confidence-1 correspondences (soft targets; constraint_weight 1000 makes them nearly hard) and solves the
// same 10 frames (its trajectory of 11 frames: frame 0 is S0 itself, no solve). Printed per method: median wall
// time over the repeats (CGAL: deformation object, ROI, factorisation, all frames; ceres_arap: deform() and
// trajectory()), the mean vertex error of the last frame against cat-01 relative to cat-01's bounding-box
// diagonal, and peak resident memory (VmHWM, reset through /proc/self/clear_refs before each run) next to the
// resident memory before the run (the difference is what the run added).
// --ceres adds the optional Ceres refinement on the same problem (robust loss, linear solvers).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <string>

#include "arap_bench_cgal.hpp"
#include "bench_common.hpp"
#include "twosq/geometry.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/harness.hpp"

namespace fs = std::filesystem;
using namespace twosq;

namespace {

constexpr int frames = 10, iterations = 10, handle_step = 20;

double status_mib(const std::string& key) {  // a "VmXXX:   123 kB" line of /proc/self/status, in MiB
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind(key, 0) == 0) return std::stod(line.substr(key.size())) / 1024.0;
  return 0;
}
void reset_peak() { std::ofstream("/proc/self/clear_refs") << "5"; }

double mean_error(const Points& x, const Mesh& truth) {
  return (x - truth.vertices).rowwise().norm().mean() / bounding_box_diagonal(truth.vertices);
}

struct Row {
  std::string name;
  double seconds = 0, error = 0, rss_before = 0, peak = 0;
  std::map<std::string, double> metrics;  // ceres_arap's, from the last repeat
};

void print(const Row& r) {
  std::printf("%-58s %8.3f %10.5f %%  %7.1f %7.1f", r.name.c_str(), r.seconds, 100 * r.error, r.rss_before, r.peak);
  if (r.metrics.count("final_relative_arap_energy"))
    std::printf("   E_arap/scale %.4f", r.metrics.at("final_relative_arap_energy"));
  std::printf("\n");
  std::fflush(stdout);
}

// Runs `once` (returning the last frame) `repeats` times: median time, error of the last run, largest peak.
Row measure(const std::string& name, int repeats, const std::function<Points(std::map<std::string, double>&)>& once,
            const Mesh& truth) {
  Row row;
  row.name = name;
  std::vector<double> times;
  Points last;
  for (int k = 0; k < repeats; ++k) {
    const double before = status_mib("VmRSS:");
    reset_peak();
    const auto t0 = std::chrono::steady_clock::now();
    last = once(row.metrics);
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    row.peak = std::max(row.peak, status_mib("VmHWM:"));
    if (k == 0) row.rss_before = before;
  }
  std::sort(times.begin(), times.end());
  row.seconds = times[times.size() / 2];
  row.error = last.rows() ? mean_error(last, truth) : -1;
  return row;
}

// YAML params: the benchmark's frames / iterations / no early stop, overridden or extended by `extra`
// ("key: value, key: value").
std::string params(const std::string& extra = "") {
  std::map<std::string, std::string> p = {{"frames", std::to_string(frames + 1)},
                                          {"iterations", std::to_string(iterations)},
                                          {"tolerance", "0"},
                                          {"constraint_weight", "1000"}};
  for (std::size_t at = 0; at < extra.size();) {
    const std::size_t end = std::min(extra.find(", ", at), extra.size());
    const std::string item = extra.substr(at, end - at);
    const std::size_t colon = item.find(": ");
    p[item.substr(0, colon)] = item.substr(colon + 2);
    at = end + 2;
  }
  std::string yaml = "{";
  for (const auto& [k, v] : p) yaml += (yaml.size() > 1 ? ", " : "") + k + ": " + v;
  return yaml + "}";
}

}  // namespace

int main(int argc, char** argv) {
  fs::path data;
  bool with_ceres = false;
  int repeats = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--ceres")
      with_ceres = true;
    else if (arg == "--repeats" && i + 1 < argc)
      repeats = std::max(1, std::atoi(argv[++i]));
    else
      data = arg;
  }
  if (data.empty()) data = bench::data_root();
  const fs::path dir = data / "sumner_cat_lion_poses" / "cat-poses";
  Mesh s, t;
  try {
    s = read_mesh(dir / "cat-reference.obj");
    t = read_mesh(dir / "cat-01.obj");
  } catch (const std::exception& e) {
    std::cerr << "twosq_bench_arap: " << e.what()
              << "\n(usage: twosq_bench_arap [SHARED_DATA_DIR] [--ceres] [--repeats N])\n";
    return 1;
  }
  std::vector<int> handles;
  for (int i = 0; i < int(s.num_vertices()); i += handle_step) handles.push_back(i);
  Correspondences c;
  c.source = Eigen::Map<Eigen::VectorXi>(handles.data(), Index(handles.size()));
  c.target = c.source;
  c.confidence = Eigen::VectorXf::Ones(c.source.size());

  std::printf(
      "Sumner cat reference -> cat-01: %ld vertices, %zu handles (id %% %d == 0), %d frames x %d "
      "iterations, warm-started; median of %d runs; rest-pose error %.3f %% of the diagonal\n",
      long(s.num_vertices()), handles.size(), handle_step, frames, iterations, repeats,
      100 * mean_error(s.vertices, t));
  std::printf("%-58s %8s %12s  %7s %7s\n", "method", "time s", "error/diag", "RSS MiB", "peak");

  auto cgal = [&](bool sre, double tolerance) {
    return [&, sre, tolerance](std::map<std::string, double>&) {
      const bench::CgalArapRun r = bench::run_cgal_arap(s, t, handles, frames, iterations, tolerance, sre);
      if (!r.ok) std::printf("CGAL %s: preprocess() failed\n", r.variant.c_str());
      return r.last;
    };
  };
  const Row original = measure("CGAL ORIGINAL_ARAP", repeats, cgal(false, 0.0), t);
  print(original);
  const Row sre = measure("CGAL SRE_ARAP (alpha 0.02)", repeats, cgal(true, 0.0), t);
  print(sre);
  print(measure("CGAL ORIGINAL_ARAP, tolerance 1e-4 (deform() default)", repeats, cgal(false, 1e-4), t));

  twosq::testing::create<Deformer>("ceres_arap");  // load the plugin before timing anything
  auto ceres_arap = [&](const std::string& yaml, int threads) {
    return [&, yaml, threads](std::map<std::string, double>& metrics) {
      auto deformer = twosq::testing::create<Deformer>("ceres_arap", yaml);
      BasicContext context({}, 0, threads);
      const auto deformation = deformer->deform(s, t, c, context);
      const Points last = deformation->trajectory(s.vertices, frames + 1).back();
      metrics = context.metrics();
      return last;
    };
  };
  const Row one = measure("ceres_arap " + params() + ", 1 thread", repeats, ceres_arap(params(), 1), t);
  print(one);
  const Row two = measure("ceres_arap, same, 2 threads", repeats, ceres_arap(params(), 2), t);
  print(two);
  std::printf(
      "  metrics (1 thread): factorisation %.4f s (%g non-zeros in L), solve %.3f s, %g iterations, lambda "
      "%.4g\n",
      one.metrics.at("factorisation_seconds"), one.metrics.at("factor_nonzeros"), one.metrics.at("solve_seconds"),
      one.metrics.at("iterations"), one.metrics.at("lambda"));
  std::printf("ratio ceres_arap / CGAL ORIGINAL_ARAP: time %.2f (1 thread), %.2f (2 threads); error %.4f\n",
              one.seconds / original.seconds, two.seconds / original.seconds, one.error / original.error);
  std::printf("ratio ceres_arap / CGAL SRE_ARAP:      time %.2f (1 thread), %.2f (2 threads); error %.4f\n",
              one.seconds / sre.seconds, two.seconds / sre.seconds, one.error / sre.error);

  std::printf("\nceres_arap, 1 thread, one setting changed:\n");
  for (const char* extra :
       {"constraint_weight: 1", "constraint_weight: 10", "constraint_weight: 100", "constraint_weight: 100000",
        "weights: uniform", "acceleration: none", "target_path: rigid", "iterations: 5", "iterations: 20",
        "iterations: 50", "iterations: 200", "iterations: 50, tolerance: 1e-4"})
    print(measure(std::string("  ") + extra, repeats, ceres_arap(params(extra), 1), t));

  if (with_ceres) {
    std::printf("\nceres_arap + Ceres refinement (2 threads, at most 10 LM iterations per frame, 1 run each):\n");
    for (const char* extra : {"robust_loss: none, ceres_linear_solver: iterative_schur",
                              "robust_loss: none, ceres_linear_solver: sparse_schur",
                              "robust_loss: none, ceres_linear_solver: sparse_normal_cholesky",
                              "robust_loss: cauchy, ceres_linear_solver: iterative_schur",
                              "robust_loss: cauchy, ceres_linear_solver: iterative_schur, constraint_weight: 1"}) {
      const Row r = measure(std::string("  ") + extra, 1,
                            ceres_arap(params(std::string("refine: ceres, ceres_iterations: 10, ") + extra), 2), t);
      print(r);
      std::printf("    of which Ceres %.2f s, %g LM iterations\n", r.metrics.at("ceres_seconds"),
                  r.metrics.at("ceres_iterations"));
    }
  }
  return 0;
}
