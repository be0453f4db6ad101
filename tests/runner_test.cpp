// Tests of twosq::core::run_graph's log with an in-process descriptor (`waits`) that takes as long as it is told:
// a node that runs longer than the heartbeat without a line gets one per heartbeat, naming it, its time and its
// last progress; a quick node gets none.
#include "twosq/core/runner.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "test_support.hpp"
#include "twosq/core/config.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/core/loader.hpp"
#include "twosq/error.hpp"
#include "twosq/options.hpp"

namespace fs = std::filesystem;
using namespace twosq;

namespace {

struct WaitsOptions {
  int milliseconds = 0;
  int reported = -1;  ///< progress reported before waiting: `reported` of 10 steps (-1: none)
};

/// Vertex positions as features, after waiting `milliseconds` (reporting `reported`/10 steps first).
class Waits final : public WithOptions<Descriptor, WaitsOptions> {
 private:
  void declare(OptionSpecs<WaitsOptions>& s) const override {
    s.integer("milliseconds", &WaitsOptions::milliseconds, "how long to wait").at_least(0).at_most(10000);
    s.integer("reported", &WaitsOptions::reported, "steps of 10 reported before waiting").at_least(-1).at_most(10);
  }
  Features do_describe(const Mesh& mesh, Context& context) override {
    if (options().reported >= 0) context.progress("steps", options().reported, 10, "cost 2.5");
    std::this_thread::sleep_for(std::chrono::milliseconds(options().milliseconds));
    return Features{"waits", mesh.vertices.cast<float>()};
  }
};

const core::Registry& registry() {
  static const core::Registry* r = [] {
    ::unsetenv("TWOSQ_PLUGIN_PATH");
    auto* reg = new core::Registry();
    core::load_plugins(core::plugin_search_path(), *reg);
    reg->add_in_process(StageType{StageKind::descriptor, "waits", "waits as long as it is told (runner_test)",
                                  [] { return std::unique_ptr<Stage>(new Waits()); }},
                        "runner_test");
    return reg;
  }();
  return *r;
}

class Runner : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = twosq::test::scratch_dir("runner");
    std::ofstream(dir_ / "tet.off") << "OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  }
  void TearDown() override { fs::remove_all(dir_); }

  /// Runs mesh_file → waits (with `params`) under `heartbeat`; returns log.txt, with the terminal's lines in `shown`.
  std::string run(const std::string& params, std::chrono::milliseconds heartbeat, std::string* shown = nullptr,
                  decltype(core::RunOptions::on_progress) on_progress = nullptr,
                  core::ExistingRun existing = core::ExistingRun::overwrite) {
    const fs::path config = dir_ / "graph.yaml";
    std::ofstream(config) << "nodes:\n"
                             "  load:\n    stage: generator\n    plugin: mesh_file\n    params:\n      path: "
                          << (dir_ / "tet.off").string()
                          << "\n"
                             "  slow:\n    stage: descriptor\n    plugin: waits\n    inputs:\n      mesh: load\n"
                             "    params: {"
                          << params << "}\n";
    core::Graph graph = core::build_graph(core::load_config(config.string()), registry());
    std::ostringstream progress;
    core::RunOptions options;
    options.out = dir_ / "run";
    options.progress = &progress;
    options.heartbeat = heartbeat;
    options.existing = existing;
    options.on_progress = std::move(on_progress);
    last_report_ = core::run_graph(graph, options);
    if (shown) *shown = progress.str();
    return twosq::test::read_text(dir_ / "run" / "log.txt");
  }

  static int count(const std::string& text, const std::string& what) {
    int n = 0;
    for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
    return n;
  }

  fs::path dir_;
  core::RunReport last_report_;
};

TEST_F(Runner, ANodeSilentForLongerThanTheHeartbeatLogsALinePerHeartbeat) {
  std::string shown;
  const std::string log = run("milliseconds: 1500", std::chrono::milliseconds(200), &shown);
  // 1.5 s at 200 ms: seven beats, fewer when the scheduler is slow (each waits 200 ms after the one before).
  const int beats = count(log, "  slow: working, ");
  EXPECT_GE(beats, 4) << log;
  EXPECT_LE(beats, 8) << log;
  EXPECT_NE(log.find("  slow: working, 1 s\n"), std::string::npos) << log;
  EXPECT_EQ(count(shown, "  slow: working, "), beats) << shown;  // no bar: every beat is shown too
  EXPECT_EQ(count(log, "  load: working"), 0) << log;            // the quick node has none
  // Each beat comes before the node's own line.
  EXPECT_LT(log.rfind("  slow: working, "), log.find("[2/2] slow")) << log;
}

TEST_F(Runner, TheHeartbeatCarriesTheNodesLastProgress) {
  const std::string log = run("milliseconds: 700, reported: 3", std::chrono::milliseconds(200));
  EXPECT_NE(log.find("  slow: working, 0 s (3/10 steps, cost 2.5)\n"), std::string::npos) << log;
}

TEST_F(Runner, AQuickNodeLogsNoHeartbeat) {
  const std::string log = run("milliseconds: 0", std::chrono::milliseconds(5000));
  EXPECT_EQ(count(log, "working"), 0) << log;
}

TEST_F(Runner, OnProgressSeesEachNodeStartAndItsStagesReports) {
  std::vector<std::string> seen;
  run("milliseconds: 0, reported: 3", std::chrono::milliseconds(5000), nullptr,
      [&](std::string_view node, std::string_view task, std::int64_t done, std::int64_t total,
          std::string_view status) {
        seen.push_back(std::string(node) + " " + std::string(task) + " " + std::to_string(done) + "/" +
                       std::to_string(total) + " " + std::string(status));
      });
  EXPECT_EQ(seen, (std::vector<std::string>{"load nodes 0/2 ", "slow nodes 1/2 ", "slow steps 3/10 cost 2.5"}));
}

TEST_F(Runner, InterruptedLeavesTheRunUnwrappedAndWhatWasStoredResumes) {
  const auto stop_at_slow = [](std::string_view node, std::string_view task, std::int64_t, std::int64_t,
                               std::string_view) {
    if (node == "slow" && task == "steps") throw core::Interrupted("stopped by the test");
  };
  try {
    run("milliseconds: 0, reported: 3", std::chrono::milliseconds(5000), nullptr, stop_at_slow);
    FAIL() << "no error";
  } catch (const core::Interrupted& e) {  // not a RunError naming the node
    EXPECT_STREQ(e.what(), "stopped by the test");
  }
  EXPECT_FALSE(fs::exists(dir_ / "run" / "slow" / "features.npy"));
  run("milliseconds: 0, reported: 3", std::chrono::milliseconds(5000), nullptr, nullptr, core::ExistingRun::resume);
  ASSERT_EQ(last_report_.nodes.size(), 2u);
  EXPECT_FALSE(last_report_.nodes[1].resumed);  // the interrupted node is computed on resume
  EXPECT_TRUE(fs::exists(dir_ / "run" / "slow" / "features.npy"));
}

TEST_F(Runner, AHeartbeatOutOfRangeIsRefused) {
  try {
    run("milliseconds: 0", std::chrono::milliseconds(10));
    FAIL() << "no error";
  } catch (const RunError& e) {
    EXPECT_STREQ(e.what(), "RunOptions::heartbeat is 10 ms (accepted: 100 ms to 1 h)");
  }
}

}  // namespace
