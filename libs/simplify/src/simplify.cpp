#include "twosq/simplify/simplify.hpp"

#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>
#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModAspectRatioT.hh>
#include <OpenMesh/Tools/Decimater/ModEdgeLengthT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>
#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <limits>
#include <list>
#include <mutex>
#include <queue>
#include <string>

#include "twosq/error.hpp"
#include "twosq/resources.hpp"

namespace twosq::simplify {

namespace {

using Vec3 = Eigen::Vector3d;

// Closest point of triangle (a, b, c) to p as barycentric weights (Ericson, Real-Time Collision Detection, 5.1.5).
std::array<double, 3> closest_barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return {1, 0, 0};
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return {0, 1, 0};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {1 - v, v, 0};
  }
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return {0, 0, 1};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {1 - w, 0, w};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {0, 1 - w, w};
  }
  const double denom = va + vb + vc;
  if (!(denom > 0)) return {1, 0, 0};  // a degenerate triangle: its first corner
  const double v = vb / denom, w = vc / denom;
  return {1 - v - w, v, w};
}

// Double precision: the quadrics of a 100k-vertex scan's nearly flat triangles lose their order in float.
struct Traits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
};
using OM = OpenMesh::TriMesh_ArrayKernelT<Traits>;

Simplified collect(const OM& om, Index input_vertices, int refused) {
  Simplified out;
  out.refused_triangles = refused;
  std::vector<int> id(std::size_t(input_vertices), -1);  // input id → simplified id
  Index faces = 0;
  for (const auto f : om.faces()) {
    (void)f;
    ++faces;
  }
  out.mesh.triangles.resize(faces, 3);
  Index row = 0;
  for (const auto f : om.faces()) {
    int c = 0;
    for (const auto v : om.fv_range(f)) {
      int& slot = id[std::size_t(v.idx())];
      if (slot < 0) slot = int(out.original.size()), out.original.push_back(v.idx());
      out.mesh.triangles(row, c++) = slot;
    }
    ++row;
  }
  out.mesh.vertices.resize(Index(out.original.size()), 3);
  for (std::size_t i = 0; i < out.original.size(); ++i) {
    const OM::Point& p = om.point(OM::VertexHandle(out.original[i]));
    out.mesh.vertices.row(Index(i)) << p[0], p[1], p[2];
  }
  return out;
}

}  // namespace

namespace {

// The last copies made in this process, with everything they were made from: a graph's descriptors and its matcher
// simplify the same mesh with the same size, and the copy is its input's function alone.
struct Made {
  Points vertices;
  Triangles triangles;
  Index size = 0;
  std::vector<int> locked;
  Order order = Order::quadric;
  Simplified result;
};
constexpr std::size_t kKeptCopies = 4;
std::mutex made_mutex;
std::list<Made> made;  // most recent first

const Made* find_made(const Mesh& mesh, Index vertices, const std::vector<int>& locked, Order order) {
  for (auto it = made.begin(); it != made.end(); ++it)
    if (it->size == vertices && it->order == order && it->locked == locked &&
        it->vertices.rows() == mesh.vertices.rows() && it->triangles.rows() == mesh.triangles.rows() &&
        it->vertices == mesh.vertices && it->triangles == mesh.triangles) {
      made.splice(made.begin(), made, it);
      return &made.front();
    }
  return nullptr;
}

Simplified simplify_uncached(const Mesh& mesh, Index vertices, const std::vector<int>& locked, Order order);

}  // namespace

Simplified simplify_to_vertices(const Mesh& mesh, Index vertices, const std::vector<int>& locked, Order order) {
  if (vertices < 4)
    throw InputError("simplify: " + std::to_string(vertices) + " vertices asked for; at least 4 are needed");
  {
    std::lock_guard<std::mutex> lock(made_mutex);
    if (const Made* m = find_made(mesh, vertices, locked, order)) {
      Simplified out = m->result;
      out.mesh.name = mesh.name;
      return out;
    }
  }
  Simplified out = simplify_uncached(mesh, vertices, locked, order);
  out.mesh.name = mesh.name;
  std::lock_guard<std::mutex> lock(made_mutex);
  if (!find_made(mesh, vertices, locked, order)) {
    made.push_front(Made{mesh.vertices, mesh.triangles, vertices, locked, order, out});
    if (made.size() > kKeptCopies) made.pop_back();
  }
  return out;
}

