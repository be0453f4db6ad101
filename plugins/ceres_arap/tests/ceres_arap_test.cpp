// ceres_arap, constructed through the harness exactly as `twosq` constructs it: known answers (rigid motions
// are exact ARAP minimisers), outlier robustness of the Ceres refinement, caching, errors, and conformance.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <thread>

#include "twosq/error.hpp"
#include "twosq/geometry.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"
#include "twosq/testing/harness.hpp"

using namespace twosq;
using twosq::testing::create;
using twosq::testing::error_text;
using twosq::testing::icosphere;
using twosq::testing::identity_correspondences;
using twosq::testing::transformed;

namespace {

// An ellipsoid (no rotational symmetry, so a wrong rotation shows), 642 vertices.
Mesh ellipsoid() {
  return transformed(icosphere(3), Eigen::Vector3d(1.5, 1.0, 0.7).asDiagonal(), Eigen::Vector3d::Zero());
}

// Largest relative change of an edge length between the rest mesh and `x`.
double max_stretch(const Mesh& rest, const Points& x) {
  double worst = 0;
  for (Index f = 0; f < rest.num_triangles(); ++f)
    for (int k = 0; k < 3; ++k) {
      const Index a = rest.triangles(f, k), b = rest.triangles(f, (k + 1) % 3);
      const double l0 = (rest.vertices.row(a) - rest.vertices.row(b)).norm();
      worst = std::max(worst, std::abs((x.row(a) - x.row(b)).norm() / l0 - 1));
    }
  return worst;
}

// Mean vertex distance to `truth`, relative to its bounding-box diagonal.
double mean_error(const Points& x, const Points& truth) {
  return (x - truth).rowwise().norm().mean() / bounding_box_diagonal(truth);
}

Correspondences every_nth(Index n, int step) {
  Correspondences c;
  std::vector<int> ids;
  for (int i = 0; i < int(n); i += step) ids.push_back(i);
  c.source = Eigen::Map<Eigen::VectorXi>(ids.data(), Index(ids.size()));
  c.target = c.source;
  c.confidence = Eigen::VectorXf::Ones(c.source.size());
  return c;
}

const Eigen::Matrix3d quarter_turn_z = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();

}  // namespace

