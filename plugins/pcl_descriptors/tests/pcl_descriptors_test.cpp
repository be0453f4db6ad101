// `fpfh` and `shot` (plugin pcl_descriptors), constructed through the harness as `twosq` constructs them:
// known answers (FPFH block sums, exact symmetry of the icosphere's valence-5 vertices), invariance to
// rigid motion and scale, the undefined-vertex fill, the exact error texts, and the conformance suite.
#include <algorithm>
#include <map>

#include "twosq/geometry.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/simplify/simplify.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

using namespace twosq;
using twosq::testing::create;
using twosq::testing::error_text;

namespace {

struct Described {
  Features features;
  BasicContext context{{}, 0, 2};
};

Described describe(const std::string& type, const std::string& params, const Mesh& mesh) {
  Described run;
  run.features = create<Descriptor>(type, params)->describe(mesh, run.context);
  return run;
}

FeatureMatrix values(const std::string& type, const std::string& params, const Mesh& mesh) {
  return describe(type, params, mesh).features.values;
}

Mesh without_normals(Mesh mesh) {
  mesh.normals.resize(0, 3);
  return mesh;
}

// The example bull (6200 vertices, very uneven triangulation: edges 0.004–0.12): a real, asymmetric mesh.
const Mesh& bull() {
  static const Mesh mesh = read_mesh(TWOSQ_EXAMPLE_DATA "/bull_s0.off");
  return mesh;
}

Eigen::Matrix3d rotation() { return Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix(); }

/// Row-wise L2 distances, sorted ascending.
std::vector<float> sorted_row_distances(const FeatureMatrix& a, const FeatureMatrix& b) {
  const Eigen::VectorXf d = (a - b).rowwise().norm();
  std::vector<float> s(d.data(), d.data() + d.size());
  std::sort(s.begin(), s.end());
  return s;
}

float quantile(const std::vector<float>& sorted, double q) {
  return sorted[std::size_t(q * double(sorted.size() - 1))];
}

// icosphere(3) plus vertices no radius-3 ball reaches: a chain of three "spike" vertices hanging off the
// sphere by one triangle (spike 0 touches sphere vertices 0 and `a`; spikes 1 and 2 touch only spikes), and a
// far-away triangle of its own. Normals: the sphere's own, +z for the extra vertices (so the long spike
// triangle does not tilt the normals of sphere vertices 0 and a).
struct SpikyMesh {
  Mesh mesh;
  Index a = -1;                    // the sphere vertex beside vertex 0 that spike 0 hangs from
  Index first_spike = 0, far = 0;  // ids of spike 0 and of the far triangle's first vertex
};

SpikyMesh spiky_sphere() {
  SpikyMesh s;
  Mesh m = twosq::testing::icosphere(3);
  for (Index t = 0; t < m.num_triangles() && s.a < 0; ++t)
    for (int j = 0; j < 3; ++j)
      if (m.triangles(t, j) == 0) s.a = m.triangles(t, (j + 1) % 3);
  const Index n = m.num_vertices();
  s.first_spike = n, s.far = n + 3;
  const Eigen::RowVector3d out = 3.0 * m.vertices.row(0);  // 2 radii outside the sphere
  Points extra(6, 3);
  extra << out, out + Eigen::RowVector3d(2, 0, 0), out + Eigen::RowVector3d(0, 2, 0),  //
      Eigen::RowVector3d(10, 0, 0), Eigen::RowVector3d(12, 0, 0), Eigen::RowVector3d(10, 2, 0);
  Points vertices(n + 6, 3), normals(n + 6, 3);
  vertices << m.vertices, extra;
  normals << m.normals, Points::Zero(6, 3).rowwise() + Eigen::RowVector3d(0, 0, 1);
  Triangles triangles(m.num_triangles() + 3, 3);
  triangles << m.triangles, Eigen::RowVector3i(0, int(s.a), int(n)),  //
      Eigen::RowVector3i(int(n), int(n + 1), int(n + 2)), Eigen::RowVector3i(int(n + 3), int(n + 4), int(n + 5));
  m.vertices = vertices, m.normals = normals, m.triangles = triangles;
  s.mesh = std::move(m);
  return s;
}

}  // namespace

