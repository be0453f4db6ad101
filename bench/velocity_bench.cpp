// Speed and quality of the `velocity_mlp` deformer (TwoSquared §3.3–3.4).
//
//   twosq_bench_velocity --speed [--threads T] [--speed-steps-cpu N (50)] [--speed-steps-paper N (2)] [--data DIR]
//                        [--jacobian-batch J,... (0,64)] [--frequencies F,... (0,3)] [--no-whole-deform]
//                        (a step count of 0 skips that preset)
//   twosq_bench_velocity --quality [--steps N] [--inputs rigid,stretch,cat01,camel] [--rows full,...,linear]
//                        [--threads T] [--data DIR]
//
// --speed: per preset (cpu 4×64 batch 512, paper 8×256 batch 8192) a few optimiser steps of
// twosq::velocity::train on Sumner's cat reference → cat-01 (the plugin's normalisation and sampling), the time
// per step (with L_o's nearest points from the dense sampled matrix and from the k-d trees: chamfer_search), the
// projected time for the preset's step count, the share per loss term (TrainReport::term_seconds),
// and the achieved GFLOP/s under a stated FLOP model against the sgemm peak (torch::mm 4096×256 · 256×256) measured
// in the same process at the same thread count, for the cpu preset once per --jacobian-batch value and --frequencies
// value (jacobian_batch_size: 0 = every row, as before 1.3.0; 64 = the cpu preset's; frequencies: 0 = the plain input,
// the presets', 3 = three Fourier-feature bands; the paper preset: every row, the plain input). Then the plugin's whole
// deform of the same pair with 1.2.0's defaults, today's cpu preset and the preset with 3 Fourier bands: seconds,
// steps and the end frame's vertex error. The BLAS line is the plugin's own log line.
//
// --quality: four inputs — (a) rigid: the cat reference rotated 30° about (1, 1, 0)/√2 through its centroid,
// (b) stretch: the cat reference scaled ×1.3 along x about its centroid, (c) cat01: cat reference → cat-01 (all
// three with identity correspondences, ground truth per vertex), (d) camel: camel_gallop frame 01 → 03 (remeshed
// independently; correspondences from shot + functional_map with default parameters; the 11-frame midpoint is
// compared with frame 02). Per row: end-frame Chamfer / Hausdorff distance to the target and, for (a)–(c), the mean
// vertex error against the ground truth, all relative to the target's bounding-box diagonal; midpoint CD / HD for
// (d); the standard deviation of the surface area over 11 frames divided by its mean; steps and wall time.
// Rows (--rows): velocity_mlp (cpu preset, --steps steps) with the full loss (full), without L_o, L_n, L_s (no_lo,
// no_ln, no_ls) and started from the ARAP interpolation (init: `init: arap_interpolation`, beyond the paper);
// ceres_arap (arap) and linear_interpolation (linear) with their defaults.
#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/harness.hpp"
#include "twosq/velocity/training_data.hpp"
#include "twosq/velocity/velocity_field.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::create;
namespace vf = twosq::velocity;