// (a) The target is S0 turned a quarter about z and shifted along z (a screw motion, so every point's distance
// to the z axis is an invariant of the motion). Every frame is pulled towards the straight-line blend of
// (1 − t) p + t q, which at t = ½ shrinks that distance by cos 45° ≈ 0.707; ARAP must keep the shape rigid.
// With every vertex a target, the middle frame is a compromise whose stretch is about
// (1 − cos 45°) · λ / (λ + μ), μ ≈ 4e-3 · mean(2 L_ii) (measured) being the stiffness of that stretch mode on
// this mesh, so rigidity needs λ ≪ μ: constraint_weight 1e-6 gives ~8e-5 (asserted < 1e-3; the default 1 gives
// the blend's 0.30, see target_path: rigid below). The last frame is exact for any λ (the target is an exact
// ARAP minimiser); the global rigid step and Anderson acceleration make the weakly held shape converge there
// within the default 10 iterations: asserted to 1e-6 of the diagonal (measured 1.6e-7).
TEST(CeresArap, RigidTargetGivesRigidFramesAndTurnsInsteadOfBlending) {
  auto d = create<Deformer>("ceres_arap", "{constraint_weight: 1e-6, frames: 5, in_betweens: target_path}");
  BasicContext context;
  const Mesh s = ellipsoid();
  const Mesh t = transformed(s, quarter_turn_z, Eigen::Vector3d(0, 0, 0.4));
  const auto deformation = d->deform(s, t, identity_correspondences(s.num_vertices()), context);
  const std::vector<Points> frames = deformation->trajectory(s.vertices, 5);
  ASSERT_EQ(frames.size(), 5u);
  for (std::size_t k = 0; k < frames.size(); ++k) EXPECT_LT(max_stretch(s, frames[k]), 1e-3) << "frame " << k;
  EXPECT_LT((frames[4] - t.vertices).rowwise().norm().maxCoeff() / bounding_box_diagonal(t.vertices), 1e-6);
  // Progress after each solved frame (1 … 4 of 4), with its iterations.
  const auto& progress = context.progress_reports();
  ASSERT_EQ(progress.size(), 4u);
  EXPECT_EQ(progress[0].task, "frames");
  EXPECT_EQ(progress[0].done, 1);
  EXPECT_EQ(progress[3].done, 4);
  EXPECT_EQ(progress[3].total, 4);
  EXPECT_NE(progress[3].status.find(" iterations"), std::string::npos);

  const Points& mid = frames[2];
  const Eigen::ArrayXd r0 = s.vertices.leftCols(2).rowwise().norm().array();
  const Eigen::ArrayXd r_mid = mid.leftCols(2).rowwise().norm().array();
  const Eigen::ArrayXd r_blend = (0.5 * (s.vertices + t.vertices)).leftCols(2).rowwise().norm().array();
  EXPECT_LT((r_mid - r0).abs().maxCoeff() / r0.maxCoeff(), 1e-3);  // rigid: every distance to the axis preserved
  EXPECT_LT((r_blend - std::cos(M_PI / 4) * r0).abs().maxCoeff(), 1e-12);  // the blend shrinks it by cos 45°
  // Half the turn and half the lift: the mid frame is S0 turned by 45° and lifted by 0.2.
  const Points half = transformed(s, Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                                  Eigen::Vector3d(0, 0, 0.2))
                          .vertices;
  EXPECT_LT(mean_error(mid, half), 1e-4);
  EXPECT_GT(context.metrics().at("iterations"), 0);
  EXPECT_GE(context.metrics().at("factorisation_seconds"), 0);
  EXPECT_LT(context.metrics().at("final_relative_arap_energy"), 1e-10);
}

// (a′) The same screw motion with target_path: rigid and the default (soft) λ: the targets' common rigid motion
// is interpolated rigidly, so every frame is rigid to rounding and the middle frame is the half screw.
TEST(CeresArap, RigidTargetPathKeepsEveryFrameRigidAtAnyWeight) {
  auto d = create<Deformer>("ceres_arap", "{target_path: rigid, frames: 5, in_betweens: target_path}");
  BasicContext context;
  const Mesh s = ellipsoid();
  const Mesh t = transformed(s, quarter_turn_z, Eigen::Vector3d(0, 0, 0.4));
  const std::vector<Points> frames =
      d->deform(s, t, identity_correspondences(s.num_vertices()), context)->trajectory(s.vertices, 5);
  for (std::size_t k = 0; k < frames.size(); ++k) EXPECT_LT(max_stretch(s, frames[k]), 1e-8) << "frame " << k;
  const Points half = transformed(s, Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                                  Eigen::Vector3d(0, 0, 0.2))
                          .vertices;
  EXPECT_LT(mean_error(frames[2], half), 1e-8);
  EXPECT_LT(mean_error(frames[4], t.vertices), 1e-8);
}

// (b) Handles on a tenth of the vertices, matched to a turned and shifted copy: the rest follows rigidly.
// The last frame is again an exact minimiser (for any λ). The frames before it are pulled towards the
// straight-line blend of a 1-radian turn (≈ 12 % shrink), which the last frame must undo; with Anderson
// acceleration 30 iterations per frame reach it to ~1e-8 of the diagonal (plain local/global: ~5e-5).
TEST(CeresArap, HandlesOnPartOfTheMeshCarryTheRestRigidly) {
  auto d = create<Deformer>("ceres_arap", "{iterations: 30}");
  BasicContext context;
  const Mesh s = ellipsoid();
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(1.0, Eigen::Vector3d(1, 2, 0.5).normalized()).toRotationMatrix();
  const Mesh t = transformed(s, turn, Eigen::Vector3d(0.3, -0.2, 0.1));
  const Correspondences c = every_nth(s.num_vertices(), 10);
  const auto deformation = d->deform(s, t, c, context);
  const Points last = deformation->positions(s.vertices, 1.0);
  EXPECT_LT((last - t.vertices).rowwise().norm().maxCoeff() / bounding_box_diagonal(t.vertices), 1e-6);
  EXPECT_LT(max_stretch(s, last), 1e-6);
  EXPECT_EQ(context.metrics().at("matched_vertices"), double(c.size()));
}

