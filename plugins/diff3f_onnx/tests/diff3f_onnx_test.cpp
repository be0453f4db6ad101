// `diff3f_onnx`, constructed through the harness as `twosq` constructs it, on networks whose answers are known
// (tests/models/make_onnx_models.py): the identity on the normal-map channels gives the vertex normals, a constant
// network constant features, tiling gives what one view per call gives; the renderer against analytic answers;
// a mesh no view sees and a model that does not fit its card are exact errors; the conformance suite.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/render/render.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"

using namespace twosq;
using twosq::testing::create;
using twosq::testing::icosphere;
namespace diff3f = twosq::render;

namespace {

const std::string kModels = TWOSQ_TEST_ONNX_MODELS;

std::string params(const std::string& card, const std::string& extra = "") {
  return "{model: " + kModels + "/" + card + ".yaml" + (extra.empty() ? "" : ", " + extra) + "}";
}

struct Described {
  Features features;
  BasicContext context{{}, 0, 2};
};

Described describe(const std::string& p, const Mesh& mesh) {
  Described run;
  run.features = create<Descriptor>("diff3f_onnx", p)->describe(mesh, run.context);
  return run;
}

/// Angles (degrees) between each vertex's 3-D feature and its vertex normal.
std::vector<double> normal_angles(const Features& f, const Mesh& mesh) {
  const Points n = vertex_normals(mesh);
  std::vector<double> out;
  for (Index i = 0; i < mesh.num_vertices(); ++i) {
    const Eigen::Vector3d a = f.values.row(i).cast<double>().transpose().normalized();
    out.push_back(std::acos(std::clamp(a.dot(n.row(i).transpose()), -1.0, 1.0)) * 180 / std::numbers::pi);
  }
  return out;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}

/// A mesh with distinct features everywhere: a sphere squashed and sheared (so no two regions look alike).
Mesh blob() {
  Mesh m = icosphere(3);
  for (Index i = 0; i < m.num_vertices(); ++i) {
    const Eigen::RowVector3d p = m.vertices.row(i);
    m.vertices.row(i) = Eigen::RowVector3d(1.3 * p.x() + 0.2 * p.y(), 0.8 * p.y(), p.z() + 0.3 * p.x() * p.x());
  }
  m.normals.resize(0, 3);  // the sphere's no longer fit
  return m;
}

}  // namespace

TEST(Diff3fRender, TheSilhouetteOfASphereAndItsDepthAreAnalytic) {
  const Mesh sphere = icosphere(5);
  const diff3f::Renderer renderer(sphere, vertex_normals(sphere), 2);
  const double d = 3.0;
  const diff3f::Camera camera = diff3f::Camera::look_at({0, 0, d}, {0, 0, 0}, 90.0);
  const diff3f::View view = renderer.render(camera, 128);
  // A unit sphere at distance d under a 90° field of view covers the disc of angular radius asin(1/d):
  // π tan²(asin(1/d)) / 4 of the image plane's [−1, 1]² square.
  const double t = std::tan(std::asin(1.0 / d));
  EXPECT_NEAR(double(view.foreground()) / (128.0 * 128.0), std::numbers::pi * t * t / 4.0, 0.01);
  // The centre pixel sees the near pole: depth d − 1, normal +z, grey 0.8 (light along the normal).
  const std::size_t centre = 64 * 128 + 64;
  EXPECT_NEAR(view.depth[centre], d - 1.0, 0.01);
  EXPECT_GT(view.normal[centre].z(), 0.999f);
  EXPECT_NEAR(view.grey[centre], 0.8f, 0.002f);
  // Barycentrics rebuild the hit point.
  const int f = view.triangle[centre];
  const Eigen::Vector3d p = (1.0 - view.u[centre] - view.v[centre]) * sphere.vertices.row(sphere.triangles(f, 0)) +
                            view.u[centre] * sphere.vertices.row(sphere.triangles(f, 1)) +
                            view.v[centre] * sphere.vertices.row(sphere.triangles(f, 2));
  EXPECT_LT((p - view.point[centre].cast<double>()).norm(), 1e-5);
}

