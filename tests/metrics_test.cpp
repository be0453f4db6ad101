// The metric stages (plugins/metrics) on fixtures with known answers, constructed through the harness exactly as
// `twosq` constructs them, plus the SDK conformance suite.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "test_support.hpp"
#include "twosq/format.hpp"
#include "twosq/geometry.hpp"
#include "twosq/meshio/mesh_io.hpp"
#include "twosq/testing/conformance.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::testing::affine_deformation;
using twosq::testing::create;
using twosq::testing::icosphere;

namespace {

const fs::path& fixture_dir() {
  static const fs::path dir = [] {
    const fs::path d = fs::temp_directory_path() / ("twosq_metrics_test_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

fs::path write_fixture(const std::string& name, const Mesh& mesh) {
  const fs::path p = fixture_dir() / name;
  write_mesh(p, mesh);
  return p;
}

/// A unit square in z = `z`, split into 2 × n × n triangles.
Mesh square(double z, int n = 8) {
  Mesh m;
  m.vertices.resize((n + 1) * (n + 1), 3);
  for (int i = 0; i <= n; ++i)
    for (int j = 0; j <= n; ++j) m.vertices.row(i * (n + 1) + j) << double(j) / n, double(i) / n, z;
  m.triangles.resize(2 * n * n, 3);
  for (int i = 0, f = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int a = i * (n + 1) + j, b = a + 1, c = a + n + 1, d = c + 1;
      m.triangles.row(f++) << a, b, d;
      m.triangles.row(f++) << a, d, c;
    }
  return m;
}

std::string params_of(const std::vector<fs::path>& truth, const std::vector<double>& times,
                      const std::string& more = "") {
  std::string g, t;
  for (const auto& p : truth) g += (g.empty() ? "" : ", ") + ("'" + p.string() + "'");
  for (double x : times) t += (t.empty() ? "" : ", ") + format_number(x, 12);
  return "{ground_truth: [" + g + "], times: [" + t + "]" + (more.empty() ? "" : ", " + more) + "}";
}

Evaluation evaluate(Metric& m, const Deformation& d, const Mesh& source) {
  BasicContext context({}, /*seed=*/3, /*threads=*/2);
  return m.evaluate(MetricInputs{.deformation = &d, .source = &source}, context);
}

}  // namespace

// ---- vertex_error ------------------------------------------------------------------------------------------

TEST(VertexError, IsZeroOnTheTrueFramesAndTheOffsetOverTheDiagonalOtherwise) {
  const Mesh s = icosphere(2);
  const Eigen::Matrix3d a = Eigen::Vector3d(1.5, 1.0, 0.8).asDiagonal();
  const auto d = affine_deformation(a, Eigen::Vector3d(0.3, 0, 0));
  // The true frames at t = 0.5 and 1, and the frame at 1 shifted by 0.1 along y.
  const Mesh half = moved(s, d->positions(s.vertices, 0.5)), end = moved(s, d->positions(s.vertices, 1.0));
  Mesh shifted = end;
  shifted.vertices.col(1).array() += 0.1;
  auto m = create<Metric>("vertex_error", params_of({write_fixture("half.ply", half), write_fixture("end.ply", end),
                                                     write_fixture("shifted.ply", shifted)},
                                                    {0.5, 1.0, 1.0}));
  const Evaluation e = evaluate(*m, *d, s);
  ASSERT_EQ(e.times, (std::vector<double>{0.5, 1.0, 1.0}));
  const auto& per = e.per_frame.at("vertex_error");
  EXPECT_NEAR(per[0], 0, 1e-6);  // the PLY stores float coordinates
  EXPECT_NEAR(per[1], 0, 1e-6);
  EXPECT_NEAR(per[2], 0.1 / bounding_box_diagonal(shifted.vertices), 1e-6);
  EXPECT_NEAR(e.summary.at("vertex_error"), per[2] / 3, 1e-6);
  EXPECT_NEAR(e.summary.at("vertex_error_max"), 0.1 / bounding_box_diagonal(shifted.vertices), 1e-6);
}

TEST(VertexError, NamesAMeshWithAnotherVertexCount) {
  const Mesh s = icosphere(2);
  const fs::path other = write_fixture("other.ply", icosphere(1));
  auto m = create<Metric>("vertex_error", params_of({other}, {1.0}));
  const auto d = affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  EXPECT_EQ(twosq::test::error_text([&] { evaluate(*m, *d, s); }),
            "vertex_error: " + other.string() +
                " has 42 vertices, the source mesh 162 (vertex_error compares vertex i " +
                "with vertex i; use chamfer for other meshes)");
}

TEST(VertexError, NeedsOneTimePerMeshAndReadableFiles) {
  const fs::path a = write_fixture("a.ply", icosphere(1));
  // "<test>:1:C: params.times: …", C the column of `times` after the fixture's (pid-dependent) paths.
  const std::string mismatch = twosq::test::error_text([&] {
    create<Metric>("vertex_error", params_of({a, a}, {0.5}));
  });
  ASSERT_NE(mismatch.find(": params.times: "), std::string::npos) << mismatch;
  EXPECT_EQ(mismatch.substr(mismatch.find(": params.times: ")),
            ": params.times: 1 times for 2 ground-truth meshes (one time per mesh)");
  EXPECT_NE(twosq::test::error_text([&] {
              create<Metric>("vertex_error", params_of({fixture_dir() / "no.ply"}, {1}));
            }).find("ground-truth mesh"),
            std::string::npos);
  EXPECT_NE(twosq::test::error_text([&] {
              create<Metric>("vertex_error", params_of({a}, {1.5}));
            }).find("violates the constraint 0 <= times <= 1"),
            std::string::npos);
  const std::string none = twosq::test::error_text([&] { create<Metric>("chamfer", params_of({}, {})); });
  ASSERT_NE(none.find(": params."), std::string::npos) << none;
  EXPECT_EQ(none.substr(none.find(": params.")),
            ": params.ground_truth: no ground-truth mesh given (at least one is needed)");
}

// ---- chamfer and hausdorff ---------------------------------------------------------------------------------

TEST(Chamfer, TwoParallelSquaresAreTheirDistanceApart) {
  // The frame: the unit square at z = 0, not moved; the truth: the same square at z = 0.1. Every sample's nearest
  // sample on the other square is 0.1 away plus a little (the samples' spacing, ~0.005 at 40000 samples).
  const Mesh s = square(0);
  const auto d = affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  const fs::path truth = write_fixture("square.ply", square(0.1));
  const double diag = std::sqrt(2.0 + 0.0);  // the truth's bounding box: 1 × 1 × 0
  auto c = create<Metric>("chamfer", params_of({truth}, {1.0}, "samples: 40000"));
  const Evaluation e = evaluate(*c, *d, s);
  EXPECT_NEAR(e.summary.at("chamfer"), 0.1 / diag, 0.002 / diag);
  EXPECT_NEAR(e.summary.at("chamfer_squared"), 0.01 / (diag * diag), 0.0005 / (diag * diag));
  auto h = create<Metric>("hausdorff", params_of({truth}, {1.0}, "samples: 40000"));
  const Evaluation f = evaluate(*h, *d, s);
  EXPECT_GE(f.summary.at("hausdorff"), 0.1 / diag);
  EXPECT_NEAR(f.summary.at("hausdorff"), 0.1 / diag, 0.01 / diag);
  // On the frame moved onto the truth (t = 1 of a 0.1 lift), the distances are the samples' spacing only.
  const auto lift = affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 0.1));
  EXPECT_LT(evaluate(*c, *lift, s).summary.at("chamfer"), 0.004 / diag);
}

TEST(Chamfer, IsTheSameUnderTheSameSeed) {
  const Mesh s = icosphere(2);
  const auto d = affine_deformation(Eigen::Matrix3d::Identity() * 1.2, Eigen::Vector3d::Zero());
  auto c = create<Metric>("chamfer", params_of({write_fixture("sphere.ply", icosphere(3))}, {0.5}, "samples: 2000"));
  EXPECT_EQ(evaluate(*c, *d, s).summary, evaluate(*c, *d, s).summary);
}

// ---- area_deviation ----------------------------------------------------------------------------------------

TEST(AreaDeviation, IsTheStandardDeviationOfTheAreasOverTheirMean) {
  // x(t) = (1 + t) x: the areas at t = 0, ½, 1 are a, 2.25 a, 4 a.
  const Mesh s = icosphere(2);
  const auto d = affine_deformation(Eigen::Matrix3d::Identity() * 2, Eigen::Vector3d::Zero());
  auto m = create<Metric>("area_deviation", "{frames: 3}");
  const Evaluation e = evaluate(*m, *d, s);
  const double mean = (1 + 2.25 + 4) / 3;
  const double sigma = std::sqrt((std::pow(1 - mean, 2) + std::pow(2.25 - mean, 2) + std::pow(4 - mean, 2)) / 3);
  EXPECT_NEAR(e.summary.at("area_deviation"), sigma / mean, 1e-12);
  const double a = surface_area(s);
  ASSERT_EQ(e.per_frame.at("surface_area").size(), 3u);
  EXPECT_NEAR(e.per_frame.at("surface_area")[1], 2.25 * a, 1e-9 * a);
  EXPECT_EQ(e.times, (std::vector<double>{0, 0.5, 1}));
  // A rigid motion keeps the area: σ = 0.
  const auto turn =
      affine_deformation(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()).toRotationMatrix(), Eigen::Vector3d(1, 2, 3));
  EXPECT_GT(evaluate(*m, *turn, s).summary.at("area_deviation"), 0);  // the chord of a turn is not rigid
  const auto shift = affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 2, 3));
  EXPECT_NEAR(evaluate(*m, *shift, s).summary.at("area_deviation"), 0, 1e-12);
}