// (c) 10 % of the correspondences replaced by random vertices of the target (grossly wrong: mean distance
// about the size of the shape). Plain local/global follows the wrong targets and tears the surface (error
// ≈ 3.7 % of the diagonal); the Ceres refinement with a Cauchy loss (scale: 1 mean edge) lets them go (≈ 0.15 %).
// This needs soft targets (the default constraint_weight 1): a Cauchy-weighted outlier still pulls with about
// λ δ² / distance, and with stiff targets (λ ≥ 10) the local/global start already sits on the wrong targets,
// where no robust loss sees an outlier (measured: no gain at constraint_weight 10 or 1000).
TEST(CeresArap, RobustRefinementResistsWrongMatches) {
  const Mesh s = ellipsoid();
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.8, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
  const Mesh t = transformed(s, turn, Eigen::Vector3d(0.2, 0, -0.1));
  Correspondences c = identity_correspondences(s.num_vertices());
  std::mt19937 random(42);
  std::uniform_int_distribution<int> any(0, int(s.num_vertices()) - 1);
  int wrong = 0;
  for (Index i = 0; i < c.size(); i += 10, ++wrong) c.target[i] = any(random);
  const std::string common = "frames: 5";
  BasicContext plain_context, robust_context;
  const auto plain = create<Deformer>("ceres_arap", "{" + common + "}")->deform(s, t, c, plain_context);
  const auto robust = create<Deformer>("ceres_arap", "{" + common + ", refine: ceres, robust_loss: cauchy}")
                          ->deform(s, t, c, robust_context);
  const double plain_error = mean_error(plain->positions(s.vertices, 1.0), t.vertices);
  const double robust_error = mean_error(robust->positions(s.vertices, 1.0), t.vertices);
  std::cout << "[ wrong matches ] " << wrong << " of " << c.size() << ": mean error / diagonal: local/global "
            << plain_error << ", robust Ceres " << robust_error << " (ratio " << robust_error / plain_error << "), "
            << "Ceres " << robust_context.metrics().at("ceres_seconds") << " s\n";
  EXPECT_GT(plain_error, 5e-3);
  EXPECT_LT(robust_error, 0.1 * plain_error);
}

// (e) Two frames: frame 0 is S0 itself (the exact minimiser at t = 0), frame 1 the solve at t = 1. A second call
// for the same count returns the cached frames bit for bit; positions(t) is exact at t = 0 and at the frames
// (in_betweens: target_path, whose positions(t) interpolates the solved frames in time).
TEST(CeresArap, TwoFramesAndCachedTrajectories) {
  auto d = create<Deformer>("ceres_arap", "{frames: 3, in_betweens: target_path}");
  BasicContext context;
  const Mesh s = ellipsoid();
  const Mesh t = transformed(s, quarter_turn_z, Eigen::Vector3d(0.1, 0.2, 0.3));
  const auto deformation = d->deform(s, t, identity_correspondences(s.num_vertices()), context);
  const std::vector<Points> two = deformation->trajectory(s.vertices, 2);
  ASSERT_EQ(two.size(), 2u);
  EXPECT_EQ(two[0], s.vertices);
  EXPECT_LT(mean_error(two[1], t.vertices), 1e-6);
  EXPECT_EQ(deformation->trajectory(s.vertices, 2), two);  // cached: identical

  const std::vector<Points> three = deformation->trajectory(s.vertices, 3);  // the `frames` count, solved by deform()
  EXPECT_EQ(deformation->positions(s.vertices, 0.0), s.vertices);
  EXPECT_EQ(deformation->positions(s.vertices, 0.5), three[1]);
  EXPECT_EQ(deformation->positions(s.vertices, 1.0), three[2]);
  EXPECT_EQ(deformation->positions(s.vertices, 0.25), Points(0.5 * three[0] + 0.5 * three[1]));
}

