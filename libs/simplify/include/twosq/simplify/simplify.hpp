// Simplification of a triangle mesh onto a subset of its own vertices: quadric-error halfedge collapses (OpenMesh's
// decimater), each removing one vertex and leaving every other where it was, so that a vertex of the simplified mesh
// is a vertex of the input (same position, its id in `original`) and whatever is known per input vertex (features,
// ground truth) holds at it unchanged.
#pragma once
#include <array>
#include <vector>

#include "twosq/types.hpp"

namespace twosq::simplify {

/// Bounds of the stages' simplify_above / simplified_vertices parameters: the largest mesh size a config may name,
/// and the smallest copy (the functional maps' bases of 60 eigenpairs need many more vertices than that).
constexpr Index kMaxVertices = 100000000;
constexpr Index kMinCopyVertices = 200;

struct Simplified {
  Mesh mesh;                  ///< vertices and triangles only
  std::vector<int> original;  ///< per vertex of `mesh`, its id in the input
  int refused_triangles = 0;  ///< input triangles OpenMesh could not add (non-manifold); the rest are simplified
};

/// The input simplified to at most `vertices` vertices (fewer than 4 is an InputError): collapses ordered by the
/// quadric error, none that flips a triangle's normal or — while any other is left — makes a triangle more elongated
/// than 10:1. `locked` vertices (input ids) are never removed. A mesh at or under `vertices` comes back whole (its
/// unused vertices dropped). Vertices in no triangle are dropped; where every remaining collapse would flip a
/// triangle, the result has more vertices than asked for. The last few copies are kept in the process and served again
/// for the same input (vertices, triangles, size, locked vertices and order all equal).
enum class Order { quadric, edge_length };
Simplified simplify_to_vertices(const Mesh& mesh, Index vertices, const std::vector<int>& locked = {},
                                Order order = Order::quadric);

/// Where every vertex of a dense mesh lies on its simplified copy: the copy's vertex nearest along the dense mesh's
/// edges (Dijkstra from all the copy's vertices at once), and the closest point on the copy's triangles that touch
/// that vertex's one-ring, as three corners (copy ids) and barycentric weights (a kept vertex: itself, weight 1). A
/// dense vertex no copy vertex reaches (a component the copy lost) has owner −1.
struct Embedding {
  std::vector<int> owner;
  std::vector<std::array<int, 3>> corners;
  std::vector<std::array<double, 3>> weights;
};
/// The one-ring of every vertex of a mesh (as Shape::neighbours).
std::vector<std::vector<int>> one_rings(const Mesh& mesh);
/// `rings`: one_rings(dense).
Embedding embed(const Mesh& dense, const std::vector<std::vector<int>>& rings, const Simplified& simplified,
                int threads);

/// Per-vertex rows of the copy carried to the dense mesh: each dense row the blend of its corners' rows with its
/// weights (a kept vertex: its own row); an unreached vertex's row is zero.
FeatureMatrix blend_rows(const Embedding& embedding, const FeatureMatrix& copy_rows);

}  // namespace twosq::simplify