// ---- known answers ---------------------------------------------------------------------------------

TEST(Fpfh, EachHistogramBlockSumsTo100BeforeNormalisation) {
  const Described run = describe("fpfh", "{normalise: false}", twosq::testing::icosphere(3));
  EXPECT_EQ(run.features.descriptor, "fpfh");
  ASSERT_EQ(run.features.dimension(), 33);
  const FeatureMatrix& f = run.features.values;
  for (Index i = 0; i < f.rows(); ++i) {
    // PCL scales each 11-bin block to 100 in float: 1e-3 covers the rounding of 33 float sums.
    for (int block = 0; block < 3; ++block) ASSERT_NEAR(f.row(i).segment(11 * block, 11).sum(), 100.0, 1e-3) << i;
    ASSERT_GE(f.row(i).minCoeff(), 0.0f);
  }
  EXPECT_EQ(run.context.metrics().at("undefined_vertices"), 0);
}

TEST(PclDescriptors, RowsHaveUnitNormWhenNormalised) {
  const Mesh sphere = twosq::testing::icosphere(2);
  for (const char* type : {"fpfh", "shot"}) {
    const FeatureMatrix f = values(type, "{}", sphere);
    EXPECT_LT((f.rowwise().norm().array() - 1.0f).abs().maxCoeff(), 1e-5) << type;  // float rounding
  }
}

TEST(Shot, Is352DimensionalAndUnitNormAsPclMakesIt) {
  const Described run = describe("shot", "{normalise: false}", twosq::testing::icosphere(2));
  EXPECT_EQ(run.features.descriptor, "shot");
  ASSERT_EQ(run.features.dimension(), 352);
  // SHOT normalises its histogram itself, so normalise: false still gives unit rows (float rounding).
  EXPECT_LT((run.features.values.rowwise().norm().array() - 1.0f).abs().maxCoeff(), 1e-5);
}

// The icosphere's 12 valence-5 vertices are equivalent under its icosahedral symmetry, so their FPFH rows
// must agree to float rounding (measured 1.2e-7). The 630 valence-6 vertices are not all equivalent (edge
// lengths vary by ~15% over the sphere) but see nearly the same neighbourhood: measured pairwise ≤ 0.027.
TEST(Fpfh, EquivalentIcosphereVerticesHaveEqualRows) {
  const Mesh sphere = twosq::testing::icosphere(3);
  const FeatureMatrix f = values("fpfh", "{}", sphere);
  std::vector<int> valence(std::size_t(sphere.num_vertices()), 0);
  for (Index t = 0; t < sphere.num_triangles(); ++t)
    for (int j = 0; j < 3; ++j) ++valence[std::size_t(sphere.triangles(t, j))];
  std::map<int, std::vector<Index>> by_valence;
  for (Index i = 0; i < sphere.num_vertices(); ++i) by_valence[valence[std::size_t(i)]].push_back(i);
  ASSERT_EQ(by_valence.size(), 2u);
  ASSERT_EQ(by_valence[5].size(), 12u);
  auto max_pairwise = [&](const std::vector<Index>& ids) {
    float d = 0;
    for (Index i : ids)
      for (Index j : ids) d = std::max(d, (f.row(i) - f.row(j)).norm());
    return d;
  };
  EXPECT_LT(max_pairwise(by_valence[5]), 1e-5);
  EXPECT_LT(max_pairwise(by_valence[6]), 0.04);
}

// SHOT on the same sphere: each neighbourhood is (nearly) rotationally symmetric about its normal, so the
// two tangent eigenvalues of SHOT's LRF covariance are (nearly) equal and the LRF's x axis is set by
// discretisation noise; rows then differ by a rotation of the azimuth bins. Measured pairwise ≤ 0.19
// (valence 5) and ≤ 0.30 (valence 6), against ~1 between unrelated SHOT rows; 0.4 leaves room for that.
TEST(Shot, EquivalentIcosphereVerticesHaveSimilarRows) {
  const Mesh sphere = twosq::testing::icosphere(3);
  const FeatureMatrix f = values("shot", "{}", sphere);
  const Eigen::RowVectorXf mean = f.colwise().mean();
  EXPECT_LT((f.rowwise() - mean).rowwise().norm().maxCoeff(), 0.4);
}