// (f) ARAP interpolation (the default in-betweens) of a rigid motion: a 2-radian turn about a tilted axis plus a
// shift. The t = 1 pose is the turned shape, and every in-between must be the shape turned by t · 2 rad about the
// matched vertices' centroid (which moves on a straight line): rotations are interpolated, not positions.
// Asserted to 1e-6 of the diagonal, the surface area constant to 1e-6, exact at t = 0 and 1.
TEST(CeresArap, InterpolationOfARigidMotionIsTheRotatedShape) {
  auto d = create<Deformer>("ceres_arap");
  BasicContext context;
  const Mesh s = ellipsoid();
  const Eigen::Vector3d axis = Eigen::Vector3d(1, -2, 0.5).normalized(), shift(0.4, -0.1, 0.3);
  const Mesh t = transformed(s, Eigen::AngleAxisd(2.0, axis).toRotationMatrix(), shift);
  const auto deformation = d->deform(s, t, identity_correspondences(s.num_vertices()), context);
  const Eigen::RowVector3d centre = s.vertices.colwise().mean();
  const double area = surface_area(s);
  const std::vector<Points> frames = deformation->trajectory(s.vertices, 9);
  ASSERT_EQ(frames.size(), 9u);
  EXPECT_EQ(frames[0], s.vertices);
  for (int k = 1; k < 9; ++k) {
    const double u = k / 8.0;
    const Eigen::Matrix3d r = Eigen::AngleAxisd(2.0 * u, axis).toRotationMatrix();
    // The centroid c moves to R c + shift on a straight line while the shape turns about it.
    const Eigen::RowVector3d c_end =
        (centre * Eigen::AngleAxisd(2.0, axis).toRotationMatrix().transpose()) + shift.transpose();
    const Points expected =
        ((s.vertices.rowwise() - centre) * r.transpose()).rowwise() + (centre + u * (c_end - centre));
    EXPECT_LT(mean_error(frames[std::size_t(k)], expected), 1e-6) << "t = " << u;
    Mesh m = s;
    m.vertices = frames[std::size_t(k)];
    EXPECT_NEAR(surface_area(m) / area, 1.0, 1e-6) << "t = " << u;
  }
  EXPECT_LT(mean_error(deformation->positions(s.vertices, 1.0), t.vertices), 1e-6);
  EXPECT_EQ(deformation->positions(s.vertices, 0.375), frames[3]);  // positions(t) is the same solve
}

