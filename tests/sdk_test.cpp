// SDK basics: data validation messages, run-directory file formats, atomic writes, geometry measures, and the
// spatial library (nearest-row search, vertex blending, the closed-loop check).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <random>

#include "test_support.hpp"
#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/io.hpp"
#include "twosq/spatial/closed_loop.hpp"
#include "twosq/spatial/dense.hpp"
#include "twosq/spatial/feature_pca.hpp"
#include "twosq/spatial/nearest.hpp"
#include "twosq/spatial/vertex_blend.hpp"
#include "twosq/testing/errors.hpp"
#include "twosq/testing/harness.hpp"

namespace fs = std::filesystem;
using namespace twosq;

namespace {

std::string message_of(const std::function<void()>& f) { return twosq::test::error_text(f); }

Mesh triangle() {
  Mesh m;
  m.vertices.resize(3, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  m.triangles.resize(1, 3);
  m.triangles << 0, 1, 2;
  return m;
}

}  // namespace

TEST(Validate, AcceptsAGoodMesh) { EXPECT_NO_THROW(validate(twosq::testing::icosphere(1), "ico")); }

TEST(Validate, RejectsEmptyMesh) {
  EXPECT_EQ(message_of([] { validate(Mesh{}, "a.ply"); }), "a.ply: mesh has no vertices");
}

TEST(Validate, RejectsMeshWithoutFaces) {
  Mesh m = triangle();
  m.triangles.resize(0, 3);
  EXPECT_EQ(message_of([&] { validate(m, "a.ply"); }), "a.ply: mesh has no faces (3 vertices, 0 triangles)");
}

TEST(Validate, RejectsNaNVertex) {
  Mesh m = triangle();
  m.vertices(1, 2) = std::nan("");
  EXPECT_EQ(message_of([&] { validate(m, "a.ply"); }), "a.ply: vertex 1 has a non-finite coordinate (nan)");
}

TEST(Validate, RejectsFaceIdOutOfRange) {
  Mesh m = triangle();
  m.triangles(0, 2) = 3;
  EXPECT_EQ(message_of([&] { validate(m, "a.ply"); }), "a.ply: triangle 0 refers to vertex 3, valid ids are 0..2");
}

TEST(Validate, RejectsAttributeOfWrongSize) {
  Mesh m = triangle();
  m.normals = Points::Zero(2, 3);
  EXPECT_EQ(message_of([&] { validate(m, "a.ply"); }), "a.ply: normals has 2 rows for 3 vertices");
}

TEST(Validate, RejectsCorrespondenceOutOfRange) {
  Correspondences c = twosq::testing::identity_correspondences(3);
  c.target[2] = 7;
  EXPECT_EQ(message_of([&] { validate(c, 3, 5, "matches"); }),
            "matches: correspondence 2 has target id 7, valid ids are 0..4");
}

TEST(Validate, RejectsFeaturesOfWrongSize) {
  Features f{"fpfh", FeatureMatrix::Zero(4, 33)};
  EXPECT_EQ(message_of([&] { validate(f, 5, "features"); }), "features: features have 4 rows for a mesh of 5 vertices");
}

TEST(Npy, RoundTripsAndHasNumpyHeader) {
  const fs::path dir = twosq::test::scratch_dir("sdk");
  FeatureMatrix values(4, 3);
  values << 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12.5f;
  write_npy(dir / "f.npy", values);
  EXPECT_EQ(read_npy(dir / "f.npy"), values);
  std::ifstream in(dir / "f.npy", std::ios::binary);
  std::string head(128, '\0');
  in.read(head.data(), 128);
  EXPECT_EQ(head.substr(1, 5), "NUMPY");
  EXPECT_NE(head.find("{'descr': '<f4', 'fortran_order': False, 'shape': (4, 3), }"), std::string::npos);
  EXPECT_EQ(fs::file_size(dir / "f.npy"), 128u + 12 * 4);  // header padded to 64-byte multiple
  fs::remove_all(dir);
}

TEST(CorrespondencesCsv, RoundTrips) {
  const fs::path dir = twosq::test::scratch_dir("sdk");
  Correspondences c = twosq::testing::identity_correspondences(3);
  c.target << 2, 0, 1;
  c.confidence << 1.0f, 0.25f, 0.123456789f;
  write_correspondences_csv(dir / "c.csv", c);
  const Correspondences back = read_correspondences_csv(dir / "c.csv");
  EXPECT_EQ(back.source, c.source);
  EXPECT_EQ(back.target, c.target);
  EXPECT_EQ(back.confidence, c.confidence);  // 9 significant digits round-trip float32
  std::ifstream in(dir / "c.csv");
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "source,target,confidence");
  fs::remove_all(dir);
}