namespace {

struct Options {
  bool speed = false, quality = false;
  int steps = 600, threads = 1, speed_steps_cpu = 50, speed_steps_paper = 2;  // paper: ~30 s/step on 2 cores
  std::vector<int> jacobian_batches = {0, 64};  ///< --speed: jacobian_batch_size values (0: every row)
  std::vector<int> frequencies = {0, 3};        ///< --speed: Fourier-feature bands of the cpu preset's input
  bool whole_deform = true;                     ///< --speed: the plugin's whole deform, before and after
  std::vector<std::string> inputs = {"rigid", "stretch", "cat01", "camel"};
  std::vector<std::string> rows = {"full", "no_lo", "no_ln", "no_ls", "init", "arap", "linear"};
  fs::path data;  ///< empty: bench::data_root()
};

Mesh load(const fs::path& p) {
  Mesh m = read_mesh(p);
  m.name = p.filename().string();
  m.normals = vertex_normals(m);
  return m;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}

// ---------------------------------------------------------------------------------------------- speed

struct Preset {
  std::string name;
  int width, depth, steps, batch;  // as velocity_mlp.cpp's kCpu / kPaper
  double smoothness, distortion;   // L_v's and L_d's weights
};

/// The plugin's own preparation (training_data.hpp) with identity correspondences, seed 0.
vf::TrainingData training_data(const Mesh& s, const Mesh& t) {
  return vf::training_data(s, t, twosq::testing::identity_correspondences(s.num_vertices()), vf::training_frame(s, t),
                           10000, 0);
}

/// GFLOP/s of torch::mm (4096×256) · (256×256), float, at the current thread count (best of 5 rounds).
double sgemm_peak() {
  torch::manual_seed(0);
  const torch::Tensor a = torch::randn({4096, 256}), b = torch::randn({256, 256});
  torch::Tensor c = torch::mm(a, b);  // warm-up
  const int reps = 20;
  double best = 1e30;
  for (int round = 0; round < 5; ++round) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int r = 0; r < reps; ++r) c = torch::mm(a, b);
    best = std::min(best, bench::seconds_since(t0) / reps);
  }
  return 2.0 * 4096 * 256 * 256 / best * 1e-9;
}

std::string plugin_blas_line(int threads) {
  auto d = create<Deformer>("velocity_mlp", "{steps: 1, width: 8, depth: 2, batch_size: 16, samples: 0, threads: " +
                                                std::to_string(threads) + "}");
  BasicContext context({}, 0, threads);
  Mesh a;
  a.vertices = Points(3, 3);
  a.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  a.triangles = Triangles(1, 3);
  a.triangles << 0, 1, 2;
  Mesh b = a;
  b.vertices.col(2).array() += 0.1;
  d->deform(a, b, twosq::testing::identity_correspondences(3), context);
  for (const auto& line : context.lines())
    if (line.find("BLAS:") != std::string::npos) return line;
  return "(no BLAS line logged)";
}