namespace {

Simplified simplify_uncached(const Mesh& mesh, Index vertices, const std::vector<int>& locked, Order order) {
  // An upper bound of OpenMesh's half-edge mesh with its status, normals, quadrics and the decimater's heap.
  check_memory(1536.0 * double(mesh.num_vertices()) + 64.0 * double(mesh.num_triangles()), "simplify",
               "OpenMesh's copy of the mesh");
  OM om;
  om.reserve(std::size_t(mesh.num_vertices()), 3 * std::size_t(mesh.num_triangles()),
             std::size_t(mesh.num_triangles()));
  for (Index i = 0; i < mesh.num_vertices(); ++i)
    om.add_vertex(OM::Point(mesh.vertices(i, 0), mesh.vertices(i, 1), mesh.vertices(i, 2)));
  int refused = 0;
  for (Index f = 0; f < mesh.num_triangles(); ++f) {
    const int a = mesh.triangles(f, 0), b = mesh.triangles(f, 1), c = mesh.triangles(f, 2);
    if (a < 0 || b < 0 || c < 0 || a >= mesh.num_vertices() || b >= mesh.num_vertices() || c >= mesh.num_vertices())
      throw InputError("simplify: triangle " + std::to_string(f) + " of " + mesh.name + " has a corner outside its " +
                       std::to_string(mesh.num_vertices()) + " vertices");
    // OpenMesh reports a triangle it cannot add (a non-manifold edge or vertex, a repeated corner) on stderr.
    if (a == b || b == c || a == c) {
      ++refused;
      continue;
    }
    std::streambuf* saved = std::cerr.rdbuf(nullptr);
    const auto handle = om.add_face(OM::VertexHandle(a), OM::VertexHandle(b), OM::VertexHandle(c));
    std::cerr.rdbuf(saved);
    if (!handle.is_valid()) ++refused;
  }
  Index used = 0;
  for (const auto v : om.vertices())
    if (!om.is_isolated(v)) ++used;
  if (used > vertices) {
    om.request_vertex_status();
    om.request_edge_status();
    om.request_face_status();
    om.request_face_normals();
    om.update_face_normals();
    for (const int v : locked)
      if (v >= 0 && v < mesh.num_vertices()) om.status(OM::VertexHandle(v)).set_locked(true);
    // Isolated vertices are not collapsed: the target counts the used ones.
    const std::size_t isolated = std::size_t(mesh.num_vertices() - used);
    for (const bool shapely : {true, false}) {
      OpenMesh::Decimater::DecimaterT<OM> decimater(om);
      OpenMesh::Decimater::ModQuadricT<OM>::Handle quadric;
      OpenMesh::Decimater::ModEdgeLengthT<OM>::Handle length;
      OpenMesh::Decimater::ModNormalFlippingT<OM>::Handle flipping;
      OpenMesh::Decimater::ModAspectRatioT<OM>::Handle aspect;
      if (order == Order::edge_length) {
        decimater.add(length);
        decimater.module(length).set_binary(false);
      } else {
        decimater.add(quadric);
        decimater.module(quadric).unset_max_err();
      }
      decimater.add(flipping);
      if (shapely) {
        decimater.add(aspect);
        decimater.module(aspect).set_aspect_ratio(10.f);
      }
      if (!decimater.initialize()) throw Error("simplify: OpenMesh's decimater did not initialise");
      decimater.decimate_to(std::size_t(vertices) + isolated);
      std::size_t left = 0;
      for (const auto v : om.vertices())
        if (!om.is_isolated(v)) ++left;
      if (Index(left) <= vertices) break;
    }
  }
  return collect(om, mesh.num_vertices(), refused);
}

}  // namespace

