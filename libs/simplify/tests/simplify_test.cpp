// twosquared::simplify: the copy keeps a subset of the input's vertices where they were and stays a closed surface,
// locked vertices stay, and the embedding puts every vertex at its closest point on the copy.
#include "twosq/simplify/simplify.hpp"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "twosq/testing/errors.hpp"
#include "twosq/testing/harness.hpp"

using namespace twosq;
using twosq::testing::icosphere;

namespace {

// Every edge in exactly two triangles.
bool closed(const Mesh& m) {
  std::map<std::pair<int, int>, int> edges;
  for (Index f = 0; f < m.num_triangles(); ++f)
    for (int c = 0; c < 3; ++c) {
      const int a = m.triangles(f, c), b = m.triangles(f, (c + 1) % 3);
      ++edges[{std::min(a, b), std::max(a, b)}];
    }
  for (const auto& [edge, count] : edges)
    if (count != 2) return false;
  return !edges.empty();
}

}  // namespace

TEST(Simplify, KeepsASubsetOfTheVerticesWhereTheyWereAndAClosedSurface) {
  const Mesh sphere = icosphere(4);  // 2562 vertices
  for (const auto order : {simplify::Order::quadric, simplify::Order::edge_length}) {
    const simplify::Simplified s = simplify::simplify_to_vertices(sphere, 400, {7, 11, 1000}, order);
    EXPECT_LE(s.mesh.num_vertices(), 400);
    EXPECT_GE(s.mesh.num_vertices(), 390);
    EXPECT_EQ(s.refused_triangles, 0);
    ASSERT_EQ(s.original.size(), std::size_t(s.mesh.num_vertices()));
    EXPECT_EQ(std::set<int>(s.original.begin(), s.original.end()).size(), s.original.size());
    for (std::size_t i = 0; i < s.original.size(); ++i)
      EXPECT_EQ(s.mesh.vertices.row(Index(i)), sphere.vertices.row(s.original[i]));
    for (const int locked : {7, 11, 1000}) EXPECT_EQ(std::count(s.original.begin(), s.original.end(), locked), 1);
    EXPECT_TRUE(closed(s.mesh));
    EXPECT_EQ(s.mesh.num_triangles(), 2 * s.mesh.num_vertices() - 4);  // a sphere: V − E + F = 2
  }
}

TEST(Simplify, AMeshWithinTheSizeComesBackWholeWithoutItsUnusedVertices) {
  Mesh m = icosphere(2);  // 162 vertices
  m.vertices.conservativeResize(163, 3);
  m.vertices.row(162) << 9, 9, 9;
  const simplify::Simplified s = simplify::simplify_to_vertices(m, 200);
  EXPECT_EQ(s.mesh.num_vertices(), 162);
  EXPECT_EQ(s.mesh.num_triangles(), m.num_triangles());
  EXPECT_EQ(std::count(s.original.begin(), s.original.end(), 162), 0);
  for (Index f = 0; f < s.mesh.num_triangles(); ++f)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(s.original[std::size_t(s.mesh.triangles(f, c))], m.triangles(f, c));
}

TEST(Simplify, BadInputIsAClearError) {
  EXPECT_EQ(twosq::testing::error_text<InputError>([] { simplify::simplify_to_vertices(icosphere(1), 3); }),
            "simplify: 3 vertices asked for; at least 4 are needed");
  Mesh m = icosphere(1);
  m.name = "bad.off";
  m.triangles(5, 1) = 42;
  EXPECT_EQ(twosq::testing::error_text<InputError>([&] { simplify::simplify_to_vertices(m, 10); }),
            "simplify: triangle 5 of bad.off has a corner outside its 42 vertices");
}

TEST(Simplify, NonManifoldTrianglesAreCountedAndLeftOut) {
  Mesh m = icosphere(2);
  const Index n = m.num_vertices();
  m.vertices.conservativeResize(n + 1, 3);
  m.vertices.row(n) << 0, 0, 2;
  m.triangles.conservativeResize(m.num_triangles() + 1, 3);
  m.triangles.row(m.num_triangles() - 1) << m.triangles(0, 0), m.triangles(0, 1), int(n);  // a fin
  const simplify::Simplified s = simplify::simplify_to_vertices(m, 100);
  EXPECT_EQ(s.refused_triangles, 1);
  EXPECT_LE(s.mesh.num_vertices(), 100);
  EXPECT_TRUE(closed(s.mesh));
}