void run_speed(const Options& opt) {
  const fs::path cats = opt.data / "sumner_cat_lion_poses" / "cat-poses";
  const vf::TrainingData data = training_data(load(cats / "cat-reference.obj"), load(cats / "cat-01.obj"));
  torch::set_num_threads(opt.threads);
  std::printf("== velocity_mlp training speed (cat reference → cat-01, %lld + %lld points, %lld matches)\n",
              static_cast<long long>(data.source_points.rows()), static_cast<long long>(data.target_points.rows()),
              static_cast<long long>(data.matched_source.rows()));
  std::printf("  %s\n", plugin_blas_line(opt.threads).c_str());
  std::printf("  threads: %d (torch::get_num_threads %d)\n", opt.threads, int(torch::get_num_threads()));
  const double peak = sgemm_peak();
  std::printf("  sgemm peak (torch::mm 4096×256 · 256×256 float): %.1f GFLOP/s\n", peak);
  const int T = 5;  // the plugin's default euler_steps
  // Forward-equivalents (one pass of every layer's GEMM over N points) per Euler step, ReLU network: forward 1 +
  // Jacobian 3 VJPs (grad wrt x only: one GEMM per layer each) = 4; the final backward differentiates each of
  // those w.r.t. both its input and the weights, 2 GEMMs per GEMM = 8. The Hutchinson Laplacian does no GEMM work
  // for ReLU (its second derivative is zero a.e. and autograd prunes it; see the smoothness row).
  const double fe = 12.0 * T;
  std::printf(
      "  FLOP model per step: 2·P·N per forward-equivalent × %.0f (T = %d Euler steps × 12: forward 1 +\n"
      "    Jacobian 3 VJPs = 4, backward of that graph w.r.t. inputs and weights ×2 = 8; the Hutchinson\n"
      "    Laplacian adds no GEMMs for ReLU); P = parameters, N = 2·batch (P0 batch + matched batch);\n"
      "    rows beyond jacobian_batch_size (of each half) count 3 (forward 1, backward 2);\n"
      "    the Chamfer term's batch×batch distances are not counted\n",
      fe, T);

  const std::vector<Preset> presets = {{"cpu", 64, 4, 1400, 512, 0.5, 0.0},
                                       {"paper", 256, 8, 20000, 8192, 20.0, 30.0}};  // = velocity_mlp.cpp
  for (const auto& p : presets) {
    if ((p.name == "cpu" ? opt.speed_steps_cpu : opt.speed_steps_paper) == 0) continue;  // preset skipped
    // The paper preset keeps every row's Jacobian; --jacobian-batch varies the cpu preset's.
    const std::vector<int> jacobian_batches = p.name == "cpu" ? opt.jacobian_batches : std::vector<int>{0};
    const std::vector<int> bands = p.name == "cpu" ? opt.frequencies : std::vector<int>{0};
    for (const vf::ChamferSearch search : {vf::ChamferSearch::sampled, vf::ChamferSearch::kdtree})
      for (const int jacobian_batch : jacobian_batches)
        for (const int frequencies : bands) {
          vf::TrainOptions o;
          o.network.frequencies = frequencies;
          o.jacobian_batch_size = jacobian_batch;
          o.chamfer_search = search;
          o.network.width = p.width;
          o.network.depth = p.depth;
          o.batch_size = p.batch;
          o.weights.smoothness = p.smoothness;
          o.weights.distortion = p.distortion;
          o.euler_steps = T;
          o.steps = p.name == "cpu" ? opt.speed_steps_cpu : opt.speed_steps_paper;
          o.threads = opt.threads;
          vf::TrainReport report;
          vf::VelocityField field = vf::train(data, o, &report);
          std::int64_t params = 0;
          for (const auto& t : field->parameters()) params += t.numel();
          const double per_step = report.seconds / std::max(1, report.steps);
          // Rows without the Jacobian cost 3 forward-equivalents per Euler step (forward, backward ×2).
          const double jacobian_rows = 2.0 * ((jacobian_batch > 0) ? std::min(jacobian_batch, p.batch) : p.batch);
          const double flop = 2.0 * double(params) * (jacobian_rows * fe + (2.0 * p.batch - jacobian_rows) * 3.0 * T);
          std::printf(
              "\n  preset %-5s %d×%d, %d Fourier bands, batch %d, jacobian_batch_size %d, chamfer_search %s, %lld "
              "parameters: %d steps in %.2f s → %.1f ms/step, projected %d steps: %.0f s (%.1f min)\n",
              p.name.c_str(), p.depth, p.width, frequencies, p.batch, jacobian_batch, to_string(search).c_str(),
              static_cast<long long>(params), report.steps, report.seconds, 1e3 * per_step, p.steps, per_step * p.steps,
              per_step * p.steps / 60);
          std::printf("    model %.1f GFLOP/step → %.1f GFLOP/s achieved = %.0f%% of the sgemm peak; skipped %d\n",
                      flop * 1e-9, flop / per_step * 1e-9, 100 * flop / per_step * 1e-9 / peak, report.skipped_steps);
          std::printf("    %-12s %10s %7s\n", "term", "ms/step", "share");
          double accounted = 0;
          for (const auto& [name, s] : report.term_seconds) {
            accounted += s;
            std::printf("    %-12s %10.2f %6.1f%%\n", name.c_str(), 1e3 * s / report.steps, 100 * s / report.seconds);
          }
          std::printf("    %-12s %10.2f %6.1f%%\n", "(untimed)", 1e3 * (report.seconds - accounted) / report.steps,
                      100 * (report.seconds - accounted) / report.seconds);
        }
  }
}

