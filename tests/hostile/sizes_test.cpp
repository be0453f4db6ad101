// Hostile sizes: every size, count and thread parameter has an upper bound, and where a product of several
// could still exhaust the memory the stage estimates it before the work starts and refuses with the figure and
// the budget (TWOSQ_MEMORY_BUDGET sets a small one here). Long trajectories stream.
#include <cstdlib>

#include "hostile.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/options.hpp"
#include "twosq/resources.hpp"
#include "twosq/testing/harness.hpp"

namespace twosq::hostile {
namespace {

using twosq::testing::create;
using twosq::testing::icosphere;
using twosq::testing::identity_correspondences;

/// Sets TWOSQ_MEMORY_BUDGET while it lives.
struct Budget {
  explicit Budget(const char* value) { ::setenv("TWOSQ_MEMORY_BUDGET", value, 1); }
  ~Budget() { ::unsetenv("TWOSQ_MEMORY_BUDGET"); }
};

template <class F>
std::string config_error(F&& f) {
  return twosq::test::error_text<ConfigError>(f);
}

TEST(Sizes, VelocityNetworkAndBatchSizesAreBounded) {
  EXPECT_EQ(config_error([] { create<Deformer>("velocity_mlp", "{width: 1000000}"); }),
            "<test>:1:9: params.width: width = 1000000 violates the constraint 0 <= width <= 4096");
  EXPECT_EQ(config_error([] { create<Deformer>("velocity_mlp", "{batch_size: 2000000000}"); }),
            "<test>:1:14: params.batch_size: batch_size = 2000000000 violates the constraint 0 <= batch_size <= "
            "1048576");
  EXPECT_EQ(config_error([] { create<Deformer>("velocity_mlp", "{depth: 65}"); }),
            "<test>:1:9: params.depth: depth = 65 violates the constraint 0 <= depth <= 64");
}

TEST(Sizes, VelocityRefusesAStepBeyondTheMemoryBudget) {
  const Budget budget("1M");
  const Mesh s = icosphere(2);
  auto d = create<Deformer>("velocity_mlp", "{batch_size: 4096, steps: 1, samples: 100, save_field: false}");
  BasicContext context;
  const std::string e = twosq::test::error_text<InputError>(
      [&] { d->deform(s, s, identity_correspondences(s.num_vertices()), context); });
  EXPECT_EQ(e.rfind("velocity_mlp: a training step at batch_size 4096 (width 64, depth 4, 5 Euler steps, 262 target "
                    "points) needs about ",
                    0),
            0u)
      << e;
  EXPECT_NE(e.find("; the memory budget is 1 MB (TWOSQ_MEMORY_BUDGET); lower batch_size, width or depth"),
            std::string::npos)
      << e;
}

// in_betweens: target_path keeps its `frames` solved frames (arap_interpolation keeps only the end pose).
TEST(Sizes, ArapRefusesToKeepMoreFramesThanTheBudget) {
  const Budget budget("10k");
  const Mesh s = icosphere(2);
  BasicContext context;
  EXPECT_EQ(twosq::test::error_text<InputError>([&] {
              create<Deformer>("ceres_arap", "{frames: 1000, in_betweens: target_path}")
                  ->deform(s, s, identity_correspondences(s.num_vertices()), context);
            }),
            "ceres_arap: keeping 1000 frames of 162 vertices needs about 3.89 MB; the memory budget is 10 kB "
            "(TWOSQ_MEMORY_BUDGET); lower `frames` (positions(t) interpolates between them; exporters stream any "
            "count)");
}

// in_betweens: target_path (each frame a solve); arap_interpolation always streams (one back-substitution a frame).
TEST(Sizes, ArapStreamsATrajectoryTooLongToKeep) {
  const Mesh s = icosphere(2),
             t = twosq::testing::transformed(s, Eigen::Matrix3d::Identity() * 1.2, Eigen::Vector3d(0.1, 0, 0));
  BasicContext context;
  const auto kept = create<Deformer>("ceres_arap", "{in_betweens: target_path}")
                        ->deform(s, t, identity_correspondences(s.num_vertices()), context);
  const std::vector<Points> reference = kept->trajectory(s.vertices, 60);
  const Budget budget("200k");  // 60 frames × 162 vertices × 24 B = 233 kB: more than a quarter of it
  const auto streamed = create<Deformer>("ceres_arap", "{in_betweens: target_path}")
                            ->deform(s, t, identity_correspondences(s.num_vertices()), context);
  Index seen = 0;
  streamed->for_each_frame(s.vertices, 60, [&](Index k, double, const Points& p) {
    EXPECT_EQ(k, seen++);
    EXPECT_TRUE(p.isApprox(reference[std::size_t(k)], 1e-12)) << "frame " << k;
  });
  EXPECT_EQ(seen, 60);
}

TEST(Sizes, ThreadsAreClampedToTheMachineAndTheLogSaysSo) {
  BasicContext context({}, 0, 100000);
  EXPECT_EQ(resolve_threads(0, context), max_threads());
  EXPECT_EQ(resolve_threads(3, context), 3);
  ASSERT_EQ(context.lines().size(), 1u);
  EXPECT_EQ(context.lines()[0],
            "threads = 100000 clamped to " + std::to_string(max_threads()) + " (4 × the hardware threads)");
}

TEST(Sizes, SpectralSizesAreBounded) {
  EXPECT_EQ(config_error([] { create<Descriptor>("wks", "{num_eigenvectors: 5000}"); }),
            "<test>:1:20: params.num_eigenvectors: num_eigenvectors = 5000 violates the constraint 1 <= "
            "num_eigenvectors <= 1000");
  EXPECT_EQ(config_error([] { create<Matcher>("functional_map", "{spectral_end: 5000}"); }),
            "<test>:1:16: params.spectral_end: spectral_end = 5000 violates the constraint 1 <= spectral_end <= 1000");
  EXPECT_EQ(config_error([] { create<Descriptor>("hks", "{num_times: 100000}"); }),
            "<test>:1:13: params.num_times: num_times = 100000 violates the constraint 1 <= num_times <= 10000");
}

TEST(Sizes, TheBudgetAndItsFigures) {
  {
    const Budget budget("2.5G");
    EXPECT_EQ(memory_budget(), 2'500'000'000u);
    EXPECT_EQ(memory_budget_source(), "TWOSQ_MEMORY_BUDGET");
  }
  EXPECT_GT(memory_budget(), 0u);
  EXPECT_EQ(format_bytes(512), "512 B");
  EXPECT_EQ(format_bytes(3.89e6), "3.89 MB");
  EXPECT_EQ(format_bytes(1.9e12), "1.9 TB");
  const Budget budget("1k");
  EXPECT_EQ(twosq::test::error_text<InputError>([] { check_memory(5e9, "demo", "a big thing", "; do less"); }),
            "demo: a big thing needs about 5 GB; the memory budget is 1 kB (TWOSQ_MEMORY_BUDGET); do less");
}

}  // namespace
}  // namespace twosq::hostile