namespace {

// An open tube of radius 0.1 along z from 0 to 2 (41 rings of 16 vertices), and the same tube bent by 90° about
// the x axis through (0, 0, 1): the angle grows smoothly from 0 at z = 0.9 to 90° at z = 1.1 (a knee), so the
// upper half turns rigidly and every length along the tube is kept.
Mesh tube() {
  Mesh m;
  const int rings = 41, around = 16;
  m.vertices.resize(rings * around, 3);
  for (int r = 0; r < rings; ++r)
    for (int a = 0; a < around; ++a) {
      const double phi = 2 * M_PI * a / around;
      m.vertices.row(r * around + a) << 0.1 * std::cos(phi), 0.1 * std::sin(phi), 2.0 * r / (rings - 1);
    }
  std::vector<Eigen::Vector3i> faces;
  for (int r = 0; r + 1 < rings; ++r)
    for (int a = 0; a < around; ++a) {
      const int i = r * around + a, j = r * around + (a + 1) % around;
      faces.emplace_back(i, j, j + around), faces.emplace_back(i, j + around, i + around);
    }
  m.triangles.resize(Index(faces.size()), 3);
  for (std::size_t f = 0; f < faces.size(); ++f) m.triangles.row(Index(f)) = faces[f].transpose();
  return m;
}

Mesh bent(const Mesh& straight) {
  Mesh m = straight;
  // Bending a centre line z ↦ arc: the tube's axis follows a circle of radius ρ over the knee.
  const double z0 = 0.9, length = 0.2, total = M_PI / 2, rho = length / total;
  for (Index i = 0; i < m.vertices.rows(); ++i) {
    const double x = straight.vertices(i, 0), y = straight.vertices(i, 1), z = straight.vertices(i, 2);
    if (z <= z0) continue;
    const double s = std::min(z - z0, length), angle = total * s / length;
    // Point on the bent axis and its frame (tangent turning in the y-z plane about the x axis).
    const Eigen::Vector3d axis_point(0, -rho * (1 - std::cos(angle)), z0 + rho * std::sin(angle));
    const Eigen::Matrix3d turn = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Vector3d p = axis_point + turn * Eigen::Vector3d(x, y, std::max(0.0, z - z0 - length));
    m.vertices.row(i) = p.transpose();
  }
  return m;
}

// The length of the tube's centre line (the polyline through its rings' centres).
double centre_line_length(const Points& x) {
  double length = 0;
  for (Index r = 0; r + 1 < x.rows() / 16; ++r)
    length += (x.middleRows(16 * r, 16).colwise().mean() - x.middleRows(16 * (r + 1), 16).colwise().mean()).norm();
  return length;
}

}  // namespace

// (g) A bent limb: the tube's upper half turns 90° about a knee. The straight-line blend cuts the corner: its
// centre line is 14 % shorter at t = ½, and in_betweens: target_path follows it (also 14 %). ARAP interpolation
// turns the limb about the knee: its centre line and surface area stay within 1 % (measured: 0.5 %) at every
// in-between.
TEST(CeresArap, InterpolationTurnsABentLimbAboutItsKnee) {
  const Mesh s = tube(), t = bent(s);
  const Correspondences c = identity_correspondences(s.num_vertices());
  BasicContext context;
  const auto interpolated = create<Deformer>("ceres_arap")->deform(s, t, c, context);
  const auto along_path = create<Deformer>("ceres_arap", "{in_betweens: target_path}")->deform(s, t, c, context);
  const double length = centre_line_length(s.vertices), area = surface_area(s);
  EXPECT_NEAR(centre_line_length(t.vertices) / length, 1.0, 0.01);  // the bend itself keeps the length
  EXPECT_LT(centre_line_length(Points(0.5 * s.vertices + 0.5 * t.vertices)) / length, 0.92);
  for (double u : {0.25, 0.5, 0.75}) {
    Mesh m = s;
    m.vertices = interpolated->positions(s.vertices, u);
    EXPECT_NEAR(centre_line_length(m.vertices) / length, 1.0, 0.01) << "t = " << u;
    EXPECT_NEAR(surface_area(m) / area, 1.0, 0.01) << "t = " << u;
  }
  const Points half = interpolated->positions(s.vertices, 0.5), half_path = along_path->positions(s.vertices, 0.5);
  EXPECT_LT(centre_line_length(half_path) / length, 0.95);
  std::cout << "[ bent limb ] centre line at t = 0.5 / rest: blend "
            << centre_line_length(Points(0.5 * s.vertices + 0.5 * t.vertices)) / length << ", interpolation "
            << centre_line_length(half) / length << ", target_path " << centre_line_length(half_path) / length << "\n";
}