/// The whole velocity_mlp deform (the plugin: training frame, sampling, training, field) on cat reference → cat-01
/// with identity matches, with the defaults before this release's speed work and with today's, and the mean vertex
/// error of the end frame against cat-01 (relative to its diagonal).
void run_whole_deform(const Options& opt) {
  const fs::path cats = opt.data / "sumner_cat_lion_poses" / "cat-poses";
  const Mesh s = load(cats / "cat-reference.obj"), t = load(cats / "cat-01.obj");
  const auto c = twosq::testing::identity_correspondences(s.num_vertices());
  const double diag = bounding_box_diagonal(t.vertices);
  std::printf("\n  whole deform (velocity_mlp, cat reference → cat-01, %lld vertices, identity matches, threads %d):\n",
              static_cast<long long>(s.num_vertices()), opt.threads);
  const std::string threads = "threads: " + std::to_string(opt.threads);
  const std::vector<std::pair<std::string, std::string>> rows = {
      {"before (1.2.0 defaults)",
       "{" + threads + ", jacobian_batch_size: 512, steps: 2000, learning_rate: 5e-4, decay_every: 2000}"},
      {"after (the cpu preset)", "{" + threads + "}"},
      {"preset + 3 bands", "{" + threads + ", frequencies: 3}"}};
  for (const auto& [label, params] : rows) {
    BasicContext context({}, 0, opt.threads);
    auto d = create<Deformer>("velocity_mlp", params);
    const auto t0 = std::chrono::steady_clock::now();
    const auto deformation = d->deform(s, t, c, context);
    const double seconds = bench::seconds_since(t0);
    const Points end = deformation->positions(s.vertices, 1.0);
    const double err = (end - t.vertices).rowwise().norm().mean() / diag;
    std::printf("    %-24s %-90s %6.1f s, %4.0f steps, end vertex error %.4f of the diagonal\n", label.c_str(),
                params.c_str(), seconds, context.metrics().at("train_steps"), err);
  }
}

// ---------------------------------------------------------------------------------------------- quality

struct Input {
  std::string name, description;
  Mesh source, target;
  Correspondences correspondences;
  bool ground_truth = false;  // vertex i ↔ vertex i
  std::optional<Points> midpoint;
};

Input make_input(const std::string& name, const Options& opt) {
  const fs::path cats = opt.data / "sumner_cat_lion_poses" / "cat-poses";
  Input in;
  in.name = name;
  if (name == "rigid" || name == "stretch" || name == "cat01") {
    in.source = load(cats / "cat-reference.obj");
    in.ground_truth = true;
    in.correspondences = twosq::testing::identity_correspondences(in.source.num_vertices());
    const Eigen::RowVector3d c = in.source.vertices.colwise().mean();
    in.target = in.source;
    if (name == "rigid") {
      const Eigen::Matrix3d R = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
      in.target.vertices = ((in.source.vertices.rowwise() - c) * R.transpose()).rowwise() + c;
      in.description = "cat reference rotated 30° about (1,1,0)/√2, identity";
    } else if (name == "stretch") {
      in.target.vertices.col(0) = (in.source.vertices.col(0).array() - c.x()) * 1.3 + c.x();
      in.description = "cat reference scaled ×1.3 along x, identity";
    } else {
      in.target = load(cats / "cat-01.obj");
      in.description = "cat reference → cat-01, identity";
    }
    in.target.normals = vertex_normals(in.target);
    return in;
  }
  if (name == "camel") {
    const fs::path camel = opt.data / "camel_gallop";
    in.source = load(camel / "camel-gallop-01.off");
    in.target = load(camel / "camel-gallop-03.off");
    in.midpoint = load(camel / "camel-gallop-02.off").vertices;
    BasicContext context({}, 0, opt.threads);
    auto shot = create<Descriptor>("shot");
    const Features fs = shot->describe(in.source, context), ft = shot->describe(in.target, context);
    auto fm = create<Matcher>("functional_map");
    in.correspondences = fm->match(in.source, in.target, &fs, &ft, context);
    std::ostringstream d;
    d << "camel_gallop 01 → 03 (midpoint 02), shot + functional_map: " << in.correspondences.size() << " matches";
    in.description = d.str();
    return in;
  }
  throw std::invalid_argument("unknown input '" + name + "' (rigid, stretch, cat01, camel)");
}

