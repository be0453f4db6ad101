// Fidelity of the in-betweens: deformers against a real animation's true in-between frames.
//
//   twosq_bench_fidelity [--gaps 4,6] [--matches true,estimated] [--methods a,b,...] [--every K]
//                        [--steps N] [--velocity-params "k: v, ..."] [--no-camel] [--threads T] [--seed S (0)]
//                        [--data DIR]
//
// The flamingo wing-flap (flamingo_fly_morph/: 14 frames, one connectivity) is deformed from frame k to frame
// k + m for every k (m: each of --gaps), and every frame in between (k + j at t = j / m) is compared with the
// deformation at that t: Chamfer (½ of the two mean nearest-vertex distances) and Hausdorff distance of the
// vertex sets, the mean vertex error (the vertices correspond in every frame), and the midpoint's vertex error
// (t = ½, or the nearest in-between) and the end frame's (t = 1 against frame k + m), all relative to the true frame's
// bounding-box diagonal; area σ: the standard deviation of the surface area over the m + 1 frames of the deformation
// divided by their mean, beside the truth's. Correspondences: the true ones (identity) or estimated by shot +
// functional_map (default parameters). Rows (--methods): linear = linear_interpolation; arap = ceres_arap (default:
// arap_interpolation); arap_path = ceres_arap with in_betweens: target_path (the previous default); velocity /
// velocity_no_ls = velocity_mlp (cpu preset, --steps) with the full loss, without L_s, and started from the ARAP
// interpolation (init: arap_interpolation, beyond the paper). --every K: only the pairs with k % K = 0 (velocity_mlp's
// training takes minutes per pair).
// Then (unless --no-camel) the camel gallop: frame i → i + 2 (remeshed independently, estimated correspondences),
// the midpoint's Chamfer and Hausdorff distance to frame i + 1 and the area σ over 11 frames.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/harness.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::create;