TEST(CeresArap, InterpolationTargetWeightNeedsInterpolation) {
  EXPECT_EQ(
      error_text([] { create<Deformer>("ceres_arap", "{in_betweens: target_path, interpolation_target_weight: 1}"); }),
      "<test>:1:57: params.interpolation_target_weight: interpolation_target_weight has no effect unless "
      "in_betweens: arap_interpolation");
}

TEST(CeresArap, ConcurrentCallsShareOneSolve) {
  auto d = create<Deformer>("ceres_arap");
  BasicContext context(/*output_dir=*/{}, /*seed=*/0, /*threads=*/2);
  const Mesh s = ellipsoid();
  const Mesh t = transformed(s, quarter_turn_z, Eigen::Vector3d::Zero());
  const auto deformation = d->deform(s, t, identity_correspondences(s.num_vertices()), context);
  std::vector<std::vector<Points>> results(4);
  std::vector<std::thread> threads;
  for (auto& r : results) threads.emplace_back([&] { r = deformation->trajectory(s.vertices, 7); });
  for (auto& th : threads) th.join();
  for (const auto& r : results) EXPECT_EQ(r, results[0]);
}

// Points that are not source vertices (a finer sphere in S0's frame) take the motion of their nearest
// vertices: a pure translation moves them exactly.
TEST(CeresArap, MovesOtherPointsWithTheirNearestVertices) {
  auto d = create<Deformer>("ceres_arap");
  BasicContext context;
  const Mesh s = icosphere(3);
  const Mesh t = transformed(s, Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.5, 0, 0));
  const auto deformation = d->deform(s, t, identity_correspondences(s.num_vertices()), context);
  const Points finer = icosphere(4).vertices;
  const Points moved = deformation->positions(finer, 1.0);
  EXPECT_LT(((moved - finer).rowwise() - Eigen::RowVector3d(0.5, 0, 0)).cwiseAbs().maxCoeff(), 1e-6);
  const std::vector<Points> frames = deformation->trajectory(finer, 3);
  EXPECT_LT(((frames[1] - finer).rowwise() - Eigen::RowVector3d(0.25, 0, 0)).cwiseAbs().maxCoeff(), 1e-6);
}

// One handle is too few to fix a rotation but pins the translation: the system stays solvable and a
// translated target is reached exactly (the rigid step translates only).
TEST(CeresArap, OneHandlePinsATranslation) {
  auto d = create<Deformer>("ceres_arap");
  BasicContext context;
  const Mesh s = ellipsoid();
  const Mesh t = transformed(s, Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 1, 0));
  Correspondences c;
  c.source = Eigen::VectorXi::Constant(1, 17), c.target = c.source, c.confidence = Eigen::VectorXf::Ones(1);
  const Points last = d->deform(s, t, c, context)->positions(s.vertices, 1.0);
  EXPECT_LT((last - t.vertices).cwiseAbs().maxCoeff(), 1e-9);
}

// A component without any positive-confidence match stays where S0 has it (and the system stays solvable).
TEST(CeresArap, UnpinnedComponentStaysAtRest) {
  Mesh a = icosphere(1), b = transformed(icosphere(1), Eigen::Matrix3d::Identity(), Eigen::Vector3d(5, 0, 0));
  Mesh two;
  two.vertices.resize(a.num_vertices() * 2, 3);
  two.vertices << a.vertices, b.vertices;
  two.triangles.resize(a.num_triangles() * 2, 3);
  two.triangles << a.triangles, (b.triangles.array() + int(a.num_vertices())).matrix();
  const Mesh target = transformed(two, Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1));
  Correspondences c = identity_correspondences(two.num_vertices());
  c.confidence.tail(b.num_vertices()).setZero();
  auto d = create<Deformer>("ceres_arap");
  BasicContext context;
  const Points last = d->deform(two, target, c, context)->positions(two.vertices, 1.0);
  EXPECT_LT((last.topRows(a.num_vertices()) - target.vertices.topRows(a.num_vertices())).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((last.bottomRows(b.num_vertices()) - two.vertices.bottomRows(b.num_vertices())).cwiseAbs().maxCoeff(),
            1e-6);
  ASSERT_FALSE(context.lines().empty());
  EXPECT_EQ(context.lines()[0],
            "ceres_arap: 1 connected component(s) (42 vertices) have no correspondence with positive confidence and "
            "stay at their rest position");
}