void quality_row(const Input& in, const std::string& label, const std::string& deformer, const std::string& params,
                 int threads) {
  BasicContext context({}, 0, threads);
  double seconds = 0;
  std::vector<Points> frames;
  try {
    auto d = create<Deformer>(deformer, params);
    const auto t0 = std::chrono::steady_clock::now();
    const auto deformation = d->deform(in.source, in.target, in.correspondences, context);
    frames = deformation->trajectory(in.source.vertices, 11);
    seconds = bench::seconds_since(t0);
  } catch (const std::exception& e) {
    std::printf("  %-22s failed: %s\n", label.c_str(), e.what());
    return;
  }
  const double diag = bounding_box_diagonal(in.target.vertices);
  const auto end = bench::surface_distance(frames.back(), in.target.vertices);
  std::string vertex = "      -", mid = "      -        -";
  char buf[64];
  if (in.ground_truth) {
    const double e = (frames.back() - in.target.vertices).rowwise().norm().mean() / diag;
    std::snprintf(buf, sizeof buf, "%7.5f", e);
    vertex = buf;
  }
  if (in.midpoint) {
    const auto m = bench::surface_distance(frames[5], *in.midpoint);
    const double md = bounding_box_diagonal(*in.midpoint);
    std::snprintf(buf, sizeof buf, "%7.5f  %7.5f", m.chamfer / md, m.hausdorff / md);
    mid = buf;
  }
  const auto& metrics = context.metrics();
  const auto steps = metrics.find("train_steps");
  std::string steps_text = steps == metrics.end() ? "-" : std::to_string(int(steps->second));
  std::printf("  %-22s %6s  %7.5f  %7.5f  %s  %s  %8.5f  %7.1f\n", label.c_str(), steps_text.c_str(),
              end.chamfer / diag, end.hausdorff / diag, vertex.c_str(), mid.c_str(),
              bench::relative_area_std(in.source, frames), seconds);
  if (const auto skipped = metrics.find("skipped_steps"); skipped != metrics.end() && skipped->second > 0)
    std::printf("    (%d skipped steps)\n", int(skipped->second));
  std::fflush(stdout);
}

void run_quality(const Options& opt) {
  const std::string base =
      "{preset: cpu, steps: " + std::to_string(opt.steps) + ", threads: " + std::to_string(opt.threads);
  // id (--rows), label, deformer, params
  const std::vector<std::array<std::string, 4>> all = {
      {"full", "velocity_mlp full", "velocity_mlp", base + "}"},
      {"no_lo", "velocity_mlp w/o L_o", "velocity_mlp", base + ", chamfer_weight: 0}"},
      {"no_ln", "velocity_mlp w/o L_n", "velocity_mlp", base + ", normal_weight: 0}"},
      {"no_ls", "velocity_mlp w/o L_s", "velocity_mlp", base + ", stretching_weight: 0}"},
      {"init", "velocity_mlp init ARAP", "velocity_mlp", base + ", init: arap_interpolation}"},
      {"arap", "ceres_arap", "ceres_arap", "{}"},
      {"linear", "linear_interpolation", "linear_interpolation", "{}"}};
  std::vector<std::array<std::string, 3>> rows;
  for (const auto& id : opt.rows) {
    const auto it = std::find_if(all.begin(), all.end(), [&](const auto& r) { return r[0] == id; });
    if (it == all.end())
      throw std::invalid_argument("unknown row " + id + " (full, no_lo, no_ln, no_ls, init, arap, linear)");
    rows.push_back({(*it)[1], (*it)[2], (*it)[3]});
  }
  std::printf(
      "== velocity_mlp quality (cpu preset, %d steps, %d threads; distances / target bbox diagonal;\n"
      "   area std over 11 frames / mean area; mid = frame 5 of 11 vs the true midpoint)\n",
      opt.steps, opt.threads);
  const auto t_all = std::chrono::steady_clock::now();
  for (const auto& name : opt.inputs) {
    const Input in = make_input(name, opt);
    std::printf("\n %s: %s (%lld → %lld vertices)\n", in.name.c_str(), in.description.c_str(),
                static_cast<long long>(in.source.num_vertices()), static_cast<long long>(in.target.num_vertices()));
    std::printf("  %-22s %6s  %7s  %7s  %7s  %7s  %7s  %8s  %7s\n", "row", "steps", "end CD", "end HD", "vtx err",
                "mid CD", "mid HD", "area std", "wall s");
    for (const auto& [label, deformer, params] : rows) quality_row(in, label, deformer, params, opt.threads);
  }
  std::printf("\n  total %.0f s\n", bench::seconds_since(t_all));
}