std::vector<std::vector<int>> one_rings(const Mesh& mesh) {
  std::vector<std::vector<int>> rings(std::size_t(mesh.num_vertices()));
  for (Index f = 0; f < mesh.num_triangles(); ++f)
    for (int a = 0; a < 3; ++a) {
      auto& ring = rings[std::size_t(mesh.triangles(f, a))];
      for (int b = 1; b < 3; ++b) {
        const int v = mesh.triangles(f, (a + b) % 3);
        if (std::find(ring.begin(), ring.end(), v) == ring.end()) ring.push_back(v);
      }
    }
  return rings;
}

Embedding embed(const Mesh& dense, const std::vector<std::vector<int>>& rings, const Simplified& simplified,
                int threads) {
  const Mesh& copy = simplified.mesh;
  const std::vector<int>& original = simplified.original;
  const std::size_t n = std::size_t(dense.num_vertices());
  // Voronoi cells of the copy's vertices along the dense edges.
  Embedding e;
  e.owner.assign(n, -1);
  std::vector<double> distance(n, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (std::size_t c = 0; c < original.size(); ++c) {
    const std::size_t v = std::size_t(original[c]);
    distance[v] = 0, e.owner[v] = int(c);
    queue.emplace(0.0, int(v));
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > distance[std::size_t(v)]) continue;
    const Vec3 pv = dense.vertices.row(v);
    for (const int u : rings[std::size_t(v)]) {
      const double du = d + (dense.vertices.row(u).transpose() - pv).norm();
      if (du < distance[std::size_t(u)]) {
        distance[std::size_t(u)] = du, e.owner[std::size_t(u)] = e.owner[std::size_t(v)];
        queue.emplace(du, u);
      }
    }
  }
  // The copy's triangles around each of its vertices.
  std::vector<std::vector<int>> fan(std::size_t(copy.num_vertices()));
  for (Index f = 0; f < copy.num_triangles(); ++f)
    for (int a = 0; a < 3; ++a) fan[std::size_t(copy.triangles(f, a))].push_back(int(f));
  e.corners.assign(n, {-1, -1, -1});
  e.weights.assign(n, {0, 0, 0});
#pragma omp parallel for schedule(static) num_threads(std::max(1, threads))
  for (std::size_t v = 0; v < n; ++v) {
    const int c = e.owner[v];
    if (c < 0) continue;
    if (distance[v] == 0 || fan[std::size_t(c)].empty()) {
      e.corners[v] = {c, c, c}, e.weights[v] = {1, 0, 0};
      continue;
    }
    const Vec3 p = dense.vertices.row(Index(v));
    double best = std::numeric_limits<double>::infinity();
    // The triangles around the owner and around its neighbours on the copy: a vertex near the edge of its cell can
    // lie over a triangle that does not touch the owner.
    for (const int f0 : fan[std::size_t(c)])
      for (int k = 0; k < 3; ++k)
        for (const int f : fan[std::size_t(copy.triangles(f0, k))]) {
          const int a = copy.triangles(f, 0), b = copy.triangles(f, 1), d = copy.triangles(f, 2);
          const Vec3 pa = copy.vertices.row(a), pb = copy.vertices.row(b), pd = copy.vertices.row(d);
          const std::array<double, 3> w = closest_barycentric(p, pa, pb, pd);
          const double gap = (w[0] * pa + w[1] * pb + w[2] * pd - p).squaredNorm();
          if (gap < best) best = gap, e.corners[v] = {a, b, d}, e.weights[v] = w;
        }
  }
  return e;
}

FeatureMatrix blend_rows(const Embedding& embedding, const FeatureMatrix& copy_rows) {
  const std::size_t n = embedding.owner.size();
  FeatureMatrix out = FeatureMatrix::Zero(Index(n), copy_rows.cols());
  for (std::size_t v = 0; v < n; ++v) {
    if (embedding.owner[v] < 0) continue;
    for (int a = 0; a < 3; ++a)
      if (embedding.weights[v][std::size_t(a)] > 0)
        out.row(Index(v)) +=
            float(embedding.weights[v][std::size_t(a)]) * copy_rows.row(embedding.corners[v][std::size_t(a)]);
  }
  return out;
}

}  // namespace twosq::simplify