TEST(CorrespondencesCsv, ReportsFileAndLine) {
  const fs::path dir = twosq::test::scratch_dir("sdk");
  std::ofstream(dir / "c.csv") << "source,target,confidence\n0,1,1\n2,x,0.5\n";
  EXPECT_EQ(message_of([&] { read_correspondences_csv(dir / "c.csv"); }),
            (dir / "c.csv").string() + ":3: target id 'x' is not an integer");
  std::ofstream(dir / "d.csv") << "a,b,c\n";
  EXPECT_EQ(
      message_of([&] { read_correspondences_csv(dir / "d.csv"); }),
      (dir / "d.csv").string() + ":1: expected header 'source,target,confidence' or 'source,target', got 'a,b,c'");
  fs::remove_all(dir);
}

TEST(WriteAtomically, LeavesTheOldFileAndNoTemporaryWhenTheWriterFails) {
  const fs::path dir = twosq::test::scratch_dir("sdk");
  write_file_atomically(dir / "out.txt", "old");
  EXPECT_THROW(write_atomically(dir / "out.txt",
                                [](const fs::path& tmp) {
                                  std::ofstream(tmp) << "half";
                                  throw Error("disk full");
                                }),
               Error);
  std::ifstream in(dir / "out.txt");
  std::string content;
  std::getline(in, content);
  EXPECT_EQ(content, "old");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir)) files.push_back(entry.path().filename());
  EXPECT_EQ(files, std::vector<fs::path>{"out.txt"});
  fs::remove_all(dir);
}

TEST(WriteAtomically, TheTemporaryIsHiddenAndMatchesNoOutputPattern) {
  const fs::path dir = twosq::test::scratch_dir("sdk");
  fs::path seen;
  std::vector<fs::path> observed;
  observe_writes([&](const fs::path& p) { observed.push_back(p); });
  write_atomically(dir / "frame_0001.ply", [&](const fs::path& tmp) {
    seen = tmp;
    std::ofstream(tmp) << "x";
  });
  observe_writes(nullptr);
  EXPECT_EQ(seen.parent_path(), dir);
  EXPECT_EQ(seen.filename().string().rfind(".frame_0001.ply.tmp-", 0), 0u) << seen;
  EXPECT_NE(seen.extension(), ".ply");
  EXPECT_TRUE(is_temporary(seen));
  EXPECT_FALSE(is_temporary(dir / "frame_0001.ply"));
  EXPECT_FALSE(is_temporary(dir / ".hidden"));
  EXPECT_TRUE(fs::exists(dir / "frame_0001.ply"));
  EXPECT_EQ(observed, std::vector<fs::path>{dir / "frame_0001.ply"});
  fs::remove_all(dir);
}

TEST(Geometry, IcosphereMeasuresApproachTheSphere) {
  const Mesh m = twosq::testing::icosphere(5);
  // Inscribed polyhedron: area slightly below 4π (relative gap ~ edge² ≈ 1e-3 at 5 subdivisions).
  EXPECT_NEAR(surface_area(m), 4 * std::numbers::pi, 4 * std::numbers::pi * 2e-3);
  EXPECT_LT(surface_area(m), 4 * std::numbers::pi);
  EXPECT_NEAR(bounding_box_diagonal(m.vertices), 2 * std::sqrt(3.0), 1e-9);
  const Points n = vertex_normals(m);
  for (Index i = 0; i < m.num_vertices(); ++i) EXPECT_GT(n.row(i).dot(m.vertices.row(i)), 0.9999);
  EXPECT_LT(area_centroid(m).norm(), 1e-12);
}