int usage() {
  std::fprintf(
      stderr,
      "usage: twosq_bench_velocity --speed [--speed-steps-cpu N] [--speed-steps-paper N] (0 skips the preset)\n"
      "                            [--jacobian-batch J,... (0,64; 0: every row)] [--frequencies F,... (0,3)]\n"
      "                            [--no-whole-deform]\n"
      "       twosq_bench_velocity --quality [--steps N] [--inputs rigid,stretch,cat01,camel]\n"
      "                            [--rows full,no_lo,no_ln,no_ls,init,arap,linear]\n"
      "       common: [--threads T] [--data SHARED_DATA_DIR]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  Options opt;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw std::invalid_argument(a + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--speed")
        opt.speed = true;
      else if (a == "--quality")
        opt.quality = true;
      else if (a == "--steps")
        opt.steps = std::stoi(value());
      else if (a == "--threads")
        opt.threads = std::stoi(value());
      else if (a == "--speed-steps-cpu")
        opt.speed_steps_cpu = std::stoi(value());
      else if (a == "--speed-steps-paper")
        opt.speed_steps_paper = std::stoi(value());
      else if (a == "--no-whole-deform")
        opt.whole_deform = false;
      else if (a == "--jacobian-batch") {
        opt.jacobian_batches.clear();
        for (const auto& j : split(value())) opt.jacobian_batches.push_back(std::stoi(j));
      } else if (a == "--frequencies") {
        opt.frequencies.clear();
        for (const auto& f : split(value())) opt.frequencies.push_back(std::stoi(f));
      } else if (a == "--inputs")
        opt.inputs = split(value());
      else if (a == "--rows")
        opt.rows = split(value());
      else if (a == "--data")
        opt.data = value();
      else
        return usage();
    } catch (const std::exception& e) {
      std::fprintf(stderr, "%s\n", e.what());
      return usage();
    }
  }
  if (!opt.speed && !opt.quality) return usage();
  if (opt.data.empty()) opt.data = bench::data_root();
  if (opt.steps < 1 || opt.threads < 1 || opt.speed_steps_cpu < 0 || opt.speed_steps_paper < 0) return usage();
  for (const int j : opt.jacobian_batches)
    if (j < 0) return usage();
  for (const int f : opt.frequencies)
    if (f < 0 || f > 10) return usage();
  try {
    if (opt.speed) run_speed(opt);
    if (opt.speed && opt.whole_deform) run_whole_deform(opt);
    if (opt.speed && opt.quality) std::printf("\n");
    if (opt.quality) run_quality(opt);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "twosq_bench_velocity: %s\n", e.what());
    return 1;
  }
  return 0;
}
