#include "twosq/image3d/hunyuan.hpp"

#include <algorithm>
#include <cmath>

#include "twosq/error.hpp"

namespace twosq::image3d {

int flow_evaluations(const FlowSampling& s) {
  const int steps = std::max(0, s.steps - 1);
  return s.guidance_scale == 1.0 ? steps : 2 * steps;
}

std::vector<float> sample_flow(std::vector<float> x, const FlowSampling& s, const Velocity& velocity,
                               const std::function<void(int, int)>& on_step) {
  if (s.steps < 2) throw Error("sample_flow: needs at least 2 steps, got " + std::to_string(s.steps));
  const int n = s.steps;
  for (int i = 0; i + 1 < n; ++i) {
    const double tau = double(i) / (n - 1), next = double(i + 1) / (n - 1), dt = next - tau;
    std::vector<float> v = velocity(x, tau, true);
    if (s.guidance_scale != 1.0) {
      const std::vector<float> u = velocity(x, tau, false);
      for (std::size_t k = 0; k < v.size(); ++k) v[k] = float(u[k] + s.guidance_scale * (double(v[k]) - u[k]));
    }
    if (v.size() != x.size())
      throw Error("sample_flow: the velocity has " + std::to_string(v.size()) + " values, the latents " +
                  std::to_string(x.size()));
    for (std::size_t k = 0; k < x.size(); ++k) x[k] = float(x[k] + dt * v[k]);
    if (on_step) on_step(i + 1, n - 1);
  }
  return x;
}

std::vector<int> decoding_levels(const GridDecoding& d) {
  std::vector<int> levels{d.resolution};
  if (d.hierarchical)
    while (levels.back() % 2 == 0 && levels.back() / 2 >= d.min_resolution) levels.push_back(levels.back() / 2);
  std::reverse(levels.begin(), levels.end());
  return levels;
}

double decoding_bytes(const GridDecoding& d) {
  const double fine = std::pow(d.resolution + 1.0, 3);
  const double coarse = d.hierarchical ? std::pow(d.resolution / 2 + 1.0, 3) : 0.0;
  // Per finest node its logit and (coarse to fine) its refinement mark; the previous level's logits and band; one
  // chunk of points, ids and logits.
  return fine * (sizeof(float) + (d.hierarchical ? 1 : 0)) + coarse * (sizeof(float) + 1) +
         double(d.chunk) * (4 * sizeof(float) + sizeof(std::int64_t));
}

namespace {

using Mask3 = std::vector<std::uint8_t>;

/// 3×3×3 dilation of a binary grid of n³ nodes, in place (separable: one pass per axis, a line at a time).
void dilate(Mask3& m, int n) {
  const std::size_t stride[3] = {1, std::size_t(n), std::size_t(n) * n};
  std::vector<std::uint8_t> line(std::size_t(n) + 2, 0);
  for (int axis = 0; axis < 3; ++axis) {
    const std::size_t s = stride[axis];
    // The lines along `axis` start at the nodes whose coordinate along it is 0.
    for (int b = 0; b < n; ++b)
      for (int a = 0; a < n; ++a) {
        const std::size_t start = axis == 0   ? (std::size_t(b) * n + a) * n
                                  : axis == 1 ? std::size_t(b) * n * n + std::size_t(a)
                                              : std::size_t(b) * n + std::size_t(a);
        for (int c = 0; c < n; ++c) line[std::size_t(c) + 1] = m[start + std::size_t(c) * s];
        for (int c = 0; c < n; ++c)
          m[start + std::size_t(c) * s] = line[std::size_t(c)] | line[std::size_t(c) + 1] | line[std::size_t(c) + 2];
      }
  }
}

/// Decodes count nodes (node(q) is the id of the q-th) of an (r + 1)³ grid in chunks, writing into `values`.
template <class NodeId>
std::int64_t decode_nodes(std::size_t count, const NodeId& node, int r, double box, std::int64_t chunk,
                          const Logits& logits, std::vector<float>& values) {
  const int n = r + 1;
  const double step = 2 * box / r;
  std::vector<float> points, out;
  for (std::size_t start = 0; start < count; start += std::size_t(chunk)) {
    const std::size_t end = std::min(count, start + std::size_t(chunk));
    points.resize(3 * (end - start));
    out.assign(end - start, 0.f);
    for (std::size_t q = start; q < end; ++q) {
      const std::int64_t id = node(q);
      const int i = int(id % n), j = int(id / n % n), k = int(id / (std::int64_t(n) * n));
      float* p = &points[3 * (q - start)];
      p[0] = float(-box + step * i), p[1] = float(-box + step * j), p[2] = float(-box + step * k);
    }
    logits(points.data(), std::int64_t(end - start), out.data());
    for (std::size_t q = start; q < end; ++q) values[std::size_t(node(q))] = out[q - start];
  }
  return std::int64_t(count);
}

}  // namespace

DecodedGrid decode_grid(const GridDecoding& d, const Logits& logits, const std::function<void(int, int)>& on_level) {
  const std::vector<int> levels = decoding_levels(d);
  DecodedGrid out;
  out.dense_queries = std::int64_t(std::pow(d.resolution + 1.0, 3));
  std::vector<float> grid;
  int r_prev = 0;
  for (std::size_t l = 0; l < levels.size(); ++l) {
    const int r = levels[l], n = r + 1;
    const std::size_t nodes = std::size_t(n) * n * n;
    std::vector<float> next(nodes, 0.f);
    std::int64_t q = 0;
    if (l == 0) {
      q = decode_nodes(
          nodes, [](std::size_t p) { return std::int64_t(p); }, r, d.box, d.chunk, logits, next);
    } else {
      const int m = r_prev + 1;
      const bool last = l + 1 == levels.size();
      // The band at the previous level.
      Mask3 band(std::size_t(m) * m * m, 0);
      for (int k = 0; k < m; ++k)
        for (int j = 0; j < m; ++j)
          for (int i = 0; i < m; ++i) {
            const std::size_t p = (std::size_t(k) * m + j) * m + i;
            const double v = grid[p] - d.level;
            bool near = std::abs(v) < d.band;
            const int nb[6][3] = {{i - 1, j, k}, {i + 1, j, k}, {i, j - 1, k},
                                  {i, j + 1, k}, {i, j, k - 1}, {i, j, k + 1}};
            for (int q = 0; !near && q < 6; ++q) {
              const int a = nb[q][0], b = nb[q][1], c = nb[q][2];
              if (a < 0 || b < 0 || c < 0 || a >= m || b >= m || c >= m) continue;
              near = ((grid[(std::size_t(c) * m + b) * m + a] - d.level) > 0) != (v > 0);
            }
            band[p] = near;
          }
      if (!last) dilate(band, m);
      Mask3 mark(nodes, 0);
      for (int k = 0; k < m; ++k)
        for (int j = 0; j < m; ++j)
          for (int i = 0; i < m; ++i)
            if (band[(std::size_t(k) * m + j) * m + i]) mark[(std::size_t(2 * k) * n + 2 * j) * n + 2 * i] = 1;
      for (int pass = 0; pass < (last ? 2 : 1); ++pass) dilate(mark, n);
      // Every node: decoded when marked (streamed to the decoder a chunk at a time), else the previous level's
      // trilinear value.
      std::vector<std::int64_t> todo;
      todo.reserve(std::size_t(std::min<std::int64_t>(d.chunk, std::int64_t(nodes))));
      auto flush = [&] {
        q += decode_nodes(
            todo.size(), [&](std::size_t t) { return todo[t]; }, r, d.box, d.chunk, logits, next);
        todo.clear();
      };
      for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
          for (int i = 0; i < n; ++i) {
            const std::size_t p = (std::size_t(k) * n + j) * n + i;
            if (mark[p]) {
              todo.push_back(std::int64_t(p));
              if (std::int64_t(todo.size()) == d.chunk) flush();
              continue;
            }
            const int i0 = std::min(i / 2, m - 2), j0 = std::min(j / 2, m - 2), k0 = std::min(k / 2, m - 2);
            const double fx = 0.5 * i - i0, fy = 0.5 * j - j0, fz = 0.5 * k - k0;
            double v = 0;
            for (int c = 0; c < 8; ++c) {
              const int a = c & 1, b = (c >> 1) & 1, e = (c >> 2) & 1;
              const double w = (a ? fx : 1 - fx) * (b ? fy : 1 - fy) * (e ? fz : 1 - fz);
              if (w != 0) v += w * grid[(std::size_t(k0 + e) * m + (j0 + b)) * m + (i0 + a)];
            }
            next[p] = float(v);
          }
      flush();
    }
    out.queries += q;
    out.queries_per_level.push_back(q);
    grid.swap(next);
    r_prev = r;
    if (on_level) on_level(int(l) + 1, int(levels.size()));
  }
  const int n = d.resolution + 1;
  out.volume.nx = out.volume.ny = out.volume.nz = n;
  out.volume.spacing = 2 * d.box / d.resolution;
  out.volume.origin = Eigen::Vector3d::Constant(-d.box);
  out.volume.values = std::move(grid);
  return out;
}

}  // namespace twosq::image3d
