// nearest_neighbour: known matches from constructed features, the closed-loop check and its confidence.
#include <Eigen/Geometry>

#include "twosq/geometry.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

using namespace twosq;
using twosq::testing::create;
using twosq::testing::error_text;
using twosq::testing::icosphere;

namespace {

Features coordinates(const Mesh& m) {
  Features f;
  f.descriptor = "coordinates";
  f.values = m.vertices.cast<float>();
  return f;
}

// Element-wise (an Eigen 3-float row expression trips gcc 12's -Warray-bounds false positive).
void set_row(FeatureMatrix& m, Index row, float x, float y, float z) { m(row, 0) = x, m(row, 1) = y, m(row, 2) = z; }

}  // namespace

TEST(NearestNeighbour, RecoversAPermutationFromDistinctFeatures) {
  const Mesh source = icosphere(2);
  // The target is the source with its vertices listed in reverse order (and faces renumbered).
  Mesh target = source;
  const Index n = source.num_vertices();
  for (Index i = 0; i < n; ++i) target.vertices.row(i) = source.vertices.row(n - 1 - i);
  for (Index f = 0; f < source.num_triangles(); ++f)
    for (int j = 0; j < 3; ++j) target.triangles(f, j) = int(n - 1) - source.triangles(f, j);
  target.normals.resize(0, 3);
  for (const char* index : {"exact", "kdtree", "hierarchical"}) {
    auto m = create<Matcher>("nearest_neighbour", std::string("{search: ") + index + ", metric: l2}");
    BasicContext context;
    const Features fs = coordinates(source), ft = coordinates(target);
    const Correspondences c = m->match(source, target, &fs, &ft, context);
    ASSERT_EQ(c.size(), n) << index;  // every loop closes exactly
    for (Index k = 0; k < n; ++k) EXPECT_EQ(c.target[k], int(n - 1) - c.source[k]) << index;
    EXPECT_TRUE((c.confidence.array() == 1.0f).all()) << "max loop distance 0 gives confidence 1";
  }
}

TEST(NearestNeighbour, ClosedLoopRejectsAnInconsistentMatchAndSetsThePaperConfidence) {
  const Mesh mesh = icosphere(2);
  Features fs = coordinates(mesh), ft = coordinates(mesh);
  // Target b gets a new feature q. Source a (just off q) and source c (closer to q) both map to b, and b
  // maps back to c: a → b → c is a loop of |p_a − p_c| (c is the vertex farthest from a), c → b → c is 0.
  // Source b now maps to its nearest other target j and back to j: a loop of one edge.
  const int a = 0, b = 5;
  Index c = 0;
  (mesh.vertices.rowwise() - mesh.vertices.row(a)).rowwise().norm().maxCoeff(&c);
  set_row(ft.values, b, 5, 5, 5);  // q = (5, 5, 5)
  set_row(fs.values, a, 5.002f, 5, 5);
  set_row(fs.values, c, 5.001f, 5, 5);
  const double loop = (mesh.vertices.row(a) - mesh.vertices.row(c)).norm();
  auto m = create<Matcher>(
      "nearest_neighbour",
      "{metric: l2, closed_loop_threshold: 0.2, closed_loop_unit: bbox_diagonal, closed_loop_distance: euclidean}");
  BasicContext context;
  const Correspondences corr = m->match(mesh, mesh, &fs, &ft, context);
  const double delta = 0.2 * bounding_box_diagonal(mesh.vertices);
  ASSERT_LT(delta, loop);
  ASSERT_EQ(corr.size(), mesh.num_vertices() - 1);  // only a is rejected
  EXPECT_DOUBLE_EQ(context.metrics().at("max_loop_distance"), loop);
  for (Index k = 0; k < corr.size(); ++k) {
    EXPECT_NE(corr.source[k], a);
    if (corr.source[k] == c) {
      EXPECT_EQ(corr.target[k], b);
    }
    if (corr.source[k] != b) {  // C = (δ − D) / max D: loop-0 survivors get δ / max D
      EXPECT_FLOAT_EQ(corr.confidence[k], float(delta / loop));
    }
  }
}

