// twosq_bench_image_to_3d: the occupancy decoding of onnx_image_to_3d on an analytic decoder (a sphere's
// logits, 10 × (r − |p − c|), as the test models encode it): coarse-to-fine against dense at resolutions 256 and
// 384 (queries, seconds, peak memory), then the iso-surface: VTK's FlyingEdges3D against OpenVDB's volumeToMesh
// on the same grid (seconds, vertices, distance of the vertices to the sphere).
//
// usage: twosq_bench_image_to_3d [--resolutions 256,384] [--chunk 8000] [--onnx-query FILE]
//        --onnx-query: decode through an ONNX query graph (state [1, 8], points [1, N, 3] -> logits [1, N]) on ONNX
//        Runtime instead of the C++ function, e.g. build/test_models/i3d_query_sphere.onnx (the same sphere)
#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>
#include <openvdb/tools/VolumeToMesh.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "twosq/image3d/hunyuan.hpp"
#include "twosq/image3d/meshing.hpp"
#include "twosq/onnx/onnx.hpp"

using namespace twosq;
using namespace twosq::image3d;
using twosq::bench::peak_rss_mb;
using twosq::bench::reset_peak_rss;
using twosq::bench::seconds_since;

namespace {

constexpr double kCx = 0.1, kCy = -0.05, kCz = 0.02, kR = 0.6;

void sphere_logits(const float* p, std::int64_t n, float* out) {
  for (std::int64_t i = 0; i < n; ++i) {
    const double x = p[3 * i] - kCx, y = p[3 * i + 1] - kCy, z = p[3 * i + 2] - kCz;
    out[i] = float(10 * (kR - std::sqrt(x * x + y * y + z * z)));
  }
}

double sphere_error(const Points& v) {
  double e = 0;
  for (Index i = 0; i < v.rows(); ++i)
    e = std::max(e, std::abs((v.row(i) - Eigen::RowVector3d(kCx, kCy, kCz)).norm() - kR));
  return e;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> resolutions{256, 384};
  std::int64_t chunk = 8000;
  std::string onnx_query;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--resolutions") {
      resolutions.clear();
      std::stringstream s(argv[i + 1]);
      for (std::string item; std::getline(s, item, ',');) resolutions.push_back(std::stoi(item));
    } else if (a == "--chunk") {
      chunk = std::stoll(argv[i + 1]);
    } else if (a == "--onnx-query") {
      onnx_query = argv[i + 1];
    } else {
      std::fprintf(stderr,
                   "usage: twosq_bench_image_to_3d [--resolutions 256,384] [--chunk 8000] [--onnx-query FILE]\n");
      return 2;
    }
  }
  openvdb::initialize();
  Logits logits = sphere_logits;
  std::unique_ptr<onnx::Graph> graph;
  onnx::Tensor state, points;
  if (!onnx_query.empty()) {
    onnx::SessionOptions so;
    so.intra_op_threads = 2;
    graph = std::make_unique<onnx::Graph>(onnx_query, so, onnx_query);
    state.shape = {1, 8};
    state.values = {float(kCx), float(kCy), float(kCz), float(kR), 0, 0, 0, 0};
    logits = [&](const float* p, std::int64_t n, float* out) {
      points.shape = {1, n, 3};
      points.values.assign(p, p + 3 * n);
      const onnx::Tensor t = graph->run({{"state", &state}, {"points", &points}}, {"logits"}).at(0);
      std::copy(t.values.begin(), t.values.end(), out);
    };
  }
  std::printf("Occupancy decoding of an analytic sphere (r = %.2f) on [-1.01, 1.01]^3, chunks of %lld points, %s\n", kR,
              static_cast<long long>(chunk),
              onnx_query.empty() ? "C++ decoder" : ("ONNX Runtime decoder " + onnx_query).c_str());
  std::printf("%-6s %-13s %14s %9s %9s %10s %12s\n", "res", "decoding", "queries", "share", "seconds", "peak MiB",
              "levels");
  for (const int res : resolutions) {
    for (const bool hierarchical : {true, false}) {
      GridDecoding d;
      d.resolution = res, d.chunk = chunk, d.hierarchical = hierarchical;
      reset_peak_rss();
      const double before = peak_rss_mb();
      const auto t0 = std::chrono::steady_clock::now();
      DecodedGrid g = decode_grid(d, logits);
      const double seconds = seconds_since(t0), peak = peak_rss_mb();
      std::string levels;
      for (const int l : decoding_levels(d)) {
        if (!levels.empty()) levels.push_back(',');
        levels.append(std::to_string(l));
      }
      std::printf("%-6d %-13s %14lld %8.2f%% %9.2f %10.0f %12s\n", res, hierarchical ? "coarse-to-fine" : "dense",
                  static_cast<long long>(g.queries), 100.0 * double(g.queries) / double(g.dense_queries), seconds,
                  peak - before, levels.c_str());
      if (!hierarchical) continue;

      // The iso-surface of the same grid, both ways.
      const auto t1 = std::chrono::steady_clock::now();
      const Mesh fe = iso_surface(g.volume, 0.0);
      const double fe_seconds = seconds_since(t1);
      const auto t2 = std::chrono::steady_clock::now();
      openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(1e4f);  // background: far outside
      {
        const int n = g.volume.nx;
        // OpenVDB's level sets are negative inside: the negated logits.
        openvdb::tools::Dense<float, openvdb::tools::LayoutXYZ> dense(
            openvdb::CoordBBox(openvdb::Coord(0), openvdb::Coord(n - 1)));
        for (int k = 0; k < n; ++k)
          for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) dense.setValue(i, j, k, -g.volume.values[g.volume.index(i, j, k)]);
        openvdb::tools::copyFromDense(dense, *grid, 0.f);
      }
      const double convert_seconds = seconds_since(t2);
      std::vector<openvdb::Vec3s> points;
      std::vector<openvdb::Vec3I> triangles;
      std::vector<openvdb::Vec4I> quads;
      const auto t3 = std::chrono::steady_clock::now();
      openvdb::tools::volumeToMesh(*grid, points, triangles, quads, 0.0, 0.0, true);
      const double vdb_seconds = seconds_since(t3);
      Points vdb(Index(points.size()), 3);
      for (std::size_t p = 0; p < points.size(); ++p)
        vdb.row(Index(p)) << g.volume.origin.x() + g.volume.spacing * points[p].x(),
            g.volume.origin.y() + g.volume.spacing * points[p].y(),
            g.volume.origin.z() + g.volume.spacing * points[p].z();
      const double cell = g.volume.spacing;
      std::printf(
          "  iso-surface at %d: VTK FlyingEdges3D %.3f s, %lld vertices, %lld triangles, max |d - r| %.4f "
          "cells; OpenVDB volumeToMesh %.3f s (+ %.3f s dense -> VDB), %zu vertices, %zu quads + %zu "
          "triangles, max |d - r| %.4f cells\n",
          res, fe_seconds, static_cast<long long>(fe.num_vertices()), static_cast<long long>(fe.num_triangles()),
          sphere_error(fe.vertices) / cell, vdb_seconds, convert_seconds, points.size(), quads.size(), triangles.size(),
          sphere_error(vdb) / cell);
    }
  }
  return 0;
}