TEST(Geometry, TriangleMeasures) {
  const Mesh m = triangle();
  EXPECT_DOUBLE_EQ(surface_area(m), 0.5);
  EXPECT_DOUBLE_EQ(mean_edge_length(m), (2 + std::sqrt(2.0)) / 3);
  const Points n = vertex_normals(m);
  for (Index i = 0; i < 3; ++i) EXPECT_EQ(n.row(i), Eigen::RowVector3d(0, 0, 1));
}

TEST(Deformation, ValidatesTimeAndFrameCount) {
  const auto d = twosq::testing::affine_deformation(2 * Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  const Points p = twosq::testing::icosphere(0).vertices;
  EXPECT_EQ(message_of([&] { d->positions(p, 1.5); }), "deformation time must lie in [0,1], got 1.500000");
  EXPECT_EQ(message_of([&] { d->trajectory(p, 1); }), "frame count must be at least 2, got 1");
  const auto frames = d->trajectory(p, 3);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_TRUE(frames[1].isApprox(1.5 * p));  // x + t (2x − x) at t = 1/2
}

TEST(NearestRows, ExactIsExactAndTheApproximateIndicesAgreeOnLowDimensions) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  FeatureMatrix data(500, 6), queries(300, 6);
  for (Index i = 0; i < data.size(); ++i) data.data()[i] = u(rng);
  for (Index i = 0; i < queries.size(); ++i) queries.data()[i] = u(rng);
  const std::vector<int> exact = nearest_rows(data, queries, {.threads = 2});
  const std::vector<int> tree = nearest_rows(data, queries, {.index = SearchIndex::kdtree, .checks = 512});
  const std::vector<int> clusters = nearest_rows(data, queries, {.index = SearchIndex::hierarchical, .checks = 512});
  int tree_agrees = 0, clusters_agree = 0;
  for (Index q = 0; q < queries.rows(); ++q) {
    Index best = 0;
    (data.rowwise() - queries.row(q)).rowwise().squaredNorm().minCoeff(&best);
    EXPECT_EQ(exact[std::size_t(q)], int(best));
    tree_agrees += tree[std::size_t(q)] == int(best);
    clusters_agree += clusters[std::size_t(q)] == int(best);
  }
  // 6-D, 512 checks of 500 points: approximate search misses at most a few.
  EXPECT_GE(tree_agrees, 290);
  EXPECT_GE(clusters_agree, 290);
}

TEST(NearestRows, ExactIsTheSameWithAnyThreadCount) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  FeatureMatrix data(2000, 40), queries(700, 40);
  for (Index i = 0; i < data.size(); ++i) data.data()[i] = u(rng);
  for (Index i = 0; i < queries.size(); ++i) queries.data()[i] = u(rng);
  EXPECT_EQ(nearest_rows(data, queries, {.threads = 1}), nearest_rows(data, queries, {.threads = 2}));
}

TEST(NearestRows, MismatchedDimensionsAreInputErrors) {
  EXPECT_EQ(twosq::test::error_text<InputError>(
                [] { nearest_rows(FeatureMatrix::Zero(4, 3), FeatureMatrix::Zero(2, 5), {}); }),
            "nearest-row search: data rows have 3 columns, queries 5");
  EXPECT_EQ(
      twosq::test::error_text<InputError>([] { nearest_rows(FeatureMatrix(0, 3), FeatureMatrix::Zero(2, 3), {}); }),
      "nearest-row search: no data rows");
}