// ---- invariance -------------------------------------------------------------------------------------

// FPFH uses only distances and angles, so a rigid motion changes rows only through float rounding, which can
// push a pair feature across a bin edge or a neighbour across the radius. Measured on the bull: 95% of rows
// within 1e-6, 99% within 1.2e-4, worst row 0.0028 (8 of 6200 rows above 1e-3).
TEST(Fpfh, IsInvariantToRigidMotion) {
  const FeatureMatrix a = values("fpfh", "{}", bull());
  const FeatureMatrix b = values("fpfh", "{}", twosq::testing::transformed(bull(), rotation(), {5, -3, 2}));
  const auto d = sorted_row_distances(a, b);
  EXPECT_LT(quantile(d, 0.99), 1e-3);
  EXPECT_LT(d.back(), 0.01);
}

// SHOT's LRF is disambiguated by sign votes of the neighbours; a near-tie can flip an axis under rounding
// (which would change a row by ~1). Measured on the bull: 99% of rows within 1.7e-6, worst row 0.046
// (3 rows above 1e-3: bins at a boundary, no flipped frame). 0.2 allows a few more boundary effects and
// would still catch any flipped frame.
TEST(Shot, IsInvariantToRigidMotion) {
  const FeatureMatrix a = values("shot", "{}", bull());
  const FeatureMatrix b = values("shot", "{}", twosq::testing::transformed(bull(), rotation(), {5, -3, 2}));
  const auto d = sorted_row_distances(a, b);
  EXPECT_LT(quantile(d, 0.99), 1e-4);
  EXPECT_LT(d.back(), 0.2);
}

// Radii in mean edge lengths scale with the mesh, so ×10 (plus a rigid motion) selects the same neighbours.
// Measured: FPFH worst row 5.6e-6; SHOT 99% within 1.7e-6, worst 0.046 (the rotation's boundary rows).
TEST(PclDescriptors, AreScaleInvariantThroughRelativeRadii) {
  const Mesh big = twosq::testing::transformed(bull(), 10.0 * rotation(), {5, -3, 2});
  const auto fpfh = sorted_row_distances(values("fpfh", "{}", bull()), values("fpfh", "{}", big));
  EXPECT_LT(fpfh.back(), 1e-3);
  const auto shot = sorted_row_distances(values("shot", "{}", bull()), values("shot", "{}", big));
  EXPECT_LT(quantile(shot, 0.99), 1e-4);
  EXPECT_LT(shot.back(), 0.2);
}

// ---- parameters -------------------------------------------------------------------------------------

TEST(PclDescriptors, BoundingBoxUnitGivesTheSameRadiusInOtherWords) {
  const Mesh sphere = twosq::testing::icosphere(2);
  const double relative = 3.0 * mean_edge_length(sphere) / bounding_box_diagonal(sphere.vertices);
  const FeatureMatrix a = values("fpfh", "{}", sphere);
  const FeatureMatrix b =
      values("fpfh", "{radius_unit: bbox_diagonal, radius: " + std::to_string(relative) + "}", sphere);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-6);  // to_string keeps 6 digits: the same neighbours
}

TEST(PclDescriptors, ThreadCountDoesNotChangeTheResult) {
  for (const char* type : {"fpfh", "shot"})
    EXPECT_EQ(values(type, "{threads: 1}", bull()), values(type, "{threads: 2}", bull())) << type;
}

TEST(PclDescriptors, UsesTheMeshNormalsElseVertexNormals) {
  Mesh sphere = twosq::testing::icosphere(2);
  const FeatureMatrix computed = values("fpfh", "{}", without_normals(sphere));
  EXPECT_NE(values("fpfh", "{}", sphere), computed);  // the icosphere's own normals are radial
  sphere.normals = vertex_normals(sphere);
  EXPECT_EQ(values("fpfh", "{}", sphere), computed);
}