TEST(NearestNeighbour, ATinyThresholdKeepsOnlyTheClosedLoops) {
  // Exact search always finds a closed loop (the globally nearest feature pair), so a tiny δ keeps exactly
  // the mutual nearest neighbours.
  const Mesh mesh = icosphere(2);
  Features fs = coordinates(mesh), ft = coordinates(mesh);
  set_row(ft.values, 5, 5, 5, 5);  // source 0 and 7 both map to target 5, which maps back to 7
  set_row(fs.values, 0, 5.002f, 5, 5);
  set_row(fs.values, 7, 5.001f, 5, 5);
  BasicContext c1, c2;
  const Correspondences tiny = create<Matcher>("nearest_neighbour", "{metric: l2, closed_loop_threshold: 1e-9}")
                                   ->match(mesh, mesh, &fs, &ft, c1);
  const Correspondences mutual =
      create<Matcher>("nearest_neighbour", "{metric: l2, mutual: true}")->match(mesh, mesh, &fs, &ft, c2);
  EXPECT_EQ(tiny.size(), mesh.num_vertices() - 2);  // 0 (loop 0 → 5 → 7) and 5 (→ another target) lose theirs
  EXPECT_EQ(tiny.source, mutual.source);
  EXPECT_EQ(tiny.target, mutual.target);
}

TEST(NearestNeighbour, RejectsMeshesOfDifferentScale) {
  const Mesh small = icosphere(1),
             large = twosq::testing::transformed(small, 10 * Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  const Features f = coordinates(small);
  auto m = create<Matcher>("nearest_neighbour");
  BasicContext context;
  EXPECT_EQ(error_text([&] { m->match(small, large, &f, &f, context); }),
            "nearest_neighbour: source and target differ in scale (bounding-box diagonals 3.464 and 34.64, ratio 10 > "
            "max_scale_ratio 2); normalise both meshes (mesh_file: normalise_scale) or raise max_scale_ratio");
}

TEST(NearestNeighbour, EdgeLoopDistanceIsAtLeastTheEuclidean) {
  const Mesh mesh = icosphere(2);
  Features fs = coordinates(mesh), ft = coordinates(mesh);
  set_row(ft.values, 5, 5, 5, 5);  // source 0 and 7 both map to target 5, which maps back to 7
  set_row(fs.values, 0, 5.002f, 5, 5);
  set_row(fs.values, 7, 5.001f, 5, 5);
  const std::string common = "metric: l2, closed_loop_threshold: 1, closed_loop_unit: bbox_diagonal";
  auto euclid = create<Matcher>("nearest_neighbour", "{" + common + ", closed_loop_distance: euclidean}");
  auto edges = create<Matcher>("nearest_neighbour", "{" + common + ", closed_loop_distance: geodesic}");
  BasicContext c1, c2;
  euclid->match(mesh, mesh, &fs, &ft, c1);
  edges->match(mesh, mesh, &fs, &ft, c2);
  EXPECT_GE(c2.metrics().at("max_loop_distance"), c1.metrics().at("max_loop_distance"));
  EXPECT_LT(c2.metrics().at("max_loop_distance"), 2 * c1.metrics().at("max_loop_distance"));  // sphere: arc/chord small
}

TEST(NearestNeighbour, CosineIgnoresFeatureLength) {
  const Mesh mesh = icosphere(2);
  Features fs = coordinates(mesh), ft = coordinates(mesh);
  ft.values *= 7.0f;  // same directions, other lengths: cosine still matches i ↔ i, l2 would not
  auto m = create<Matcher>("nearest_neighbour", "{metric: cosine}");
  BasicContext context;
  const Correspondences c = m->match(mesh, mesh, &fs, &ft, context);
  ASSERT_EQ(c.size(), mesh.num_vertices());
  EXPECT_EQ(c.source, c.target);
}

TWOSQ_CONFORMANCE(NearestNeighbour,
                  twosq::testing::ConformanceCase{
                      .type = "nearest_neighbour",
                      .params = "{closed_loop_threshold: 0.5}",
                      .bad_params = {{"{closed_loop_threshold: -1}",
                                      "closed_loop_threshold = -1 violates the constraint closed_loop_threshold > 0"},
                                     {"{search: kd}", "'kd' is not one of: exact, kdtree, hierarchical"},
                                     {"{closed_loop_unit: metres}",
                                      "'metres' is not one of: mean_edge_length, bbox_diagonal, sqrt_area"}}});

TEST(NearestNeighbour, RejectsFeaturesOfDifferentDimensionOrDescriptor) {
  const Mesh mesh = icosphere(1);
  auto m = create<Matcher>("nearest_neighbour");
  BasicContext context;
  Features fs = coordinates(mesh), wide{"coordinates", FeatureMatrix::Ones(mesh.num_vertices(), 5)};
  EXPECT_EQ(error_text([&] { m->match(mesh, mesh, &fs, &wide, context); }),
            "source and target features differ in dimension: 3 ('coordinates') vs 5 ('coordinates')");
  Features other = coordinates(mesh);
  other.descriptor = "fpfh";
  EXPECT_EQ(error_text([&] { m->match(mesh, mesh, &fs, &other, context); }),
            "source and target features come from different descriptors: 'coordinates' vs 'fpfh'");
}