FeatureMatrix random_rows(Index rows, Index cols, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  FeatureMatrix m(rows, cols);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

TEST(NearestRowsBothWays, IsTheTwoSearchesIndexForIndexAndTheSameWithAnyThreadCount) {
  // 5000 rows of b: more than one 4096-column tile; 600 of a: three 256-row blocks.
  const FeatureMatrix a = random_rows(600, 24, 7), b = random_rows(5000, 24, 8);
  const BothWays both = nearest_rows_both_ways(a, b, 2);
  EXPECT_EQ(both.a_to_b, nearest_rows(b, a, {.threads = 2}));
  EXPECT_EQ(both.b_to_a, nearest_rows(a, b, {.threads = 2}));
  const BothWays one = nearest_rows_both_ways(a, b, 1);
  EXPECT_EQ(one.a_to_b, both.a_to_b);
  EXPECT_EQ(one.b_to_a, both.b_to_a);
  // Against the brute force in double: the chosen row is the nearest up to float rounding.
  const Eigen::MatrixXd ad = a.cast<double>(), bd = b.cast<double>();
  for (Index i = 0; i < a.rows(); i += 7) {
    const Eigen::VectorXd d = (bd.rowwise() - ad.row(i)).rowwise().squaredNorm();
    EXPECT_LE(d[both.a_to_b[std::size_t(i)]], d.minCoeff() + 1e-5) << "row " << i << " of a";
  }
  for (Index j = 0; j < b.rows(); j += 31) {
    const Eigen::VectorXd d = (ad.rowwise() - bd.row(j)).rowwise().squaredNorm();
    EXPECT_LE(d[both.b_to_a[std::size_t(j)]], d.minCoeff() + 1e-5) << "row " << j << " of b";
  }
}

class NearestRowsBothWaysSides : public ::testing::TestWithParam<std::pair<int, int>> {};

// Side widths 3 (fused into the scan) and others (summed beforehand), alone and mixed.
INSTANTIATE_TEST_SUITE_P(Widths, NearestRowsBothWaysSides,
                         ::testing::Values(std::pair{3, 3}, std::pair{2, 5}, std::pair{1, 3}, std::pair{3, 16}));

TEST_P(NearestRowsBothWaysSides, EachDirectionAddsItsOwnSideCoordinates) {
  const auto [wu, wx] = GetParam();
  const FeatureMatrix a = random_rows(700, 10, 11), b = random_rows(900, 10, 12);
  const FeatureMatrix u = 2 * random_rows(700, wu, 13), v = 2 * random_rows(900, wu, 14);
  const FeatureMatrix x = 2 * random_rows(700, wx, 15), y = 2 * random_rows(900, wx, 16);
  const BothWays both = nearest_rows_both_ways(a, b, 2, {&u, &v}, {&x, &y});
  // The same as the two searches on the concatenated coordinates, up to float rounding.
  auto joined = [](const FeatureMatrix& p, const FeatureMatrix& q) {
    Eigen::MatrixXd m(p.rows(), p.cols() + q.cols());
    m << p.cast<double>(), q.cast<double>();
    return m;
  };
  const Eigen::MatrixXd au = joined(a, u), bv = joined(b, v), ax = joined(a, x), by = joined(b, y);
  int differ = 0;
  for (Index i = 0; i < a.rows(); ++i) {
    const Eigen::VectorXd d = (bv.rowwise() - au.row(i)).rowwise().squaredNorm();
    Index best = 0;
    d.minCoeff(&best);
    EXPECT_LE(d[both.a_to_b[std::size_t(i)]], d[best] + 1e-5) << "row " << i << " of a";
    differ += both.a_to_b[std::size_t(i)] != int(best);
  }
  for (Index j = 0; j < b.rows(); ++j) {
    const Eigen::VectorXd d = (ax.rowwise() - by.row(j)).rowwise().squaredNorm();
    Index best = 0;
    d.minCoeff(&best);
    EXPECT_LE(d[both.b_to_a[std::size_t(j)]], d[best] + 1e-5) << "row " << j << " of b";
    differ += both.b_to_a[std::size_t(j)] != int(best);
  }
  EXPECT_LE(differ, 2);  // near-ties only
  // The side coordinates matter: without them most rows find another match, in both directions.
  const BothWays plain = nearest_rows_both_ways(a, b, 2);
  int same = 0, same_back = 0;
  for (std::size_t i = 0; i < plain.a_to_b.size(); ++i) same += plain.a_to_b[i] == both.a_to_b[i];
  for (std::size_t j = 0; j < plain.b_to_a.size(); ++j) same_back += plain.b_to_a[j] == both.b_to_a[j];
  EXPECT_LT(same, 450);
  EXPECT_LT(same_back, 600);
  const BothWays one = nearest_rows_both_ways(a, b, 1, {&u, &v}, {&x, &y});
  EXPECT_EQ(one.a_to_b, both.a_to_b);
  EXPECT_EQ(one.b_to_a, both.b_to_a);
}

TEST(NearestRowsBothWays, TiesGoToTheLowestIndexInBothDirections) {
  FeatureMatrix a = FeatureMatrix::Zero(40, 5), b = FeatureMatrix::Zero(50, 5);
  a.row(3).setConstant(1);
  a.row(30).setConstant(1);  // a copy of row 3
  b.row(7).setConstant(1);
  b.row(45).setConstant(1);  // a copy of row 7
  const BothWays both = nearest_rows_both_ways(a, b, 2);
  for (Index i = 0; i < a.rows(); ++i) EXPECT_EQ(both.a_to_b[std::size_t(i)], (i == 3 || i == 30) ? 7 : 0);
  for (Index j = 0; j < b.rows(); ++j) EXPECT_EQ(both.b_to_a[std::size_t(j)], (j == 7 || j == 45) ? 3 : 0);
}

TEST(NearestRowsBothWays, BadShapesAreInputErrors) {
  const FeatureMatrix a = FeatureMatrix::Zero(4, 3), b = FeatureMatrix::Zero(6, 3), c = FeatureMatrix::Zero(6, 2);
  const FeatureMatrix u = FeatureMatrix::Zero(4, 2), v = FeatureMatrix::Zero(6, 2), w = FeatureMatrix::Zero(5, 2);
  const FeatureMatrix wide_a = FeatureMatrix::Zero(4, 17), wide_b = FeatureMatrix::Zero(6, 17);
  using twosq::test::error_text;
  EXPECT_EQ(error_text<InputError>([&] { nearest_rows_both_ways(a, c, 1); }),
            "nearest-row search (both ways): the rows of a have 3 columns, those of b 2");
  EXPECT_EQ(error_text<InputError>([&] { nearest_rows_both_ways(FeatureMatrix(0, 3), b, 1); }),
            "nearest-row search (both ways): no rows");
  EXPECT_EQ(error_text<InputError>([&] {
              nearest_rows_both_ways(a, b, 1, {&u, nullptr});
            }),
            "nearest-row search (both ways): a->b side coordinates need both the a and the b rows");
  EXPECT_EQ(error_text<InputError>([&] {
              nearest_rows_both_ways(a, b, 1, {}, {&u, &w});
            }),
            "nearest-row search (both ways): b->a side coordinates have 4 and 5 rows, the searched rows 4 and 6");
  EXPECT_EQ(error_text<InputError>([&] {
              nearest_rows_both_ways(a, b, 1, {&u, &b});
            }),
            "nearest-row search (both ways): a->b side coordinates have 2 and 3 columns");
  EXPECT_EQ(error_text<InputError>([&] {
              nearest_rows_both_ways(a, b, 1, {&wide_a, &wide_b});
            }),
            "nearest-row search (both ways): a->b side coordinates have 17 columns, at most 16 are accepted");
  EXPECT_EQ(nearest_rows_both_ways(a, b, 1, {&u, &v}).a_to_b.size(), 4u);
}

TEST(DenseMultiply, EveryTransposeAgainstDoublePrecision) {
  const FeatureMatrix a = random_rows(300, 40, 21), b = random_rows(300, 40, 22), c = random_rows(40, 70, 23);
  const Eigen::MatrixXd ad = a.cast<double>(), bd = b.cast<double>(), cd = c.cast<double>();
  auto near = [](const FeatureMatrix& got, const Eigen::MatrixXd& want) {
    ASSERT_EQ(got.rows(), want.rows());
    ASSERT_EQ(got.cols(), want.cols());
    EXPECT_LT((got.cast<double>() - want).cwiseAbs().maxCoeff(), 1e-4);
  };
  near(multiply(a, false, c, false, 2), ad * cd);                        // 300×40 · 40×70
  near(multiply(a, false, b, true, 2), ad * bd.transpose());             // 300×40 · (300×40)ᵀ
  near(multiply(a, true, b, false, 1), ad.transpose() * bd);             // (300×40)ᵀ · 300×40
  near(multiply(c, true, a, true, 1), cd.transpose() * ad.transpose());  // (40×70)ᵀ · (300×40)ᵀ
  EXPECT_TRUE(multiply(FeatureMatrix(5, 0), false, FeatureMatrix(0, 4), false).isZero());
  EXPECT_EQ(multiply(FeatureMatrix(5, 0), false, FeatureMatrix(0, 4), false).rows(), 5);
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { multiply(a, false, b, false); }),
            "dense product: 300x40 times 300x40 (the inner dimensions differ)");
}