TEST(PclDescriptors, ReportsNeighboursAndUndefinedVertices) {
  const Described run = describe("fpfh", "{}", twosq::testing::icosphere(2));
  EXPECT_NEAR(run.context.metrics().at("mean_neighbours"), 32.2, 0.05);  // a ball of 3 edge lengths
  EXPECT_EQ(run.context.metrics().at("undefined_vertices"), 0);
  ASSERT_EQ(run.context.lines().size(), 1u);
  EXPECT_EQ(run.context.lines()[0],
            "fpfh: radius 0.898 (3 mean edge lengths), 32.2 neighbours on average; 0 of 162 vertices undefined");
}

// ---- undefined vertices -----------------------------------------------------------------------------

TEST(PclDescriptors, FillsUndefinedVerticesFromTheirMeshNeighbours) {
  const SpikyMesh s = spiky_sphere();
  const Index n = s.mesh.num_vertices();
  for (const char* type : {"fpfh", "shot"}) {
    SCOPED_TRACE(type);
    const Described run = describe(type, "{normalise: false}", s.mesh);
    const FeatureMatrix& f = run.features.values;
    EXPECT_EQ(run.context.metrics().at("undefined_vertices"), 6);
    ASSERT_EQ(run.context.lines().size(), 1u);
    EXPECT_NE(run.context.lines()[0].find("; 6 of " + std::to_string(n) +
                                          " vertices undefined (3 filled from their mesh neighbours, 3 set to zero)"),
              std::string::npos)
        << run.context.lines()[0];
    // Pass 1: spike 0 takes the mean of sphere vertices 0 and a. Pass 2: spikes 1 and 2 (which touch only
    // spikes) take spike 0's row. The far triangle has no defined vertex: zeros.
    const Eigen::RowVectorXf mean = (f.row(0) + f.row(s.a)) / 2.0f;
    EXPECT_LT((f.row(s.first_spike) - mean).norm(), 1e-6);
    EXPECT_EQ(f.row(s.first_spike + 1), f.row(s.first_spike));
    EXPECT_EQ(f.row(s.first_spike + 2), f.row(s.first_spike));
    EXPECT_TRUE(f.bottomRows(3).isZero(0));
    EXPECT_TRUE(f.topRows(s.far).allFinite());
    EXPECT_GT(f.row(0).norm(), 0.5f);  // defined rows are untouched (FPFH ~77, SHOT 1)
  }
}

TEST(PclDescriptors, NormalisesFilledRows) {
  const SpikyMesh s = spiky_sphere();
  const FeatureMatrix f = values("shot", "{}", s.mesh);
  EXPECT_NEAR(f.row(s.first_spike).norm(), 1.0, 1e-5);  // the mean of two unit rows, rescaled
  EXPECT_EQ(f.row(s.far).norm(), 0.0f);                 // zero rows stay zero
}

TEST(PclDescriptors, MaxUndefinedFractionBoundsTheFill) {
  const SpikyMesh s = spiky_sphere();
  const std::string text = error_text<InputError>([&] { describe("fpfh", "{max_undefined_fraction: 0.005}", s.mesh); });
  EXPECT_EQ(text.rfind("fpfh: 1% of vertices (6 of 648) have no neighbour within radius ", 0), 0u) << text;
  EXPECT_NE(text.find(" (3 mean edge lengths); increase 'radius'"), std::string::npos) << text;
  EXPECT_NO_THROW(describe("fpfh", "{max_undefined_fraction: 0.01}", s.mesh));  // 6/648 = 0.93%
}

// 0.1 mean edge lengths of icosphere(2) (e = 0.2993) is 0.0299: no vertex has another that close.
TEST(Fpfh, RejectsARadiusTooSmallForTheMesh) {
  const Mesh sphere = twosq::testing::icosphere(2);
  EXPECT_EQ(error_text<InputError>([&] { describe("fpfh", "{radius: 0.1}", sphere); }),
            "fpfh: 100% of vertices (162 of 162) have no neighbour within radius 0.0299 (0.1 mean edge lengths); "
            "increase 'radius'");
  EXPECT_EQ(error_text<InputError>([&] { describe("fpfh", "{radius: 0.001, radius_unit: bbox_diagonal}", sphere); }),
            "fpfh: 100% of vertices (162 of 162) have no neighbour within radius 0.00346 (0.001 bounding-box "
            "diagonals); increase 'radius'");
}