TEST(Diff3fRender, TheViewGridIsDiff3FsElevationAzimuthGrid) {
  const auto cameras = diff3f::view_grid(10, 10, Eigen::Vector3d(1, 2, 3), 2.0, 90.0);
  ASSERT_EQ(cameras.size(), 100u);
  for (const auto& c : cameras) {
    EXPECT_NEAR((c.eye - Eigen::Vector3d(1, 2, 3)).norm(), 2.0, 1e-12);
    EXPECT_NEAR(c.right.dot(c.forward), 0.0, 1e-12);
    EXPECT_NEAR(c.down.dot(c.forward), 0.0, 1e-12);
  }
  // Elevation 36°, azimuth 72° is camera 1·10 + 2.
  const double e = 36 * std::numbers::pi / 180, a = 72 * std::numbers::pi / 180;
  EXPECT_LT((cameras[12].eye - Eigen::Vector3d(1, 2, 3) -
             2.0 * Eigen::Vector3d(std::cos(e) * std::sin(a), std::sin(e), std::cos(e) * std::cos(a)))
                .norm(),
            1e-12);
}

TEST(Diff3fOnnx, TheIdentityOnTheNormalMapGivesTheVertexNormals) {
  const Mesh mesh = blob();
  // 32 px views, 2 × 2 per 64 px input: 25 calls for the 100 views.
  const Described tiled = describe(params("normals", "resolution: 32"), mesh);
  ASSERT_EQ(tiled.features.dimension(), 3);
  EXPECT_EQ(tiled.context.metrics().at("views"), 100);
  EXPECT_EQ(tiled.context.metrics().at("network_calls"), 25);
  // Progress after each network call: 4, 8, … 100 views.
  const auto& progress = tiled.context.progress_reports();
  ASSERT_EQ(progress.size(), 25u);
  EXPECT_EQ(progress[0].task, "views");
  EXPECT_EQ(progress[0].done, 4);
  EXPECT_EQ(progress.back().done, 100);
  EXPECT_EQ(progress.back().total, 100);
  // Measured: mean 0.35°, largest 1.25° (642 vertices, 32 px views).
  const std::vector<double> angles = normal_angles(tiled.features, mesh);
  EXPECT_LT(mean(angles), 1.0);
  EXPECT_LT(*std::max_element(angles.begin(), angles.end()), 3.0);
  for (Index i = 0; i < mesh.num_vertices(); ++i) ASSERT_NEAR(tiled.features.values.row(i).norm(), 1.0f, 1e-5) << i;

  // The ball query carries the same normals, smoothed over a ball of 5 % of the diameter.
  const Described ball =
      describe(params("normals", "resolution: 32, unprojection: ball_query, ball_radius: 0.05"), mesh);
  const std::vector<double> ball_angles = normal_angles(ball.features, mesh);
  EXPECT_LT(mean(ball_angles), 1.5);  // measured 0.62°, largest 2.7°
  EXPECT_LT(*std::max_element(ball_angles.begin(), ball_angles.end()), 6.0);
}

TEST(Diff3fOnnx, TilingGivesWhatOneViewPerCallGives) {
  const Mesh mesh = blob();
  const Described tiled = describe(params("normals", "resolution: 32"), mesh);
  const Described single = describe(params("normals32", "resolution: 32"), mesh);
  EXPECT_EQ(single.context.metrics().at("network_calls"), 100);
  EXPECT_LT((tiled.features.values - single.features.values).cwiseAbs().maxCoeff(), 1e-5f);
  // Without tiling each 32 px view is resampled to the 64 px input: the same normals, near enough.
  const Described resampled = describe(params("normals", "resolution: 32, tile: false"), mesh);
  EXPECT_EQ(resampled.context.metrics().at("network_calls"), 100);
  EXPECT_LT(mean(normal_angles(resampled.features, mesh)), 1.0);  // measured 0.45°
}

TEST(Diff3fOnnx, AConstantNetworkGivesConstantFeatures) {
  const Mesh mesh = blob();
  const Described run = describe(params("constant", "resolution: 32, elevations: 2, azimuths: 3"), mesh);
  const Eigen::RowVector3f expected = Eigen::RowVector3f(1, 2, 3).normalized();
  for (Index i = 0; i < mesh.num_vertices(); ++i) ASSERT_LT((run.features.values.row(i) - expected).norm(), 1e-5f) << i;
  // Without the final normalisation a feature is the mean of unit pixel features: still that unit vector.
  const Described raw =
      describe(params("constant", "resolution: 32, elevations: 2, azimuths: 3, normalise: false"), mesh);
  EXPECT_LT((raw.features.values.rowwise() - expected).cwiseAbs().maxCoeff(), 1e-5f);
}