TEST(VertexBlend, SitesKeepTheirDisplacementAndMidpointsAverage) {
  Points sites(3, 3);
  sites << 0, 0, 0, 1, 0, 0, 10, 0, 0;
  Points displacement(3, 3);
  displacement << 1, 0, 0, 0, 1, 0, 0, 0, 1;
  const VertexBlend on_sites(sites, sites, 2);
  EXPECT_TRUE(on_sites.apply(displacement).isApprox(displacement, 1e-9));  // a point on a site moves with it
  Points mid(1, 3);
  mid << 0.5, 0, 0;  // equidistant from the two nearest sites: their mean
  EXPECT_TRUE(VertexBlend(sites, mid, 2).apply(displacement).isApprox(Eigen::RowVector3d(0.5, 0.5, 0)));
  EXPECT_EQ(twosq::test::error_text([&] { on_sites.apply(Points::Zero(2, 3)); }),
            "vertex blend: 2 displacements for 3 sites");
}

// A strip of two triangles: 0-1-2 and 1-3-2, unit edges along x.
Mesh strip() {
  Mesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0;
  m.triangles.resize(2, 3);
  m.triangles << 0, 1, 2, 1, 3, 2;
  return m;
}

TEST(ClosedLoop, LoopDistancesSurvivorsAndThePapersConfidence) {
  const Mesh m = strip();
  // forward: 0→0, 1→1, 2→2, 3→3; backward sends 1 back to 0 (loop 1) and 3 back to 0 (loop √2).
  const std::vector<int> forward{0, 1, 2, 3}, backward{0, 0, 2, 0};
  const ClosedLoopResult r = closed_loop_check(m, m, forward, backward, {.threshold = 1.2});
  EXPECT_DOUBLE_EQ(r.loop_distance[1], 1.0);
  EXPECT_DOUBLE_EQ(r.loop_distance[3], std::sqrt(2.0));
  EXPECT_DOUBLE_EQ(r.max_loop_distance, std::sqrt(2.0));
  ASSERT_EQ(r.correspondences.size(), 3);  // 0, 1, 2 survive (D < 1.2); 3 does not
  EXPECT_EQ(r.correspondences.source, Eigen::Vector3i(0, 1, 2));
  // C = (δ − D) / max D, clamped to [0, 1]: (1.2 − 0)/√2 → 0.849, (1.2 − 1)/√2 → 0.141.
  EXPECT_NEAR(r.correspondences.confidence[0], 1.2 / std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(r.correspondences.confidence[1], 0.2 / std::sqrt(2.0), 1e-6);
  // Along edges, 3 → 0 is 2 (3-1-0), so with δ = 2.5 it survives and the maximum is 2.
  const ClosedLoopResult g =
      closed_loop_check(m, m, forward, backward, {.threshold = 2.5, .distance = LoopDistance::geodesic});
  EXPECT_DOUBLE_EQ(g.loop_distance[3], 2.0);
  EXPECT_EQ(g.correspondences.size(), 4);
  // Mutual keeps only exact loops.
  EXPECT_EQ(closed_loop_check(m, m, forward, backward, {.threshold = 9, .mutual = true}).correspondences.size(), 2);
}

TEST(ClosedLoop, MapsOfTheWrongSizeOrOutOfRangeAreInputErrors) {
  const Mesh m = strip();
  EXPECT_EQ(twosq::test::error_text<InputError>([&] {
              closed_loop_check(m, m, {0, 1}, {0, 1, 2, 3}, {.threshold = 1});
            }),
            "closed-loop check: the forward map has 2 entries, expected 4");
  EXPECT_EQ(twosq::test::error_text<InputError>([&] {
              closed_loop_check(m, m, {0, 1, 2, 7}, {0, 1, 2, 3}, {.threshold = 1});
            }),
            "closed-loop check: the forward map sends vertex 3 to 7, outside [0, 4) (−1: no match)");
}

TEST(ClosedLoop, UnmatchedVerticesHaveNoLoopAndDoNotSurvive) {
  const Mesh m = strip();
  // Vertex 1 has no match; vertex 3's target (2) has none back.
  const ClosedLoopResult r = closed_loop_check(m, m, {0, -1, 2, 2}, {0, 1, -1, 3}, {.threshold = 9});
  EXPECT_TRUE(std::isinf(r.loop_distance[1]));
  EXPECT_TRUE(std::isinf(r.loop_distance[2]));
  EXPECT_TRUE(std::isinf(r.loop_distance[3]));
  ASSERT_EQ(r.correspondences.size(), 1);
  EXPECT_EQ(r.correspondences.source[0], 0);
}

TEST(ClosedLoop, RelativeThresholdAndTheNoSurvivorsMessage) {
  const Mesh m = strip();  // area 1
  const ClosedLoopParams params{.threshold = 0.5, .unit = LengthUnit::sqrt_area, .distance = LoopDistance::euclidean};
  EXPECT_DOUBLE_EQ(params.on(m).threshold, 0.5);
  const ClosedLoopParams diagonal{.threshold = 0.5, .unit = LengthUnit::bbox_diagonal};
  EXPECT_DOUBLE_EQ(diagonal.on(m).threshold, 0.5 * std::sqrt(2.0));
  const ClosedLoopResult r = closed_loop_check(m, m, {3, 3, 3, 3}, {1, 1, 1, 1}, params.on(m));
  ASSERT_EQ(r.correspondences.size(), 1);  // only vertex 1 closes its loop
  // identity there, then swapped in pairs back: every loop is one edge long.
  const ClosedLoopResult none = closed_loop_check(m, m, {0, 1, 2, 3}, {1, 0, 3, 2}, params.on(m));
  EXPECT_EQ(none.correspondences.size(), 0);
  EXPECT_EQ(std::string(no_survivors_error("demo", params, none, " or set x: y").what()),
            "demo: no correspondence survived the closed-loop check (δ = 0.5 × √area = 0.5; the smallest loop "
            "distance is 1); loosen 'closed_loop_threshold' or set x: y");
}

TEST(JointPca, FindsTheSharedPlaneAndExpressesBothSetsInOneBasis) {
  // Two point sets on the same tilted plane in 4-D (different points, different offsets along it): two
  // components carry all the variance, distances within and across the sets are kept, and the result does not
  // depend on which set comes first beyond swapping the outputs.
  std::mt19937 rng(3);
  std::normal_distribution<float> normal;
  Eigen::Matrix<float, 2, 4> plane;
  plane << 1, 2, 0, -1, 0, 1, 3, 1;
  auto sample = [&](int n, float shift) {
    FeatureMatrix p(n, 4);
    for (int i = 0; i < n; ++i) p.row(i) = (Eigen::RowVector2f(normal(rng) + shift, 2 * normal(rng)) * plane);
    return p;
  };
  const FeatureMatrix a = sample(200, 0.f), b = sample(150, 1.5f);
  const JointPca pca = joint_pca(a, b, 2);
  ASSERT_EQ(pca.a.cols(), 2);
  ASSERT_EQ(pca.b.rows(), 150);
  EXPECT_NEAR(pca.explained.sum(), 1.0, 1e-6);
  EXPECT_GE(pca.explained(0), pca.explained(1));
  EXPECT_NEAR((a.row(3) - b.row(7)).norm(), (pca.a.row(3) - pca.b.row(7)).norm(), 1e-3);
  EXPECT_NEAR((a.row(10) - a.row(11)).norm(), (pca.a.row(10) - pca.a.row(11)).norm(), 1e-3);
  const JointPca swapped = joint_pca(b, a, 2);
  EXPECT_LT((swapped.a - pca.b).cwiseAbs().maxCoeff(), 1e-3f);
  EXPECT_LT((swapped.b - pca.a).cwiseAbs().maxCoeff(), 1e-3f);
  // The joint mean is the origin.
  EXPECT_LT((pca.a.colwise().sum() + pca.b.colwise().sum()).cwiseAbs().maxCoeff(), 1e-2f);
}

TEST(JointPca, BadSizesAreInputErrors) {
  const FeatureMatrix a = FeatureMatrix::Random(5, 3), b = FeatureMatrix::Random(5, 4);
  EXPECT_EQ(twosq::testing::error_text<InputError>([&] { joint_pca(a, b, 2); }),
            "joint PCA: the features have 3 and 4 columns");
  EXPECT_EQ(twosq::testing::error_text<InputError>([&] { joint_pca(a, a, 4); }),
            "joint PCA to 4 dimensions: the features have 3 (the kept dimensions must be 1 to 3)");
}