TEST(Shot, RejectsARadiusTooSmallForTheMesh) {
  const Mesh sphere = twosq::testing::icosphere(2);
  EXPECT_EQ(error_text<InputError>([&] { describe("shot", "{radius: 0.1, lrf_radius: 0.1}", sphere); }),
            "shot: 100% of vertices (162 of 162) have fewer than 4 neighbours within radius 0.0299 (0.1 mean edge "
            "lengths); increase 'radius'");
  // The support radius (default) is fine here; the LRF's is what is too small, and the message says so.
  EXPECT_EQ(error_text<InputError>([&] { describe("shot", "{lrf_radius: 0.5}", sphere); }),
            "shot: 100% of vertices (162 of 162) have fewer than 5 neighbours within lrf_radius 0.15 (0.5 mean edge "
            "lengths); increase 'lrf_radius'");
}

TEST(PclDescriptors, RejectsAMeshWithoutExtent) {
  Mesh point;  // one triangle collapsed to a point: valid input, but no length to scale the radius by
  point.vertices = Points::Ones(3, 3);
  point.triangles = Triangles(1, 3);
  point.triangles << 0, 1, 2;
  EXPECT_EQ(error_text<InputError>([&] { describe("shot", "{}", point); }),
            "shot: cannot scale lengths by the mesh: its mean edge length is 0");
  EXPECT_EQ(error_text<InputError>([&] { describe("fpfh", "{radius_unit: bbox_diagonal}", point); }),
            "fpfh: cannot scale lengths by the mesh: its bounding-box diagonal is 0");
}

TEST(PclDescriptors, AllUndefinedIsZerosWhenAllowed) {
  const Described run = describe("fpfh", "{radius: 0.1, max_undefined_fraction: 1}", twosq::testing::icosphere(2));
  EXPECT_TRUE(run.features.values.isZero(0));
  EXPECT_EQ(run.context.metrics().at("undefined_vertices"), 162);
}

TEST(PclDescriptors, RejectsBadParametersWithExactMessages) {
  EXPECT_EQ(error_text<ConfigError>([] { create<Descriptor>("fpfh", "{radius: 0}"); }),
            "<test>:1:10: params.radius: radius = 0 violates the constraint radius > 0");
  EXPECT_EQ(error_text<ConfigError>([] { create<Descriptor>("shot", "{lrf_radius: -2}"); }),
            "<test>:1:14: params.lrf_radius: lrf_radius = -2 violates the constraint lrf_radius > 0");
  EXPECT_EQ(error_text<ConfigError>([] { create<Descriptor>("shot", "{radius_unit: metres}"); }),
            "<test>:1:15: params.radius_unit: 'metres' is not one of: mean_edge_length, bbox_diagonal, sqrt_area");
  EXPECT_EQ(error_text<ConfigError>([] { create<Descriptor>("fpfh", "{lrf_radius: 5}"); }),
            "<test>:1:2: params.lrf_radius: unknown parameter 'lrf_radius' of fpfh (accepted: radius, radius_unit, "
            "normalise, threads, max_undefined_fraction, simplify_above, simplified_vertices)");
}

// ---- conformance ------------------------------------------------------------------------------------

TWOSQ_CONFORMANCE(
    PclDescriptors,
    twosq::testing::ConformanceCase{
        .type = "fpfh",
        .bad_params = {{"{radius: 0}", "radius = 0 violates the constraint radius > 0"},
                       {"{radius: -1}", "radius = -1 violates the constraint radius > 0"},
                       {"{radius_unit: metres}", "'metres' is not one of: mean_edge_length, bbox_diagonal, sqrt_area"},
                       {"{threads: -1}", "threads = -1 violates the constraint threads >= 0"},
                       {"{normalise: 2}", "expected a boolean (true or false), got '2'"},
                       {"{max_undefined_fraction: 1.5}",
                        "max_undefined_fraction = 1.5 violates the constraint 0 <= max_undefined_fraction <= 1"}}},
    twosq::testing::ConformanceCase{
        .type = "shot",
        .bad_params = {{"{radius: 0}", "radius = 0 violates the constraint radius > 0"},
                       {"{lrf_radius: 0}", "lrf_radius = 0 violates the constraint lrf_radius > 0"},
                       {"{lrf_radius: -3}", "lrf_radius = -3 violates the constraint lrf_radius > 0"},
                       {"{threads: -2}", "threads = -2 violates the constraint threads >= 0"},
                       {"{max_undefined_fraction: -0.1}",
                        "max_undefined_fraction = -0.1 violates the constraint 0 <= max_undefined_fraction <= 1"}}});

