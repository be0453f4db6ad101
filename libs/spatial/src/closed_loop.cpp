#include "twosq/spatial/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <queue>
#include <string>

#include "twosq/error.hpp"
#include "twosq/format.hpp"

namespace twosq {

namespace {

using Graph = std::vector<std::vector<std::pair<int, double>>>;

Graph edge_graph(const Mesh& mesh) {
  Graph graph(std::size_t(mesh.num_vertices()));
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    for (int j = 0; j < 3; ++j) {
      const int u = mesh.triangles(f, j), v = mesh.triangles(f, (j + 1) % 3);
      const double len = (mesh.vertices.row(u) - mesh.vertices.row(v)).norm();
      graph[std::size_t(u)].emplace_back(v, len);
      graph[std::size_t(v)].emplace_back(u, len);
    }
  return graph;
}

// Shortest path along edges from `from` to `to`, searched no further than `limit` (+inf beyond it).
double edge_distance(const Graph& graph, std::vector<double>& dist, int from, int to, double limit) {
  if (from == to) return 0;
  std::vector<int> touched;  // for a sparse reset of `dist`
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> heap;
  dist[std::size_t(from)] = 0;
  touched.push_back(from);
  heap.emplace(0.0, from);
  double result = INFINITY;
  while (!heap.empty()) {
    const auto [d, v] = heap.top();
    heap.pop();
    if (d > dist[std::size_t(v)]) continue;
    if (v == to) {
      result = d;
      break;
    }
    for (const auto& [w, len] : graph[std::size_t(v)]) {
      const double nd = d + len;
      if (nd <= limit && nd < dist[std::size_t(w)]) {
        dist[std::size_t(w)] = nd;
        touched.push_back(w);
        heap.emplace(nd, w);
      }
    }
  }
  for (int v : touched) dist[std::size_t(v)] = INFINITY;
  return result;
}

void check_map(const std::vector<int>& map, Index size, Index range, const char* name) {
  if (Index(map.size()) != size)
    throw InputError(std::string("closed-loop check: the ") + name + " map has " + std::to_string(map.size()) +
                     " entries, expected " + std::to_string(size));
  for (std::size_t i = 0; i < map.size(); ++i)
    if (map[i] < -1 || map[i] >= range)
      throw InputError(std::string("closed-loop check: the ") + name + " map sends vertex " + std::to_string(i) +
                       " to " + std::to_string(map[i]) + ", outside [0, " + std::to_string(range) + ") (−1: no match)");
}

}  // namespace

ClosedLoopResult closed_loop_check(const Mesh& source, const Mesh& target, const std::vector<int>& forward,
                                   const std::vector<int>& backward, const ClosedLoopOptions& options) {
  const Index n = source.num_vertices();
  check_map(forward, n, target.num_vertices(), "forward");
  check_map(backward, target.num_vertices(), n, "backward");
  const double delta = options.threshold;
  const bool edges = options.distance == LoopDistance::geodesic;
  Graph graph;
  std::vector<double> dist;
  if (edges) {
    graph = edge_graph(source);
    dist.assign(std::size_t(n), INFINITY);
  }
  ClosedLoopResult r;
  r.loop_distance.resize(n);
  r.delta = delta;
  for (Index x = 0; x < n; ++x) {
    const int there = forward[std::size_t(x)];
    const int back = there < 0 ? -1 : backward[std::size_t(there)];
    if (back < 0)
      r.loop_distance[x] = INFINITY;  // no match, or its target has none: no loop
    else
      r.loop_distance[x] = edges ? edge_distance(graph, dist, int(x), back, delta)
                                 : (source.vertices.row(x) - source.vertices.row(back)).norm();
  }
  // max D over the vertices whose loop distance is known (the edge search stops at δ, so there it is the
  // worst loop within δ).
  r.min_loop_distance = n ? r.loop_distance.minCoeff() : INFINITY;
  for (Index x = 0; x < n; ++x)
    if (std::isfinite(r.loop_distance[x])) r.max_loop_distance = std::max(r.max_loop_distance, r.loop_distance[x]);

  std::vector<int> src, dst;
  std::vector<float> conf;
  for (Index x = 0; x < n; ++x) {
    const double d = r.loop_distance[x];
    if (!(d < delta) || (options.mutual && d != 0)) continue;
    const double c = r.max_loop_distance > 0 ? (delta - d) / r.max_loop_distance : 1.0;
    src.push_back(int(x));
    dst.push_back(forward[std::size_t(x)]);
    conf.push_back(float(std::clamp(c, 0.0, 1.0)));
  }
  r.correspondences.source = Eigen::Map<Eigen::VectorXi>(src.data(), Index(src.size()));
  r.correspondences.target = Eigen::Map<Eigen::VectorXi>(dst.data(), Index(dst.size()));
  r.correspondences.confidence = Eigen::Map<Eigen::VectorXf>(conf.data(), Index(conf.size()));
  return r;
}

ClosedLoopOptions ClosedLoopParams::on(const Mesh& source, bool mutual) const {
  return {threshold * unit_length(source, unit, "closed-loop check"), distance, mutual};
}

InputError no_survivors_error(std::string_view who, const ClosedLoopParams& params, const ClosedLoopResult& result,
                              std::string_view hint) {
  return InputError(
      std::string(who) +
      ": no correspondence survived the closed-loop check (δ = " + length_text(params.threshold, params.unit) + " = " +
      format_number(result.delta, 4) + "; the smallest loop distance is " +
      (std::isfinite(result.min_loop_distance) ? format_number(result.min_loop_distance, 4) : std::string("beyond δ")) +
      "); loosen 'closed_loop_threshold'" + std::string(hint));
}

}  // namespace twosq
