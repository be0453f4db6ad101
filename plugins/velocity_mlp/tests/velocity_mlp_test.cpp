// velocity_mlp through the harness: a rigid rotation is recovered, any frame count integrates the same field,
// another mesh in S0's frame is carried along, and bad input is refused with clear messages. Small networks
// and few steps keep this fast; the full presets are measured by bench/velocity_bench.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>

#include "twosq/geometry.hpp"
#include "twosq/testing/conformance.hpp"
#include "twosq/testing/errors.hpp"
#include "twosq/velocity/velocity_field.hpp"

using namespace twosq;
using twosq::testing::create;
using twosq::testing::error_text;
using twosq::testing::icosphere;
using twosq::testing::transformed;

namespace {

const char* kSmall = "{width: 64, depth: 3, steps: 400, batch_size: 512, samples: 1000, learning_rate: 3e-3}";

Eigen::Matrix3d rotation_z(double degrees) {
  return Eigen::AngleAxisd(degrees * std::numbers::pi / 180, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

// A squashed sphere: not rotation-symmetric about z, so a rotation about z is visible.
Mesh blob(int subdivisions) {
  return transformed(icosphere(subdivisions), Eigen::Vector3d(1.0, 0.6, 0.4).asDiagonal(), Eigen::Vector3d::Zero());
}

}  // namespace

TEST(VelocityMlp, RecoversARigidRotationWithItsLengthsKept) {
  const Mesh s0 = blob(2), s1 = transformed(s0, rotation_z(30), Eigen::Vector3d::Zero());
  BasicContext context({}, 3, 1);  // no output directory: nothing written
  auto d = create<Deformer>("velocity_mlp", kSmall)
               ->deform(s0, s1, twosq::testing::identity_correspondences(s0.num_vertices()), context);
  const std::vector<Points> frames = d->trajectory(s0.vertices, 6);
  const double diagonal = bounding_box_diagonal(s0.vertices);
  const double end_error = (frames.back() - s1.vertices).rowwise().norm().mean() / diagonal;
  // 400 Adam steps of a 3×64 field: the end lands within a few % of the diagonal of the rotated copy.
  EXPECT_LT(end_error, 0.03) << end_error;
  // L_s, L_d keep the motion rigid-ish: every frame's area within a few % of S0's (linear interpolation of a
  // 30° rotation shrinks the midpoint's area by 1 − cos 15° ≈ 3.4 %, more in the squashed axes).
  const double a0 = surface_area(s0);
  for (const Points& f : frames) {
    Mesh m = s0;
    m.vertices = f;
    EXPECT_NEAR(surface_area(m) / a0, 1.0, 0.06);
  }
  EXPECT_GT(context.metrics().at("train_steps"), 0);
  EXPECT_EQ(context.metrics().at("skipped_steps"), 0);
  // Progress after every training step, with its loss.
  const auto& progress = context.progress_reports();
  ASSERT_EQ(progress.size(), 400u);
  EXPECT_EQ(progress[0].task, "training steps");
  EXPECT_EQ(progress[0].done, 1);
  EXPECT_EQ(progress.back().done, 400);
  EXPECT_EQ(progress.back().total, 400);
  EXPECT_EQ(progress.back().status.rfind("loss ", 0), 0u) << progress.back().status;
}

TEST(VelocityMlp, AnyFrameCountIntegratesTheSameFieldAndAnyMeshFollows) {
  const Mesh s0 = blob(2), s1 = transformed(s0, rotation_z(30), Eigen::Vector3d::Zero());
  BasicContext context({}, 3, 1);  // no output directory: nothing written
  auto d = create<Deformer>("velocity_mlp", kSmall)
               ->deform(s0, s1, twosq::testing::identity_correspondences(s0.num_vertices()), context);
  const double diagonal = bounding_box_diagonal(s0.vertices);
  const Points end3 = d->trajectory(s0.vertices, 3).back(), end31 = d->trajectory(s0.vertices, 31).back();
  // Δt = 1/T′ on one continuous field: the end points differ only by Euler discretisation, not in scale.
  EXPECT_LT((end3 - end31).rowwise().norm().mean() / diagonal, 0.01);
  EXPECT_LT((d->positions(s0.vertices, 1.0) - end31).rowwise().norm().mean() / diagonal, 0.01);
  // A finer mesh of the same surface, never seen in training, is carried along.
  const Mesh fine = blob(3);
  const Points moved = d->positions(fine.vertices, 1.0);
  const Points expected = fine.vertices * rotation_z(30).transpose();
  EXPECT_LT((moved - expected).rowwise().norm().mean() / diagonal, 0.04);
  EXPECT_EQ(d->trajectory(fine.vertices, 4).size(), 4u);
}

TEST(VelocityMlp, ASavedFieldReRendersWithoutRetraining) {
  const Mesh s0 = blob(1), s1 = transformed(s0, rotation_z(10), Eigen::Vector3d::Zero());
  const auto dir = std::filesystem::temp_directory_path() / ("twosq_velocity_field_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  BasicContext context(dir, 3, 1);
  auto trained = create<Deformer>("velocity_mlp", "{width: 16, depth: 2, steps: 20, batch_size: 64, samples: 100}")
                     ->deform(s0, s1, twosq::testing::identity_correspondences(s0.num_vertices()), context);
  ASSERT_TRUE(std::filesystem::exists(dir / "field.pt"));
  BasicContext again;
  auto loaded = create<Deformer>("velocity_mlp", "{field: " + (dir / "field.pt").string() + "}")
                    ->deform(s0, s1, twosq::testing::identity_correspondences(s0.num_vertices()), again);
  // The same weights, network shape, T and normalisation: every frame at any count is identical.
  for (int frames : {2, 7}) {
    const auto a = trained->trajectory(s0.vertices, frames), b = loaded->trajectory(s0.vertices, frames);
    for (std::size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k], b[k]) << frames << " frames, frame " << k;
  }
  std::ofstream(dir / "bad.pt") << "not an archive";
  auto bad = create<Deformer>("velocity_mlp", "{field: " + (dir / "bad.pt").string() + "}");
  const std::string e = error_text<InputError>(
      [&] { bad->deform(s0, s1, twosq::testing::identity_correspondences(s0.num_vertices()), again); });
  EXPECT_NE(e.find("velocity_mlp: " + (dir / "bad.pt").string() + " is not a field saved by velocity_mlp"),
            std::string::npos)
      << e;
  std::filesystem::remove_all(dir);
}

TEST(VelocityMlp, AFieldWithFourierFeaturesSavesItsBandsAndOldFieldsStillLoad) {
  const Mesh s0 = blob(1), s1 = transformed(s0, rotation_z(10), Eigen::Vector3d::Zero());
  const auto matches = twosq::testing::identity_correspondences(s0.num_vertices());
  const auto dir = std::filesystem::temp_directory_path() / ("twosq_velocity_bands_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  BasicContext context(dir, 3, 1);
  auto trained =
      create<Deformer>("velocity_mlp", "{width: 16, depth: 2, frequencies: 3, steps: 20, batch_size: 64, samples: 100}")
          ->deform(s0, s1, matches, context);
  BasicContext again;
  auto loaded =
      create<Deformer>("velocity_mlp", "{field: " + (dir / "field.pt").string() + "}")->deform(s0, s1, matches, again);
  EXPECT_EQ(trained->positions(s0.vertices, 1.0), loaded->positions(s0.vertices, 1.0));

  // A field saved before the bands existed: five shape entries (width, depth, softplus, skip, T), no frequencies.
  namespace vf = twosq::velocity;
  vf::NetworkOptions n;
  n.width = 8;
  n.depth = 2;
  vf::VelocityField old(n);
  const auto write = [&](const std::filesystem::path& path, const torch::Tensor& shape, double scale) {
    torch::serialize::OutputArchive archive;
    old->save(archive);
    archive.write("twosq_network", shape);
    archive.write("twosq_softplus_beta", torch::tensor({100.0}, torch::kFloat64));
    archive.write("twosq_frame", torch::tensor({0.0, 0.0, 0.0, scale}, torch::kFloat64));
    archive.save_to(path.string());
  };
  write(dir / "old.pt", torch::tensor({int64_t(8), int64_t(2), int64_t(0), int64_t(1), int64_t(5)}), 1.0);
  auto from_old =
      create<Deformer>("velocity_mlp", "{field: " + (dir / "old.pt").string() + "}")->deform(s0, s1, matches, again);
  EXPECT_TRUE(from_old->positions(s0.vertices, 1.0).allFinite());

  // Tampered shapes are refused before anything is allocated, naming the entry and its range.
  const auto refused = [&](const torch::Tensor& shape, double scale) {
    write(dir / "bad.pt", shape, scale);
    auto d = create<Deformer>("velocity_mlp", "{field: " + (dir / "bad.pt").string() + "}");
    return error_text<InputError>([&] { d->deform(s0, s1, matches, again); });
  };
  const std::string bad = "velocity_mlp: " + (dir / "bad.pt").string() + ": ";
  EXPECT_EQ(refused(torch::tensor({int64_t(1) << 40, int64_t(2), int64_t(0), int64_t(1), int64_t(5)}), 1.0),
            bad + "width = 1099511627776 is outside [1, 4096]");
  EXPECT_EQ(refused(torch::tensor({int64_t(8), int64_t(2), int64_t(0), int64_t(1), int64_t(5), int64_t(40)}), 1.0),
            bad + "frequencies = 40 is outside [0, 10]");
  EXPECT_EQ(refused(torch::tensor({int64_t(8), int64_t(2), int64_t(0), int64_t(1), int64_t(0)}), 1.0),
            bad + "euler_steps = 0 is outside [1, 1000]");
  EXPECT_EQ(refused(torch::tensor({int64_t(8), int64_t(2)}), 1.0),
            bad + "the network shape, softplus β or normalisation has the wrong number of entries");
  EXPECT_EQ(refused(torch::tensor({int64_t(8), int64_t(2), int64_t(0), int64_t(1), int64_t(5)}), 0.0),
            bad + "the softplus β and the normalisation's scale must be finite and > 0, its centre finite");
  std::filesystem::remove_all(dir);
}

// Fourier bands only when asked for, in either preset; the log line names them.
TEST(VelocityMlp, FourierBandsAreOffUnlessSet) {
  const Mesh s0 = blob(1), s1 = transformed(s0, rotation_z(10), Eigen::Vector3d::Zero());
  const auto matches = twosq::testing::identity_correspondences(s0.num_vertices());
  const auto log_of = [&](const std::string& params) {
    BasicContext context({}, 3, 1);
    create<Deformer>("velocity_mlp", "{width: 8, depth: 2, steps: 2, batch_size: 32, samples: 50" + params + "}")
        ->deform(s0, s1, matches, context);
    std::string all;
    for (const auto& line : context.lines()) all += line + "\n";
    return all;
  };
  EXPECT_NE(log_of("").find("velocity_mlp: 2×8 (cpu preset)"), std::string::npos) << log_of("");
  EXPECT_NE(log_of(", frequencies: 3").find("velocity_mlp: 2×8, 3 Fourier bands (cpu preset)"), std::string::npos);
  EXPECT_NE(log_of(", preset: paper").find("velocity_mlp: 2×8 (paper preset)"), std::string::npos);
  EXPECT_NE(log_of(", preset: paper, frequencies: 2").find("velocity_mlp: 2×8, 2 Fourier bands (paper preset)"),
            std::string::npos);
}

TEST(VelocityMlp, RefusesAPairOfVeryDifferentScales) {
  const Mesh s0 = blob(1), s1 = transformed(s0, Eigen::Matrix3d::Identity() * 10, Eigen::Vector3d::Zero());
  BasicContext context;
  auto m = create<Deformer>("velocity_mlp", kSmall);
  const std::string e = error_text<InputError>(
      [&] { m->deform(s0, s1, twosq::testing::identity_correspondences(s0.num_vertices()), context); });
  EXPECT_NE(e.find("velocity_mlp: source and target differ in scale"), std::string::npos) << e;
  EXPECT_NE(e.find("ratio 10 > max_scale_ratio 2"), std::string::npos) << e;
}

TEST(VelocityMlp, FewCorrespondencesTrainFiniteAndSaySo) {
  const Mesh s0 = blob(2), s1 = transformed(s0, rotation_z(10), Eigen::Vector3d::Zero());
  Correspondences two;
  two.source.resize(2), two.target.resize(2), two.confidence.resize(2);  // (element-wise: gcc 12's -Warray-bounds
  two.source << 0, 5;                                                    //  false positive on Vector2 temporaries)
  two.target << 0, 5;
  two.confidence << 1, 1;
  BasicContext context;
  auto d = create<Deformer>("velocity_mlp", "{width: 32, depth: 2, steps: 50, batch_size: 256, samples: 500}")
               ->deform(s0, s1, two, context);
  EXPECT_TRUE(d->positions(s0.vertices, 1.0).allFinite());
  bool warned = false;
  for (const auto& line : context.lines()) warned |= line.find("only 2 correspondences") != std::string::npos;
  EXPECT_TRUE(warned);
}

// init: arap_interpolation: a field fitted to ARAP's trajectory of a 90° turn and trained for 100 steps turns the shape
// (measured: midpoint 0.65 %, end 0.31 % of the diagonal off the turned shape), where a freshly initialised field
// after the same 100 steps is still 2.4 % short of the end (16 % at the 5e-4 learning rate before 1.3.0). The midpoint
// is the shape turned by 45°, not the straight-line blend (which shrinks it by 1 − cos 45° ≈ 29 % in the xy-plane).
TEST(VelocityMlp, InitFromTheArapInterpolationFollowsTheTurn) {
  const Mesh s0 = blob(2), s1 = transformed(s0, rotation_z(90), Eigen::Vector3d::Zero());
  const double diagonal = bounding_box_diagonal(s0.vertices);
  const Correspondences c = twosq::testing::identity_correspondences(s0.num_vertices());
  const char* params =
      "{width: 64, depth: 3, steps: 100, batch_size: 256, samples: 500, init_steps: 800, "
      "init: arap_interpolation}";
  BasicContext context({}, 3, 1);  // no output directory: nothing written
  auto d = create<Deformer>("velocity_mlp", params)->deform(s0, s1, c, context);
  const Points mid = d->positions(s0.vertices, 0.5), end = d->positions(s0.vertices, 1.0);
  const Points turned = transformed(s0, rotation_z(45), Eigen::Vector3d::Zero()).vertices;
  const double mid_error = (mid - turned).rowwise().norm().mean() / diagonal;
  const double end_error = (end - s1.vertices).rowwise().norm().mean() / diagonal;
  std::cout << "init: mid error " << mid_error << ", end error " << end_error << " of the diagonal, misfit "
            << context.metrics().at("init_relative_misfit") << "\n";
  EXPECT_LT(mid_error, 0.015);
  EXPECT_LT(end_error, 0.01);
  EXPECT_LT(context.metrics().at("init_relative_misfit"), 0.01);
  EXPECT_GT(context.metrics().at("init_fit_seconds"), 0);

  BasicContext fresh_context({}, 3, 1);
  auto fresh = create<Deformer>("velocity_mlp", "{width: 64, depth: 3, steps: 100, batch_size: 256, samples: 500}")
                   ->deform(s0, s1, c, fresh_context);
  const double fresh_mid = (fresh->positions(s0.vertices, 0.5) - turned).rowwise().norm().mean() / diagonal;
  const double fresh_end = (fresh->positions(s0.vertices, 1.0) - s1.vertices).rowwise().norm().mean() / diagonal;
  std::cout << "fresh: mid error " << fresh_mid << ", end error " << fresh_end << "\n";
  EXPECT_GT(fresh_end, 5 * end_error);
}

TEST(VelocityMlp, InitStepsNeedInit) {
  EXPECT_EQ(error_text<ConfigError>([] { create<Deformer>("velocity_mlp", "{init_steps: 100}"); }),
            "<test>:1:14: params.init_steps: init_steps has no effect unless init: arap_interpolation");
}

TEST(VelocityMlp, ContradictoryLearningRatesAreAConfigError) {
  EXPECT_EQ(error_text<ConfigError>(
                [] { create<Deformer>("velocity_mlp", "{learning_rate: 1e-4, min_learning_rate: 1e-3}"); }),
            "<test>:1:42: params.min_learning_rate: min_learning_rate = 0.001 exceeds learning_rate = 0.0001");
}

TEST(VelocityMlp, JacobianBatchBeyondTheBatchIsAConfigError) {
  EXPECT_EQ(
      error_text<ConfigError>([] { create<Deformer>("velocity_mlp", "{batch_size: 128, jacobian_batch_size: 256}"); }),
      "<test>:1:40: params.jacobian_batch_size: jacobian_batch_size = 256 exceeds batch_size = 128");
  // Unset, it is the preset's (cpu: 64) or the whole batch when that is smaller.
  EXPECT_NO_THROW(create<Deformer>("velocity_mlp", "{batch_size: 32}"));
}

TWOSQ_CONFORMANCE(VelocityMlp, twosq::testing::ConformanceCase{
                                   .type = "velocity_mlp",
                                   .params = "{width: 16, depth: 2, steps: 10, batch_size: 64, samples: 100}",
                                   .bad_params = {{"{euler_steps: 0}",
                                                   "euler_steps = 0 violates the constraint 1 <= euler_steps <= 1000"},
                                                  {"{preset: gpu}", "'gpu' is not one of: cpu, paper"}}});