// ---- dense meshes -----------------------------------------------------------------------------------

// Above simplify_above a mesh is described at the vertices of a simplified copy, radii in the copy's mean edge
// lengths — shot over the whole surface (at a kept vertex: the row of the whole mesh described with that radius),
// fpfh over the copy (the copy described, with the mesh's normals) — and every other vertex gets the normalised blend
// of the rows at its closest point's copy corners.
TEST(PclDescriptors, ADenseMeshIsDescribedAtItsSimplifiedCopysVerticesAndBlended) {
  const Mesh& mesh = bull();  // 6200 vertices
  simplify::Simplified copy = simplify::simplify_to_vertices(mesh, 1500);
  const double relative = mean_edge_length(copy.mesh) / bounding_box_diagonal(mesh.vertices);
  const Points normals = vertex_normals(mesh);
  copy.mesh.normals.resize(copy.mesh.num_vertices(), 3);
  for (std::size_t i = 0; i < copy.original.size(); ++i)
    copy.mesh.normals.row(Index(i)) = normals.row(copy.original[i]);
  for (const char* type : {"fpfh", "shot"}) {
    const bool shot = std::string(type) == "shot";
    const Described dense = describe(type, "{simplify_above: 5000, simplified_vertices: 1500}", mesh);
    EXPECT_EQ(dense.context.metrics().at("simplified_vertices"), double(copy.mesh.num_vertices()));
    ASSERT_EQ(dense.features.values.rows(), mesh.num_vertices());
    // At the kept vertices (to_string's 6 digits move a neighbour or two across the radius: nearly all rows agree).
    FeatureMatrix expected(copy.mesh.num_vertices(), dense.features.values.cols());
    if (shot) {
      const std::string r = std::to_string(5.0 * relative);
      const FeatureMatrix whole = values(
          type, "{simplify_above: 0, radius_unit: bbox_diagonal, radius: " + r + ", lrf_radius: " + r + "}", mesh);
      for (std::size_t i = 0; i < copy.original.size(); ++i) expected.row(Index(i)) = whole.row(copy.original[i]);
    } else {
      expected = values(type, "{}", copy.mesh);
    }
    std::vector<float> kept;
    for (std::size_t i = 0; i < copy.original.size(); ++i)
      kept.push_back((dense.features.values.row(copy.original[i]) - expected.row(Index(i))).norm());
    std::sort(kept.begin(), kept.end());
    EXPECT_LT(quantile(kept, 0.95), 1e-4) << type;
    // The others: the blend of the rows at the kept corners, normalised.
    const simplify::Embedding e = simplify::embed(mesh, simplify::one_rings(mesh), copy, 1);
    FeatureMatrix corner_rows(copy.mesh.num_vertices(), dense.features.values.cols());
    for (std::size_t i = 0; i < copy.original.size(); ++i)
      corner_rows.row(Index(i)) = dense.features.values.row(copy.original[i]);
    FeatureMatrix blended = simplify::blend_rows(e, corner_rows);
    blended.rowwise().normalize();
    EXPECT_LT((blended - dense.features.values).cwiseAbs().maxCoeff(), 1e-5) << type;
  }
  EXPECT_EQ(values("shot", "{}", mesh), values("shot", "{simplify_above: 6200}", mesh));  // at the bound: whole
}

TEST(PclDescriptors, ASimplifiedCopyAsLargeAsTheBoundIsRejected) {
  EXPECT_EQ(
      error_text<ConfigError>([] { create<Descriptor>("shot", "{simplify_above: 300, simplified_vertices: 300}"); }),
      "<test>:1:44: params.simplified_vertices: simplified_vertices = 300 is not below simplify_above = 300; the "
      "copy of a dense mesh has fewer vertices than it");
}