TEST(CeresArap, RejectsCorrespondencesWithoutConfidence) {
  auto d = create<Deformer>("ceres_arap");
  BasicContext context;
  const Mesh s = icosphere(2);
  Correspondences c = identity_correspondences(s.num_vertices());
  c.confidence.setZero();
  EXPECT_EQ(error_text([&] { d->deform(s, s, c, context); }),
            "ceres_arap: no correspondence has a positive confidence (all 162 are 0), so nothing pulls the shape and "
            "the ARAP system is singular (free to translate)");
}

TEST(CeresArap, RejectsDegenerateTrianglesUnderCotangentWeights) {
  Mesh s = icosphere(1);
  const int a = s.triangles(0, 0), b = s.triangles(0, 1);
  s.vertices.row(b) = s.vertices.row(a);  // collapses the edge (a, b): both triangles holding it lose their area
  BasicContext context;
  const Correspondences c = identity_correspondences(s.num_vertices());
  EXPECT_EQ(error_text([&] { create<Deformer>("ceres_arap")->deform(s, s, c, context); }),
            "ceres_arap: triangle 0 of 'icosphere(1)' is degenerate (vertices " + std::to_string(a) + " and " +
                std::to_string(b) +
                " coincide), so its cotangent weights are undefined (2 such triangles); remove them or use weights: "
                "uniform");
  // Uniform weights need no angles: the same mesh deforms.
  const Points last =
      create<Deformer>("ceres_arap", "{weights: uniform}")->deform(s, s, c, context)->positions(s.vertices, 1);
  EXPECT_LT((last - s.vertices).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(CeresArap, RobustParametersNeedRefinement) {
  EXPECT_EQ(error_text([] { create<Deformer>("ceres_arap", "{robust_loss: huber}"); }),
            "<test>:1:15: params.robust_loss: robust_loss has no effect unless refine: ceres");
}

TWOSQ_CONFORMANCE(CeresArap,
                  twosq::testing::ConformanceCase{
                      .type = "ceres_arap",
                      .params = "{frames: 5}",
                      .bad_params = {
                          {"{iterations: 0}", "iterations = 0 violates the constraint 1 <= iterations <= 10000"},
                          {"{constraint_weight: 0}",
                           "constraint_weight = 0 violates the constraint 0 < constraint_weight <= 1000000000"},
                          {"{weights: harmonic}", "'harmonic' is not one of: cotangent, uniform"},
                          {"{refine: lbfgs}", "'lbfgs' is not one of: none, ceres"},
                          {"{refine: ceres, robust_loss: tukey}", "'tukey' is not one of: none, huber, cauchy"},
                          {"{refine: ceres, robust_scale: 0}",
                           "robust_scale = 0 violates the constraint 0 < robust_scale <= 1000000"},
                          {"{refine: ceres, ceres_iterations: 0}",
                           "ceres_iterations = 0 violates the constraint 1 <= ceres_iterations <= 10000"},
                          {"{refine: ceres, ceres_linear_solver: dense_qr}",
                           "'dense_qr' is not one of: sparse_normal_cholesky, sparse_schur, iterative_schur"},
                          {"{tolerance: 1}", "tolerance = 1 violates the constraint 0 <= tolerance < 1"},
                          {"{neighbours: 0}", "neighbours = 0 violates the constraint 1 <= neighbours <= 64"},
                          {"{frames: 1}", "frames = 1 violates the constraint 2 <= frames <= 100000"},
                          {"{robust_scale: 3}", "robust_scale has no effect unless refine: ceres"}}});