TEST(AreaDeviation, ReportsTheTruthsDeviationWhenGiven) {
  const Mesh s = icosphere(2);
  Mesh big = s;
  big.vertices *= 2;  // area × 4
  auto m = create<Metric>("area_deviation",
                          params_of({write_fixture("s.ply", s), write_fixture("big.ply", big)}, {0, 1}, "frames: 2"));
  const auto d = affine_deformation(Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  EXPECT_NEAR(evaluate(*m, *d, s).summary.at("truth_area_deviation"), 1.5 / 2.5,
              1e-6);  // areas a, 4a: σ 1.5a, mean 2.5a
}

// ---- correspondence_error ----------------------------------------------------------------------------------

namespace {
fs::path write_ids(const std::string& name, const std::vector<int>& zero_based) {
  const fs::path p = fixture_dir() / name;
  std::ofstream out(p);
  for (int id : zero_based) out << id + 1 << "\n";  // one-based, as .vts files
  return p;
}
Correspondences pairs_of(const std::vector<int>& target_of) {
  Correspondences c;
  c.source.resize(Index(target_of.size())), c.target.resize(Index(target_of.size()));
  c.confidence = decltype(c.confidence)::Ones(Index(target_of.size()));
  for (std::size_t i = 0; i < target_of.size(); ++i) c.source[Index(i)] = int(i), c.target[Index(i)] = target_of[i];
  return c;
}
Evaluation match_error(Metric& m, const Mesh& source, const Mesh& target, const Correspondences& c) {
  BasicContext context({}, 0, 2);
  return m.evaluate(MetricInputs{.source = &source, .target = &target, .correspondences = &c}, context);
}
}  // namespace

TEST(CorrespondenceError, TheTrueMapScoresZeroAndItsMirrorImageIsAllFlipped) {
  const Mesh sphere = icosphere(3);  // 642 vertices, symmetric under x -> -x
  const Index n = sphere.num_vertices();
  std::vector<int> identity(static_cast<std::size_t>(n)), mirror(static_cast<std::size_t>(n));
  for (Index i = 0; i < n; ++i) {
    identity[std::size_t(i)] = int(i);
    const Eigen::RowVector3d m(-sphere.vertices(i, 0), sphere.vertices(i, 1), sphere.vertices(i, 2));
    Index j = 0;
    (sphere.vertices.rowwise() - m).rowwise().squaredNorm().minCoeff(&j);
    mirror[std::size_t(i)] = int(j);
  }
  const fs::path ids = write_ids("identity.vts", identity), sym = write_ids("mirror.sym.vts", mirror);
  auto m = create<Metric>("correspondence_error", "{source_truth: '" + ids.string() + "', target_truth: '" +
                                                      ids.string() + "', target_symmetric_truth: '" + sym.string() +
                                                      "', thresholds: [0, 0.05]}");
  const Evaluation truth = match_error(*m, sphere, sphere, pairs_of(identity));
  EXPECT_NEAR(truth.summary.at("mean_error"), 0, 1e-9);
  EXPECT_EQ(truth.summary.at("coverage"), 1);
  EXPECT_EQ(truth.summary.at("accuracy_at_0"), 1);
  EXPECT_EQ(truth.summary.at("flip_share"), 0);
  const Evaluation flipped = match_error(*m, sphere, sphere, pairs_of(mirror));
  EXPECT_NEAR(flipped.summary.at("mean_error_vs_symmetric"), 0, 1e-9);
  EXPECT_GT(flipped.summary.at("mean_error"), 0.1);  // the mirror image of a sphere's point is far from it
  // Every vertex off the mirror plane is closer to its mirrored truth; those on it are their own mirror image.
  Index on_plane = 0;
  for (Index i = 0; i < n; ++i) on_plane += mirror[std::size_t(i)] == int(i);
  EXPECT_NEAR(flipped.summary.at("flip_share"), 1 - double(on_plane) / double(n), 1e-12);
  EXPECT_LT(flipped.summary.at("accuracy_at_0.05"), 0.2);
}

TEST(CorrespondenceError, AMapTurnedAQuarterScoresTheArcsOverTheSquareRootOfTheArea) {
  // Each vertex of a unit icosphere sent to the vertex nearest to it turned 90° about z: the geodesic between the
  // two is (nearly) their great-circle arc. The heat method is a few % off at such distances (more near the source).
  const Mesh sphere = icosphere(3);
  const Index n = sphere.num_vertices();
  std::vector<int> identity(static_cast<std::size_t>(n)), turned(static_cast<std::size_t>(n));
  const Eigen::Matrix3d quarter = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  double arcs = 0;
  for (Index i = 0; i < n; ++i) {
    identity[std::size_t(i)] = int(i);
    const Eigen::RowVector3d r = (quarter * sphere.vertices.row(i).transpose()).transpose();
    Index j = 0;
    (sphere.vertices.rowwise() - r).rowwise().squaredNorm().minCoeff(&j);
    turned[std::size_t(i)] = int(j);
    const Eigen::Vector3d a = sphere.vertices.row(i).normalized(), b = sphere.vertices.row(j).normalized();
    arcs += std::acos(std::clamp(a.dot(b), -1.0, 1.0));
  }
  const fs::path ids = write_ids("identity3.vts", identity);
  auto m = create<Metric>("correspondence_error",
                          "{source_truth: '" + ids.string() + "', target_truth: '" + ids.string() + "'}");
  const Evaluation e = match_error(*m, sphere, sphere, pairs_of(turned));
  const double expected = arcs / double(n) / std::sqrt(surface_area(sphere));
  EXPECT_NEAR(e.summary.at("mean_error"), expected, 0.05 * expected);
  EXPECT_EQ(e.summary.count("flip_share"), 0u);
  // Half the rows unmatched: coverage ½.
  Correspondences half = pairs_of(turned);
  half.source.conservativeResize(n / 2), half.target.conservativeResize(n / 2);
  half.confidence.conservativeResize(n / 2);
  EXPECT_NEAR(match_error(*m, sphere, sphere, half).summary.at("coverage"), double(n / 2) / double(n), 1e-12);
}

TEST(CorrespondenceError, RejectsCorrespondencesOutsideTheMeshes) {
  const Mesh s = icosphere(1);
  const fs::path ids = write_ids("three.vts", {0, 1, 2});
  auto m = create<Metric>("correspondence_error",
                          "{source_truth: '" + ids.string() + "', target_truth: '" + ids.string() + "'}");
  EXPECT_THROW(match_error(*m, s, s, pairs_of({0, 1, 42})), InputError);
}

TEST(CorrespondenceError, NamesTheBadLineOfATruthFile) {
  const fs::path bad = fixture_dir() / "bad.vts";
  std::ofstream(bad) << "1\n2\nthree\n";
  const fs::path good = write_ids("good.vts", {0, 1, 2});
  auto m = create<Metric>("correspondence_error",
                          "{source_truth: '" + bad.string() + "', target_truth: '" + good.string() + "'}");
  const Mesh s = icosphere(1);
  EXPECT_EQ(twosq::test::error_text<InputError>([&] {
              match_error(*m, s, s, pairs_of({0, 1, 2}));
            }),
            bad.string() + ":3: 'three' is not a one-based vertex id");
  std::ofstream(bad) << "1\n2\n999\n";
  EXPECT_EQ(twosq::test::error_text<InputError>([&] {
              match_error(*m, s, s, pairs_of({0, 1, 2}));
            }),
            "correspondence_error: " + bad.string() + " names vertex 998 (zero-based) of a mesh with 42 vertices");
}

TEST(Metrics, AMetricWithoutItsInputsIsAnInputError) {
  auto m = create<Metric>("area_deviation");
  BasicContext context;
  EXPECT_EQ(twosq::test::error_text<InputError>([&] { m->evaluate(MetricInputs{}, context); }),
            "metric: its input 'deformation' is not given");
}

// ---- conformance -------------------------------------------------------------------------------------------

namespace {
// The conformance fixtures' target (a stretched, turned, shifted icosphere) as the ground truth at t = 1.
std::string conformance_truth() {
  const twosq::testing::ConformanceCase c;
  return params_of({write_fixture("conformance_target.ply", c.target())}, {1.0});
}
// Identity pairs over the fixtures' 162 vertices.
std::string conformance_ids() {
  std::vector<int> ids(162);
  for (int i = 0; i < 162; ++i) ids[std::size_t(i)] = i;
  const fs::path p = write_ids("conformance.vts", ids);
  return "{source_truth: '" + p.string() + "', target_truth: '" + p.string() + "'}";
}
}  // namespace

TWOSQ_CONFORMANCE(Metrics,
                  twosq::testing::ConformanceCase{
                      .type = "vertex_error",
                      .params = conformance_truth(),
                      .bad_params = {{"{ground_truth: [a.ply]}", "missing required parameter 'times'"}}},
                  twosq::testing::ConformanceCase{
                      .type = "chamfer",
                      .params = conformance_truth(),
                      .bad_params = {{"{ground_truth: [], times: [], samples: 0}", "samples = 0 violates"}}},
                  twosq::testing::ConformanceCase{.type = "hausdorff", .params = conformance_truth()},
                  twosq::testing::ConformanceCase{.type = "area_deviation",
                                                  .bad_params = {{"{frames: 1}", "frames = 1 violates"}}},
                  twosq::testing::ConformanceCase{
                      .type = "correspondence_error",
                      .params = conformance_ids(),
                      .bad_params = {{"{source_truth: a.vts}", "missing required parameter 'target_truth'"}}});
