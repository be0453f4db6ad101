// diff3f_onnx speed and memory on one mesh: rendering, unprojection and the network's share, per call and per
// mesh, and peak memory; optionally what tiling several views into one network input does to the features.
//
//   twosq_bench_diff3f [MESH] [--card CARD] [--views E] [--resolution R] [--threads T] [--unprojection U]
//                      [--compare-tiling]
//
// MESH defaults to TOSCA's cat0 (5000 vertices, 9996 faces), CARD to configs/models/isnet_medium.yaml (fetch the
// network with `scripts/install-deps --models`), E to 10 (Diff3F's 10 × 10 views), R to 512.
// --compare-tiling runs the same views once more with one view per network call (each view resampled to the
// input) and prints how far the per-vertex features move: the mean and the smallest cosine similarity.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <thread>

#include "bench_common.hpp"
#include "twosq/error.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/harness.hpp"

namespace fs = std::filesystem;
using namespace twosq;

namespace {

struct Run {
  Features features;
  std::map<std::string, double> metrics;
  double seconds = 0, peak_mb = 0;
};

Run describe(const Mesh& mesh, const std::string& params, int threads) {
  Run r;
  auto d = testing::create<Descriptor>("diff3f_onnx", params);
  BasicContext context({}, 0, threads);
  bench::reset_peak_rss();
  const auto t0 = std::chrono::steady_clock::now();
  r.features = d->describe(mesh, context);
  r.seconds = bench::seconds_since(t0);
  r.peak_mb = bench::peak_rss_mb();
  r.metrics = context.metrics();
  return r;
}

void print(const char* label, const Run& r) {
  const auto m = [&](const char* k) { return r.metrics.count(k) ? r.metrics.at(k) : NAN; };
  const double calls = m("network_calls");
  std::printf(
      "  %-9s %3.0f views, %3.0f calls (%g per call), %4.0f-D: render %.2f s + unproject %.2f s = %.2f s "
      "without the network; network %.1f s (%.2f s per call); whole describe %.1f s; peak RSS %.0f MiB\n",
      label, m("views"), calls, m("views_per_call"), m("feature_dimension"), m("render_seconds"),
      m("unproject_seconds"), m("render_seconds") + m("unproject_seconds"), m("network_seconds"),
      m("network_seconds") / calls, r.seconds, r.peak_mb);
  std::printf("  %-9s %.0f of %zu vertices seen, %.0f filled; %.0f foreground pixels\n", "", m("seen_vertices"),
              std::size_t(r.features.size()), m("filled_vertices"), m("foreground_pixels"));
}

int usage(const char* message) {
  if (message) std::fprintf(stderr, "twosq_bench_diff3f: %s\n", message);
  std::fprintf(stderr,
               "usage: twosq_bench_diff3f [MESH] [--card CARD] [--views E] [--resolution R] [--threads T] "
               "[--unprojection barycentric|ball_query] [--compare-tiling]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IOLBF, 0);
  fs::path mesh_file;  // empty: TOSCA's cat0 under bench::data_root()
  fs::path card = fs::path(TWOSQ_SOURCE_DIR) / "configs" / "models" / "isnet_medium.yaml";
  int views = 10, resolution = 512, threads = int(std::clamp(std::thread::hardware_concurrency(), 1u, 64u));
  std::string unprojection = "barycentric";
  bool compare = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--compare-tiling") {
      compare = true;
    } else if (arg == "--card" || arg == "--views" || arg == "--resolution" || arg == "--threads" ||
               arg == "--unprojection") {
      if (i + 1 >= argc) return usage((arg + " needs a value").c_str());
      const std::string v = argv[++i];
      if (arg == "--card")
        card = v;
      else if (arg == "--unprojection")
        unprojection = v;
      else if (const int n = std::atoi(v.c_str()); n < 1)
        return usage((arg + " needs a positive integer").c_str());
      else
        (arg == "--views" ? views : arg == "--resolution" ? resolution : threads) = n;
    } else if (arg == "-h" || arg == "--help") {
      usage(nullptr);
      return 0;
    } else if (!arg.empty() && arg[0] == '-') {
      return usage(("unknown option " + arg).c_str());
    } else {
      mesh_file = arg;
    }
  }
  try {
    if (mesh_file.empty()) mesh_file = bench::data_root() / "TOSCA_r5k_isometric" / "cat0.off";
    Mesh mesh = read_mesh(mesh_file);
    mesh.name = mesh_file.filename().string();
    std::printf("twosq_bench_diff3f: %s (%lld vertices, %lld faces), %s, %d x %d views at %d px, %d threads\n",
                mesh_file.c_str(), static_cast<long long>(mesh.num_vertices()),
                static_cast<long long>(mesh.num_triangles()), card.c_str(), views, views, resolution, threads);
    const std::string params = "{model: " + card.string() + ", elevations: " + std::to_string(views) +
                               ", azimuths: " + std::to_string(views) + ", resolution: " + std::to_string(resolution) +
                               ", unprojection: " + unprojection;
    const Run tiled = describe(mesh, params + "}", threads);
    print("tiled", tiled);
    if (compare) {
      const Run single = describe(mesh, params + ", tile: false}", threads);
      print("untiled", single);
      double sum = 0, lowest = 1;
      for (Index i = 0; i < mesh.num_vertices(); ++i) {
        const double c = double(tiled.features.values.row(i).dot(single.features.values.row(i))) /
                         (double(tiled.features.values.row(i).norm()) * single.features.values.row(i).norm() + 1e-30);
        sum += c, lowest = std::min(lowest, c);
      }
      std::printf(
          "  tiled vs one view per call: cosine similarity of the vertex features mean %.4f, smallest %.4f; "
          "network time %.2fx\n",
          sum / double(mesh.num_vertices()), lowest,
          tiled.metrics.at("network_seconds") / single.metrics.at("network_seconds"));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "twosq_bench_diff3f: %s\n", e.what());
    return 1;
  }
  return 0;
}