TEST(Simplify, TheEmbeddingPutsEveryVertexAtItsClosestPointOnTheCopy) {
  const Mesh sphere = icosphere(4);
  const simplify::Simplified s = simplify::simplify_to_vertices(sphere, 300);
  const simplify::Embedding e = simplify::embed(sphere, simplify::one_rings(sphere), s, 2);
  ASSERT_EQ(e.owner.size(), std::size_t(sphere.num_vertices()));
  // The blend of the copy's coordinates is the closest point of the copy's surface (brute force over all its
  // triangles), inside the unit sphere.
  FeatureMatrix coordinates = s.mesh.vertices.cast<float>();
  const FeatureMatrix blended = simplify::blend_rows(e, coordinates);
  auto closest = [&](const Eigen::RowVector3d& p) {
    double best = 1e30;
    for (Index f = 0; f < s.mesh.num_triangles(); ++f) {
      const Eigen::Vector3d a = s.mesh.vertices.row(s.mesh.triangles(f, 0)),
                            b = s.mesh.vertices.row(s.mesh.triangles(f, 1)),
                            c = s.mesh.vertices.row(s.mesh.triangles(f, 2));
      // Project onto the plane; inside the triangle that is the closest point, else try the edges.
      const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
      const Eigen::Vector3d q = p.transpose() - n * n.dot(p.transpose() - a);
      const double s1 = n.dot((b - a).cross(q - a)), s2 = n.dot((c - b).cross(q - b)), s3 = n.dot((a - c).cross(q - c));
      if (s1 >= 0 && s2 >= 0 && s3 >= 0) best = std::min(best, (q - p.transpose()).norm());
      for (const auto& [u, w] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) {
        const double t = std::clamp((p.transpose() - u).dot(w - u) / (w - u).squaredNorm(), 0.0, 1.0);
        best = std::min(best, (u + t * (w - u) - p.transpose()).norm());
      }
    }
    return best;
  };
  Index exact = 0;
  for (Index v = 0; v < sphere.num_vertices(); ++v) {
    ASSERT_GE(e.owner[std::size_t(v)], 0);
    const auto& w = e.weights[std::size_t(v)];
    EXPECT_NEAR(w[0] + w[1] + w[2], 1.0, 1e-12);
    for (const double x : w) EXPECT_GE(x, -1e-12);
    EXPECT_LE(blended.row(v).cast<double>().norm(), 1.0 + 1e-6);
    const double gap = (blended.row(v).cast<double>() - sphere.vertices.row(v)).norm(),
                 best = closest(sphere.vertices.row(v));
    EXPECT_LE(gap, 2 * best + 1e-6);
    exact += gap <= best + 1e-6;
  }
  EXPECT_GE(double(exact), 0.99 * double(sphere.num_vertices()));
  // A kept vertex is its own copy vertex, weight 1.
  for (std::size_t i = 0; i < s.original.size(); ++i) {
    const std::size_t v = std::size_t(s.original[i]);
    EXPECT_EQ(e.owner[v], int(i));
    EXPECT_EQ(e.corners[v][0], int(i));
    EXPECT_EQ(e.weights[v][0], 1.0);
    EXPECT_EQ(blended.row(Index(v)), coordinates.row(Index(i)));
  }
}

TEST(Simplify, AComponentTheCopyLostHasNoOwner) {
  const Mesh sphere = icosphere(2);
  simplify::Simplified s = simplify::simplify_to_vertices(sphere, 100);
  // A second sphere next to the first, absent from the copy.
  Mesh two = sphere;
  const Index n = sphere.num_vertices();
  two.vertices.conservativeResize(2 * n, 3);
  two.vertices.bottomRows(n) = sphere.vertices.rowwise() + Eigen::RowVector3d(5, 0, 0);
  two.triangles.conservativeResize(2 * sphere.num_triangles(), 3);
  two.triangles.bottomRows(sphere.num_triangles()) = sphere.triangles.array() + int(n);
  const simplify::Embedding e = simplify::embed(two, simplify::one_rings(two), s, 1);
  for (Index v = 0; v < 2 * n; ++v) EXPECT_EQ(e.owner[std::size_t(v)] < 0, v >= n) << v;
  const FeatureMatrix rows = simplify::blend_rows(e, FeatureMatrix::Ones(s.mesh.num_vertices(), 2));
  EXPECT_EQ(rows.bottomRows(n).cwiseAbs().sum(), 0.0f);
  EXPECT_NEAR(rows.topRows(n).sum(), 2.0 * double(n), 1e-3);
}

TEST(Simplify, AKeptCopyIsServedOnlyForTheSameInput) {
  Mesh sphere = icosphere(3);
  const simplify::Simplified a = simplify::simplify_to_vertices(sphere, 100),
                             again = simplify::simplify_to_vertices(sphere, 100);
  EXPECT_EQ(again.original, a.original);
  EXPECT_EQ(again.mesh.triangles, a.mesh.triangles);
  // One kept vertex moved: the copy is made again from the new positions.
  sphere.vertices.row(a.original[0]) *= 1.01;
  const simplify::Simplified moved = simplify::simplify_to_vertices(sphere, 100);
  for (std::size_t i = 0; i < moved.original.size(); ++i)
    EXPECT_EQ(moved.mesh.vertices.row(Index(i)), sphere.vertices.row(moved.original[i]));
  EXPECT_EQ(simplify::simplify_to_vertices(sphere, 100, {5}).original.size() <= 100, true);
  const simplify::Simplified locked = simplify::simplify_to_vertices(sphere, 100, {5});
  EXPECT_EQ(std::count(locked.original.begin(), locked.original.end(), 5), 1);
}