TEST(Diff3fOnnx, WeightedMapsAtTwoResolutionsAreConcatenated) {
  const Mesh mesh = blob();
  const Described run = describe(params("two_maps", "resolution: 32, normalise: false"), mesh);
  ASSERT_EQ(run.features.dimension(), 6);
  // Both maps hold normals (the second at half resolution): weights 1 and 0.5 scale the unit pixel features.
  const Eigen::VectorXf full = run.features.values.leftCols(3).rowwise().norm();
  const Eigen::VectorXf half = run.features.values.rightCols(3).rowwise().norm();
  EXPECT_GT(full.minCoeff(), 0.97f);
  EXPECT_LE(full.maxCoeff(), 1.0f + 1e-5f);
  EXPECT_GT(half.minCoeff(), 0.5f * 0.95f);
  EXPECT_LE(half.maxCoeff(), 0.5f + 1e-5f);
}

TEST(Diff3fOnnx, VerticesNoViewSeesTakeTheNearestSeenFeature) {
  const Mesh mesh = blob();
  // One camera sees the front half; the back half is filled along the surface.
  const Described run = describe(params("normals", "resolution: 64, elevations: 1, azimuths: 1"), mesh);
  const double filled = run.context.metrics().at("filled_vertices");
  EXPECT_GT(filled, 0.3 * double(mesh.num_vertices()));
  EXPECT_EQ(run.context.metrics().at("seen_vertices") + filled, double(mesh.num_vertices()));
  for (Index i = 0; i < mesh.num_vertices(); ++i) ASSERT_NEAR(run.features.values.row(i).norm(), 1.0f, 1e-5) << i;
  // A filled vertex on the far side (z < 0) copies a seen one, which faces the camera (+z).
  Index far = 0;
  for (Index i = 1; i < mesh.num_vertices(); ++i)
    if (mesh.vertices(i, 2) < mesh.vertices(far, 2)) far = i;
  EXPECT_GT(run.features.values(far, 2), -0.2f);
}

TEST(Diff3fOnnx, AMeshNoViewSeesIsAnError) {
  // Two spheres far apart: a narrow camera looking at the empty middle sees neither.
  Mesh a = icosphere(2), b = icosphere(2);
  a.vertices.col(0).array() -= 5.0, b.vertices.col(0).array() += 5.0;
  Mesh both = a;
  both.vertices.conservativeResize(a.num_vertices() + b.num_vertices(), 3);
  both.vertices.bottomRows(b.num_vertices()) = b.vertices;
  both.triangles.conservativeResize(a.num_triangles() + b.num_triangles(), 3);
  both.triangles.bottomRows(b.num_triangles()) = b.triangles.array() + int(a.num_vertices());
  both.normals.resize(0, 3);
  both.name = "two_spheres.ply";
  BasicContext context;
  auto d = create<Descriptor>("diff3f_onnx", params("normals", "resolution: 32, elevations: 1, azimuths: 1, fov: 2"));
  EXPECT_EQ(twosq::testing::error_text<InputError>([&] { d->describe(both, context); }),
            "two_spheres.ply: no view sees the mesh (1 view of 32 px at distance 0.65 diagonals, field of view 2 "
            "degrees, hit no triangle); check the mesh's faces, distance and fov");
}

TEST(Diff3fOnnx, AModelThatDoesNotFitItsCardIsAnExactError) {
  BasicContext context;
  auto d = create<Descriptor>("diff3f_onnx", params("wrong_input", "resolution: 32"));
  EXPECT_EQ(twosq::testing::error_text<InputError>([&] { d->describe(blob(), context); }),
            "model '" + kModels + "/normals.onnx' (card " + kModels +
                "/wrong_input.yaml): input 'img': the card names it, the model's input is 'image'");
}

TWOSQ_CONFORMANCE(
    Diff3fOnnx,
    twosq::testing::ConformanceCase{
        .type = "diff3f_onnx",
        .params = params("normals", "resolution: 16, elevations: 3, azimuths: 3"),
        .bad_params = {
            {params("normals", "resolution: 4"), "resolution = 4 violates the constraint 8 <= resolution <= 4096"},
            {params("normals", "elevations: 0"), "elevations = 0 violates the constraint 1 <= elevations <= 64"},
            {params("normals", "unprojection: nearest"), "'nearest' is not one of: barycentric, ball_query"},
            {params("normals", "fov: 180"), "fov = 180 violates the constraint 1 < fov < 170"},
            {"{model: " + kModels + "/missing.yaml}", kModels + "/missing.yaml: model card not found"},
            {"{resolution: 32}", "missing required parameter 'model'"}}});