namespace {

struct Options {
  std::vector<int> gaps = {4, 6};
  std::vector<std::string> matches = {"true", "estimated"};
  std::vector<std::string> methods = {"linear", "arap", "arap_path", "velocity", "velocity_no_ls"};
  int every = 1, steps = 2000, threads = 1;
  std::uint64_t seed = 0;  ///< the runs' seed (velocity_mlp: the network's initialisation and the batches)
  std::string velocity_params;
  bool camel = true;  ///< more velocity_mlp parameters, "a: 1, b: 2"
  fs::path data;      ///< empty: bench::data_root()
};

struct Method {
  std::string id, deformer, params;
};

std::vector<Method> methods(const Options& o) {
  const std::string velocity = "preset: cpu, steps: " + std::to_string(o.steps) +
                               ", threads: " + std::to_string(o.threads) +
                               (o.velocity_params.empty() ? "" : ", " + o.velocity_params);
  return {{"linear", "linear_interpolation", "{}"},
          {"arap", "ceres_arap", "{}"},
          {"arap_path", "ceres_arap", "{in_betweens: target_path}"},
          {"velocity", "velocity_mlp", "{" + velocity + "}"},
          {"velocity_no_ls", "velocity_mlp", "{" + velocity + ", stretching_weight: 0}"},
          {"velocity_init", "velocity_mlp", "{" + velocity + ", init: arap_interpolation}"}};
}

/// Sums over in-betweens (and pairs) of the figures of one row.
struct Tally {
  double chamfer = 0, hausdorff = 0, vertex = 0;
  int inbetweens = 0;
  double midpoint = 0, end = 0, area_sigma = 0, truth_sigma = 0, seconds = 0;
  int pairs = 0;
};

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

int usage(const std::string& message) {
  if (!message.empty()) std::fprintf(stderr, "twosq_bench_fidelity: %s\n", message.c_str());
  std::fprintf(
      stderr,
      "usage: twosq_bench_fidelity [--gaps 4,6] [--matches true,estimated] [--methods "
      "linear,arap,arap_path,velocity,velocity_no_ls,velocity_init] [--every K (1)] [--steps N (2000)] [--no-camel] "
      "[--velocity-params \"k: v, ...\"] [--threads T] [--seed S (0)] [--data SHARED_DATA_DIR]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string arg = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw std::invalid_argument(arg + " needs a value");
        return argv[++i];
      };
      if (arg == "--gaps") {
        o.gaps.clear();
        for (const auto& g : split(value())) o.gaps.push_back(std::stoi(g));
      } else if (arg == "--matches") {
        o.matches = split(value());
      } else if (arg == "--methods") {
        o.methods = split(value());
      } else if (arg == "--every") {
        o.every = std::max(1, std::stoi(value()));
      } else if (arg == "--no-camel") {
        o.camel = false;
      } else if (arg == "--velocity-params") {
        o.velocity_params = value();
      } else if (arg == "--steps") {
        o.steps = std::stoi(value());
      } else if (arg == "--threads") {
        o.threads = std::stoi(value());
      } else if (arg == "--seed") {
        o.seed = std::stoull(value());
      } else if (arg == "--data") {
        o.data = value();
      } else {
        return usage(arg == "--help" ? "" : "unknown argument " + arg);
      }
    }
  } catch (const std::exception& e) {
    return usage(e.what());
  }

  if (o.data.empty()) o.data = bench::data_root();
  const fs::path dir = o.data / "flamingo_fly_morph";
  std::vector<Mesh> frames;
  for (int k = 0;; ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "flamingo_%02d.obj", k);
    if (!fs::exists(dir / name)) break;
    frames.push_back(read_mesh(dir / name));
    frames.back().name = name;
    frames.back().normals = vertex_normals(frames.back());
  }
  if (frames.size() < 3) {
    std::fprintf(stderr, "twosq_bench_fidelity: no flamingo frames under %s\n", dir.c_str());
    return 1;
  }
  std::printf(
      "== in-between fidelity on the flamingo wing-flap (%zu frames, %lld vertices); distances / the true\n"
      "   frame's bbox diagonal, means over the in-betweens of every pair k -> k+m; area sigma over m+1 frames\n",
      frames.size(), static_cast<long long>(frames[0].num_vertices()));

  std::map<std::string, Correspondences> estimated;  // per keyframe pair "k,l"
  auto correspondences = [&](int a, int b, const std::string& kind) -> Correspondences {
    if (kind == "true") return twosq::testing::identity_correspondences(frames[std::size_t(a)].num_vertices());
    const std::string key = std::to_string(a) + "," + std::to_string(b);
    if (auto it = estimated.find(key); it != estimated.end()) return it->second;
    BasicContext context({}, o.seed, o.threads);
    auto shot = create<Descriptor>("shot");
    const Features fa = shot->describe(frames[std::size_t(a)], context),
                   fb = shot->describe(frames[std::size_t(b)], context);
    return estimated[key] = create<Matcher>("functional_map")
                                ->match(frames[std::size_t(a)], frames[std::size_t(b)], &fa, &fb, context);
  };

  const auto all = methods(o);
  const auto t_all = std::chrono::steady_clock::now();
  for (int m : o.gaps) {
    for (const auto& kind : o.matches) {
      std::printf("\n k -> k+%d, %s correspondences\n", m, kind.c_str());
      std::printf("  %-15s %5s  %9s  %7s  %7s  %8s  %8s  %8s  %8s  %7s\n", "row", "pairs", "CD", "HD", "vtx err",
                  "mid vtx", "end vtx", "area sig", "truth sig", "s/pair");
      double mean_match_error = 0;
      int matched_pairs = 0;
      for (const auto& id : o.methods) {
        const Method* method = nullptr;
        for (const auto& candidate : all)
          if (candidate.id == id) method = &candidate;
        if (!method) return usage("unknown method " + id);
        Tally tally;
        for (int k = 0; k + m < int(frames.size()); ++k) {
          if (k % o.every != 0) continue;
          const Mesh& s0 = frames[std::size_t(k)];
          const Mesh& s1 = frames[std::size_t(k + m)];
          const Correspondences c = correspondences(k, k + m, kind);
          if (id == o.methods.front() && kind != "true") {
            const double diag = bounding_box_diagonal(s1.vertices);
            double e = 0;
            for (Index r = 0; r < c.size(); ++r)
              e += (s1.vertices.row(c.target[r]) - s1.vertices.row(c.source[r])).norm() / diag;
            mean_match_error += e / double(c.size()), ++matched_pairs;
          }
          BasicContext context({}, o.seed, o.threads);
          const auto t0 = std::chrono::steady_clock::now();
          const auto deformation = create<Deformer>(method->deformer, method->params)->deform(s0, s1, c, context);
          std::vector<Points> sequence;
          for (int j = 0; j <= m; ++j) sequence.push_back(deformation->positions(s0.vertices, double(j) / m));
          tally.seconds += bench::seconds_since(t0);
          std::vector<Points> truth;
          for (int j = 0; j <= m; ++j) truth.push_back(frames[std::size_t(k + j)].vertices);
          for (int j = 1; j < m; ++j) {
            const double diag = bounding_box_diagonal(truth[std::size_t(j)]);
            const auto d = bench::surface_distance(sequence[std::size_t(j)], truth[std::size_t(j)]);
            const double v = (sequence[std::size_t(j)] - truth[std::size_t(j)]).rowwise().norm().mean() / diag;
            tally.chamfer += d.chamfer / diag, tally.hausdorff += d.hausdorff / diag, tally.vertex += v;
            ++tally.inbetweens;
            if (j == m / 2) tally.midpoint += v;
          }
          tally.end += (sequence.back() - truth.back()).rowwise().norm().mean() / bounding_box_diagonal(truth.back());
          tally.area_sigma += bench::relative_area_std(s0, sequence);
          tally.truth_sigma += bench::relative_area_std(s0, truth);
          ++tally.pairs;
        }
        if (tally.pairs == 0) continue;
        const double n = tally.inbetweens, p = tally.pairs;
        std::printf("  %-15s %5d  %9.3e  %7.4f  %7.4f  %8.4f  %8.4f  %8.4f  %8.4f  %7.2f\n", id.c_str(), tally.pairs,
                    tally.chamfer / n, tally.hausdorff / n, tally.vertex / n, tally.midpoint / p, tally.end / p,
                    tally.area_sigma / p, tally.truth_sigma / p, tally.seconds / p);
        std::fflush(stdout);
      }
      if (matched_pairs > 0)
        std::printf("  (estimated matches: mean distance of the matched vertex to the true one %.4f of the diagonal)\n",
                    mean_match_error / matched_pairs);
    }
  }

  // The camel gallop: frames remeshed independently, so no vertex ground truth; frame i → i + 2 with estimated
  // correspondences, the midpoint against frame i + 1 by Chamfer and Hausdorff distance.
  if (o.camel) {
    const fs::path camel = o.data / "camel_gallop";
    std::vector<Mesh> gallop;
    for (int k = 1; k <= 10; ++k) {
      char name[40];
      std::snprintf(name, sizeof name, "camel-gallop-%02d.off", k);
      if (!fs::exists(camel / name)) break;
      gallop.push_back(read_mesh(camel / name));
      gallop.back().name = name;
      gallop.back().normals = vertex_normals(gallop.back());
    }
    std::printf(
        "\n camel gallop i -> i+2 (%zu frames, ~%lld vertices, remeshed per frame), shot + functional_map "
        "correspondences; the midpoint vs frame i+1\n",
        gallop.size(), gallop.empty() ? 0LL : static_cast<long long>(gallop[0].num_vertices()));
    std::printf("  %-15s %5s  %9s  %7s  %8s  %7s\n", "row", "pairs", "mid CD", "mid HD", "area sig", "s/pair");
    std::vector<Correspondences> matches;
    for (std::size_t i = 0; i + 2 < gallop.size(); ++i) {
      BasicContext context({}, o.seed, o.threads);
      auto shot = create<Descriptor>("shot");
      const Features fa = shot->describe(gallop[i], context), fb = shot->describe(gallop[i + 2], context);
      matches.push_back(create<Matcher>("functional_map")->match(gallop[i], gallop[i + 2], &fa, &fb, context));
    }
    for (const auto& id : o.methods) {
      const Method* method = nullptr;
      for (const auto& candidate : all)
        if (candidate.id == id) method = &candidate;
      double chamfer = 0, hausdorff = 0, sigma = 0, seconds = 0;
      int pairs = 0;
      for (std::size_t i = 0; i < matches.size(); ++i) {
        if (i % std::size_t(o.every) != 0) continue;
        BasicContext context({}, o.seed, o.threads);
        const auto t0 = std::chrono::steady_clock::now();
        const auto deformation =
            create<Deformer>(method->deformer, method->params)->deform(gallop[i], gallop[i + 2], matches[i], context);
        std::vector<Points> sequence;
        for (int j = 0; j <= 10; ++j) sequence.push_back(deformation->positions(gallop[i].vertices, j / 10.0));
        seconds += bench::seconds_since(t0);
        const double diag = bounding_box_diagonal(gallop[i + 1].vertices);
        const auto d = bench::surface_distance(sequence[5], gallop[i + 1].vertices);
        chamfer += d.chamfer / diag, hausdorff += d.hausdorff / diag;
        sigma += bench::relative_area_std(gallop[i], sequence);
        ++pairs;
      }
      if (pairs > 0)
        std::printf("  %-15s %5d  %9.3e  %7.4f  %8.4f  %7.2f\n", id.c_str(), pairs, chamfer / pairs, hausdorff / pairs,
                    sigma / pairs, seconds / pairs);
      std::fflush(stdout);
    }
  }
  std::printf("\n  total %.0f s\n", bench::seconds_since(t_all));
  return 0;
}
