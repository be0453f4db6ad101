// Ablation grids: the grid file and dataset checks (exact messages), the cells' order and overrides, and whole
// grids through the `twosq` executable on the example pair (parallel cells, results, resume after SIGKILL, a failed
// cell, the node cache shared by cells, Slurm missing), and the local backend in process (a worker killed or failed).
#include "twosq/core/grid.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "test_support.hpp"
#include "twosq/core/grid_execution.hpp"
#include "twosq/error.hpp"

namespace fs = std::filesystem;
using namespace twosq;
using twosq::test::error_text;
using twosq::test::quote;
using twosq::test::read_text;

namespace {

const fs::path kExample = fs::path(TWOSQ_SOURCE_DIR) / "examples" / "data";
const fs::path kBaseline = fs::path(TWOSQ_SOURCE_DIR) / "configs" / "graphs" / "baseline.yaml";

void write(const fs::path& path, const std::string& text) {
  fs::create_directories(path.parent_path());
  std::ofstream(path) << text;
}

/// A grid file in `dir` over the baseline graph (mesh_file ×2 → identity → linear_interpolation, metrics).
fs::path grid_file(const fs::path& dir, const std::string& body, const std::string& name = "grid.yaml") {
  const fs::path path = dir / name;
  write(path, "base: " + kBaseline.string() + "\n" + body);
  return path;
}

std::string twosq(const std::string& args) { return std::string("'") + TWOSQ_EXE + "' " + args; }

twosq::test::Result run_grid(const fs::path& dir, const std::string& args, const std::string& env = "") {
  return twosq::test::run_in(dir, twosq("grid " + args), "TWOSQ_REGISTRY_CACHE= " + env);
}

}  // namespace

// ---- the grid file -----------------------------------------------------------------------------------------

TEST(GridFile, CellsAreTheProductInFileOrderWithZipGroupsAdvancingTogether) {
  const fs::path dir = twosq::test::scratch_dir("grid");
  const auto grid = core::load_grid(grid_file(dir,
                                              "grid:\n"
                                              "  nodes.area.params.frames: [5, 11]\n"
                                              "zip:\n"
                                              "  - label: [short, long]\n"
                                              "    name: length\n"
                                              "    nodes.export.params.frames: [2, 4]\n"
                                              "    nodes.truth.params.times: [[0.5], [0.5, 1.0]]\n"));
  EXPECT_EQ(grid.columns(), (std::vector<std::string>{"nodes.area.params.frames", "length"}));
  const auto runs = core::grid_runs(grid);
  ASSERT_EQ(runs.size(), 4u);
  EXPECT_EQ(runs[0].id, "c000");
  EXPECT_EQ(runs[3].id, "c003");
  EXPECT_EQ(runs[1].values, (std::vector<std::string>{"5", "long"}));
  EXPECT_EQ(runs[2].values, (std::vector<std::string>{"11", "short"}));
  EXPECT_EQ(runs[1].overrides, (std::vector<std::string>{"nodes.area.params.frames=5", "nodes.export.params.frames=4",
                                                         "nodes.truth.params.times=[0.5, 1.0]"}));
  EXPECT_EQ(runs[1].dir, fs::path("cells") / "c001");
  EXPECT_EQ(runs[1].config.find("nodes")->find("export")->find("params")->find("frames")->scalar, "4");
}

TEST(GridFile, BadGridsAreRefusedWithTheKeyAndWhatIsAccepted) {
  const fs::path dir = twosq::test::scratch_dir("grid");
  auto error = [&](const std::string& body) { return error_text([&] { core::load_grid(grid_file(dir, body)); }); };
  const std::string g = (dir / "grid.yaml").string();
  EXPECT_EQ(error("grids:\n  nodes.area.params.frames: [5]\n"),
            g + ":2:1: grids: unknown key 'grids' in a grid (accepted: base, dataset, cases, bind, grid, zip, report); "
                "did you mean 'grid'?");
  EXPECT_EQ(error("grid:\n  nodes.aera.params.frames: [5]\n"),
            g + ":3:3: grid.nodes.aera.params.frames: 'nodes.aera.params.frames': the base graph has no node 'aera'; "
                "did you mean 'area'?");
  EXPECT_EQ(error("grid:\n  node.area.params.frames: [5]\n"),
            g + ":3:3: grid.node.area.params.frames: 'node.area.params.frames': a key must start with 'nodes.<id>' or "
                "'run.'; did you mean 'nodes'?");
  EXPECT_EQ(error("grid:\n  nodes.area.parms.frames: [5]\n"),
            g + ":3:3: grid.nodes.area.parms.frames: 'nodes.area.parms.frames': a node has stage, plugin, inputs and "
                "params, not 'parms'; did you mean 'params'?");
  EXPECT_EQ(error("grid:\n  nodes.area.params.frames: []\n"),
            g + ":3:29: grid.nodes.area.params.frames: the list of values is empty");
  EXPECT_EQ(error("grid:\n  nodes.area.params.frames: 5\n"),
            g + ":3:29: grid.nodes.area.params.frames: expected a list of values to sweep, got '5' (write [5] for a "
                "single value)");
  EXPECT_EQ(error("zip:\n  - nodes.area.params.frames: [5, 11]\n    nodes.export.params.frames: [2]\n"),
            g + ":4:33: zip[0].nodes.export.params.frames: zip lengths differ: 'nodes.export.params.frames' has 1 "
                "values, 'nodes.area.params.frames' has 2 (the values of a group advance together)");
  EXPECT_EQ(error("grid: {nodes.area.params.frames: [5]}\nreport: [truth]\n"),
            g + ":3:10: report[0]: expected <metric node>.<figure>, got 'truth'");
  EXPECT_EQ(error("grid: {nodes.area.params.frames: [5]}\nreport: [trth.vertex_error]\n"),
            g + ":3:10: report[0]: the base graph has no metric node 'trth'; did you mean 'truth'?");
  EXPECT_EQ(error(""), g + ": nothing to sweep: give grid: (key → values) or zip: (groups)");
  EXPECT_EQ(error("bind: {a: nodes.source.params.path}\ngrid: {nodes.area.params.frames: [5]}\n"),
            g + ":2:1: bind: bind: refers to a dataset, but the grid has no dataset:");
}

TEST(GridFile, ADatasetRootNamesItsFolderThroughTheEnvironment) {
  const fs::path dir = twosq::test::scratch_dir("grid");
  const std::string cases = "\ncases:\n  - id: bull\n    source: bull_s0.off\n    target: bull_s1.off\n";
  write(dir / "cases.yaml", "root: ${TWOSQ_TEST_DATA}/data" + cases);
  ::unsetenv("TWOSQ_TEST_DATA");
  EXPECT_EQ(error_text([&] { core::load_dataset(dir / "cases.yaml"); }),
            (dir / "cases.yaml").string() +
                ":1:7: root: '${TWOSQ_TEST_DATA}/data' needs the environment variable TWOSQ_TEST_DATA, which is not "
                "set: set it to the folder that holds the data (e.g. TWOSQ_TEST_DATA=/path/to/data)");
  ::setenv("TWOSQ_TEST_DATA", kExample.parent_path().string().c_str(), 1);
  const core::Dataset d = core::load_dataset(dir / "cases.yaml");
  ASSERT_EQ(d.cases.size(), 1u);
  ::unsetenv("TWOSQ_TEST_DATA");
  write(dir / "cases.yaml", "root: ${lower}" + cases);
  EXPECT_EQ(error_text([&] { core::load_dataset(dir / "cases.yaml"); }),
            (dir / "cases.yaml").string() +
                ":1:7: root: '${lower}': ${...} must name an environment variable (A-Z, 0-9, _), e.g. ${TWOSQ_DATA}");
}

TEST(GridFile, DatasetCasesNeedTheirFilesAndBindFieldsTheyHave) {
  const fs::path dir = twosq::test::scratch_dir("grid");
  write(dir / "cases.yaml", "root: " + kExample.string() +
                                "\ncases:\n"
                                "  - id: bull\n"
                                "    source: bull_s0.off\n"
                                "    target: bull_s1.off\n"
                                "  - id: gone\n"
                                "    source: bull_s0.off\n"
                                "    target: missing.off\n");
  EXPECT_EQ(error_text([&] { core::load_dataset(dir / "cases.yaml"); }),
            (dir / "cases.yaml").string() + ":8:13: cases[1].target: case 'gone', field 'target': file '" +
                (kExample / "missing.off").string() + "' not found");
  write(dir / "cases.yaml", "root: " + kExample.string() +
                                "\ncases:\n"
                                "  - id: bull\n"
                                "    source: bull_s0.off\n"
                                "    target: bull_s1.off\n"
                                "  - id: bull\n"
                                "    source: bull_s0.off\n");
  EXPECT_EQ(error_text([&] { core::load_dataset(dir / "cases.yaml"); }),
            (dir / "cases.yaml").string() + ":6:9: cases[1].id: duplicate case id 'bull'");
  write(dir / "cases.yaml", "root: " + kExample.string() +
                                "\ncases:\n"
                                "  - id: bull\n"
                                "    source: bull_s0.off\n"
                                "    target: bull_s1.off\n"
                                "    truth: [bull_mid.off]\n"
                                "  - id: plain\n"
                                "    source: bull_s0.off\n"
                                "    target: bull_s1.off\n");
  const std::string g = (dir / "grid.yaml").string();
  EXPECT_EQ(error_text([&] {
              core::load_grid(grid_file(dir,
                                        "dataset: cases.yaml\nbind:\n  sorce: nodes.source.params.path\n"
                                        "grid: {nodes.area.params.frames: [5]}\n"));
            }),
            g + ":4:3: bind.sorce: no case of " + (dir / "cases.yaml").string() +
                " has a field 'sorce'; did you mean 'source'?");
  // A case without a metric's ground truth drops that metric; without a generator's input, it is an error.
  const auto grid = core::load_grid(grid_file(dir,
                                              "dataset: cases.yaml\nbind:\n  source: nodes.source.params.path\n"
                                              "  target: nodes.target.params.path\n"
                                              "  truth: nodes.truth.params.ground_truth\n"
                                              "grid: {nodes.area.params.frames: [5]}\n"));
  const auto runs = core::grid_runs(grid);
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].id, "c000/bull");
  EXPECT_EQ(runs[1].dir, fs::path("cells") / "c000" / "plain");
  EXPECT_TRUE(runs[0].dropped.empty());
  EXPECT_EQ(runs[1].dropped, std::vector<std::string>{"truth"});
  EXPECT_EQ(runs[1].config.find("nodes")->find("truth"), nullptr);
  EXPECT_EQ(runs[0].overrides.back(), "nodes.truth.params.ground_truth=[" + (kExample / "bull_mid.off").string() + "]");
  const auto bad = core::load_grid(grid_file(dir,
                                             "dataset: cases.yaml\nbind:\n  truth: nodes.source.params.path\n"
                                             "grid: {nodes.area.params.frames: [5]}\n"));
  EXPECT_EQ(error_text([&] { core::grid_runs(bad); }), (dir / "cases.yaml").string() +
                                                           ":7:5: cases[1]: case 'plain' has no field 'truth', which "
                                                           "bind: maps to 'nodes.source.params.path' (not a metric "
                                                           "node, so every case needs it)");
}

// ---- the local backend, in process ----------------------------------------------------------------------

TEST(GridExecution, AWorkerThatLeavesNoStatusIsFailedByItsExitCodeOrKilledByItsSignal) {
  const fs::path dir = twosq::test::scratch_dir("grid");
  core::GridPlan plan{core::load_grid(grid_file(dir, "grid:\n  nodes.area.params.frames: [5, 11, 17]\n")), {}, {}};
  plan.runs = core::grid_runs(plan.grid);
  plan.hashes.assign(plan.runs.size(), "h");
  // The worker gets `--run ID --threads N` as $1 … $4: c000 fails, c001 is killed, c002 records its own failure
  // (which is what counts, not its exit code).
  const std::string script =
      "case \"$2\" in c000) echo working; echo 'gave up'; exit 3;; c001) kill -KILL $$;; esac; mkdir -p " +
      quote((dir / "out" / "cells" / "c002").string()) +
      " && printf '%s' '{\"status\": \"failed\", \"config\": \"h\", \"error\": \"bad input\"}' > " +
      quote((dir / "out" / "cells" / "c002" / "status.json").string()) + "; exit 1";
  core::GridExecution grid{.plan = plan, .out = dir / "out", .worker = {"/bin/sh", "-c", script, "sh"}};
  std::vector<std::string> finished;
  grid.on_finished = [&](const core::GridRun& run, const core::RunOutcome& o, double) {
    finished.push_back(run.id + " " + o.status);
  };
  const auto pending = grid.pending(false);
  ASSERT_EQ(pending.size(), 3u);
  core::run_grid_locally(grid, pending, 1);
  EXPECT_EQ(finished, (std::vector<std::string>{"c000 failed", "c001 killed", "c002 failed"}));
  EXPECT_EQ(grid.outcomes[0].error, "exit code 3: working / gave up");
  EXPECT_EQ(grid.outcomes[1].error, "killed by signal 9 (Killed)");
  EXPECT_EQ(grid.outcomes[2].error, "bad input");
  EXPECT_EQ(grid.succeeded(), 0u);
  EXPECT_NE(read_text(dir / "out" / "results.csv").find("c001,,11,killed,killed by signal 9 (Killed)\n"),
            std::string::npos)
      << read_text(dir / "out" / "results.csv");
  // Run again: the killed run runs again; the one that recorded its failure stays failed unless retried.
  EXPECT_EQ(grid.pending(false), (std::vector<std::size_t>{0, 1}));
  EXPECT_EQ(grid.pending(true), (std::vector<std::size_t>{0, 1, 2}));
}

// ---- whole grids -------------------------------------------------------------------------------------------

class Grids : public ::testing::Test {
 protected:
  fs::path dir = twosq::test::scratch_dir("grid");
  fs::path cache = dir / "cache";
  std::string base_grid = "grid:\n  nodes.area.params.frames: [5, 11]\n  nodes.export.params.frames: [2, 3]\n";
};

TEST_F(Grids, RunsEveryCellAndTabulatesTheFigures) {
  const fs::path grid = grid_file(dir, base_grid + "report: [truth.vertex_error, area.area_deviation]\n");
  const auto r = run_grid(dir, quote(grid.string()) + " --out out --jobs 2 --cache cache");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("twosq grid: 4 of 4 runs succeeded ("), std::string::npos) << r.out;
  for (const char* cell : {"c000", "c001", "c002", "c003"}) {
    const fs::path run = dir / "out" / "cells" / cell;
    EXPECT_TRUE(fs::exists(run / "config.yaml")) << cell;
    EXPECT_TRUE(fs::exists(run / "metrics.json")) << cell;
    EXPECT_NE(read_text(run / "status.json").find("\"ok\""), std::string::npos) << cell;
  }
  const std::string csv = read_text(dir / "out" / "results.csv");
  const auto header = csv.substr(0, csv.find('\n'));
  EXPECT_EQ(header.rfind("cell,case,nodes.area.params.frames,nodes.export.params.frames,status,error,"
                         "area.area_deviation,",
                         0),
            0u)
      << header;
  EXPECT_NE(csv.find("\nc002,,11,2,ok,,"), std::string::npos) << csv;
  // SAσ over 5 frames differs from that over 11; the exporter's frame count changes no figure.
  const std::string md = read_text(dir / "out" / "results.md");
  EXPECT_NE(md.find("| cell | nodes.area.params.frames | nodes.export.params.frames | truth.vertex_error | "
                    "area.area_deviation |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("**"), std::string::npos) << md;
  EXPECT_TRUE(fs::exists(dir / "out" / "cells" / "c003" / "export" / "frame_0002.ply"));
  EXPECT_FALSE(fs::exists(dir / "out" / "cells" / "c002" / "export" / "frame_0002.ply"));
}

TEST_F(Grids, AKilledGridFinishesOnlyTheMissingCellsWithTheSameResults) {
  const fs::path grid = grid_file(dir, base_grid);
  ASSERT_EQ(run_grid(dir, quote(grid.string()) + " --out whole --no-cache").code, 0);
  // Start it again elsewhere, kill it (SIGKILL) once a cell is done.
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::chdir(dir.c_str());
    ::execl(TWOSQ_EXE, TWOSQ_EXE, "grid", grid.c_str(), "--out", "killed", "--no-cache", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!fs::exists(dir / "killed" / "cells" / "c001" / "status.json") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(fs::exists(dir / "killed" / "cells" / "c001" / "status.json"));
  const auto r = run_grid(dir, quote(grid.string()) + " --out killed --no-cache");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find(" to run, "), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("4 to run"), std::string::npos) << r.err;
  EXPECT_EQ(read_text(dir / "killed" / "results.csv"), read_text(dir / "whole" / "results.csv"));
  // Run once more: nothing is left to do, and nothing changes.
  const auto again = run_grid(dir, quote(grid.string()) + " --out killed --no-cache");
  EXPECT_NE(again.err.find("0 to run, 4 done before"), std::string::npos) << again.err;
  EXPECT_EQ(read_text(dir / "killed" / "results.csv"), read_text(dir / "whole" / "results.csv"));
}

TEST_F(Grids, AnotherGridsDirectoryIsRefusedAndReplacedOnlyWithOverwrite) {
  const fs::path a = grid_file(dir, "grid:\n  nodes.area.params.frames: [5, 11, 7]\n", "a.yaml");
  const fs::path b = grid_file(dir, "grid:\n  nodes.area.params.frames: [4, 6]\n", "b.yaml");
  ASSERT_EQ(run_grid(dir, quote(a.string()) + " --out out --no-cache").code, 0);
  const std::string a_results = read_text(dir / "out" / "results.csv");
  const auto refused = run_grid(dir, quote(b.string()) + " --out out --no-cache");
  EXPECT_EQ(refused.code, 2);
  EXPECT_EQ(refused.err, "twosq grid: --out out holds the results of another grid (" +
                             fs::absolute(a).lexically_normal().string() +
                             "); pass --overwrite to replace them, or choose another --out\n");
  EXPECT_EQ(read_text(dir / "out" / "results.csv"), a_results);  // nothing recomputed, nothing stale
  // The same file with other values is another grid too.
  grid_file(dir, "grid:\n  nodes.area.params.frames: [5, 12, 7]\n", "a.yaml");
  const auto edited = run_grid(dir, quote(a.string()) + " --out out --no-cache");
  EXPECT_EQ(edited.code, 2);
  EXPECT_NE(edited.err.find("holds the results of another grid (" + fs::absolute(a).lexically_normal().string() +
                            ", with other runs or values)"),
            std::string::npos)
      << edited.err;
  // --overwrite: B's two cells, A's third one gone.
  const auto replaced = run_grid(dir, quote(b.string()) + " --out out --no-cache --overwrite");
  ASSERT_EQ(replaced.code, 0) << replaced.err;
  EXPECT_FALSE(fs::exists(dir / "out" / "cells" / "c002"));
  const std::string csv = read_text(dir / "out" / "results.csv");
  EXPECT_NE(csv.find("\nc000,,4,ok,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\nc001,,6,ok,"), std::string::npos) << csv;
  EXPECT_EQ(csv.find("\nc002,"), std::string::npos) << csv;
  // B again: resumed, nothing to run.
  const auto again = run_grid(dir, quote(b.string()) + " --out out --no-cache");
  EXPECT_EQ(again.code, 0) << again.err;
  EXPECT_NE(again.err.find("0 to run, 2 done before"), std::string::npos) << again.err;
}

TEST_F(Grids, AFailedCellIsRecordedAndTheOthersRun) {
  write(dir / "broken.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n");  // truncated: readable only at run time
  write(dir / "cases.yaml", "cases:\n  - id: bull\n    source: " + (kExample / "bull_s0.off").string() +
                                "\n  - id: broken\n    source: broken.off\n");
  const fs::path grid = grid_file(dir,
                                  "dataset: cases.yaml\nbind: {source: nodes.source.params.path}\n"
                                  "grid:\n  nodes.area.params.frames: [5, 11]\n");
  const auto r = run_grid(dir, quote(grid.string()) + " --out out --no-cache --jobs 2");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.out.find("twosq grid: 2 of 4 runs succeeded ("), std::string::npos) << r.out;
  const std::string csv = read_text(dir / "out" / "results.csv");
  EXPECT_NE(csv.find("\nc000,bull,5,ok,,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\nc001,broken,11,failed,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("broken.off"), std::string::npos) << csv;
  EXPECT_NE(read_text(dir / "out" / "results.md").find("- c001/broken: failed — "), std::string::npos);
}

TEST_F(Grids, ACellThatFailsValidationStopsTheGridBeforeAnyCellRuns) {
  const fs::path grid = grid_file(dir, "grid:\n  nodes.area.params.frames: [5, 1]\n");
  const auto r = run_grid(dir, quote(grid.string()) + " --out out --no-cache");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "twosq: config error: " + (dir / "grid.yaml").string() +
                       ":3:33: nodes.area.params.frames: cell c001 (nodes.area.params.frames=1): frames = 1 "
                       "violates the constraint 2 <= frames <= 100000\n");
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST_F(Grids, CellsShareTheirCommonNodesThroughTheCache) {
  // Two deformers over the same matcher: the second cell and a second grid reuse the stored matches.
  const fs::path grid = grid_file(dir, "grid:\n  nodes.area.params.frames: [5, 11]\n");
  ASSERT_EQ(run_grid(dir, quote(grid.string()) + " --out first --cache cache").code, 0);
  ASSERT_EQ(run_grid(dir, quote(grid.string()) + " --out second --cache cache").code, 0);
  int hits = 0, stored = 0;
  for (const char* out : {"first", "second"})
    for (const char* cell : {"c000", "c001"}) {
      const auto m = nlohmann::json::parse(read_text(dir / out / "cells" / cell / "metrics.json"));
      const std::string state = m["nodes"]["match"].value("cache", "");
      hits += state == "hit";
      stored += state == "stored";
    }
  EXPECT_EQ(stored, 1);
  EXPECT_EQ(hits, 3);
}

TEST_F(Grids, SlurmWithoutSbatchSubmitsNothing) {
  const fs::path grid = grid_file(dir, base_grid);
  const auto r = run_grid(dir, quote(grid.string()) + " --out out --no-cache --backend slurm", "PATH=/nonexistent");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.substr(r.err.find('\n') + 1),
            "twosq grid: --backend slurm needs Slurm's sbatch, and there is none on PATH; nothing was submitted "
            "(install Slurm's client commands, or run with --backend local)\n");
  EXPECT_FALSE(fs::exists(dir / "out" / "slurm" / "job.json"));
}

TEST_F(Grids, BadCommandLines) {
  const fs::path grid = grid_file(dir, base_grid);
  EXPECT_EQ(run_grid(dir, quote(grid.string()) + " --jobs 0").err, "twosq grid: --jobs 0 is out of range (1 … 256)\n");
  EXPECT_EQ(run_grid(dir, quote(grid.string()) + " --backend pbs").err,
            "twosq grid: unknown --backend 'pbs' (accepted: local, slurm)\n");
  // A second coordinator on the same grid directory is refused while the first holds its lock.
  write(dir / "busy" / "grid.json", "{}\n");
  const int fd = ::open((dir / "busy" / ".grid.lock").c_str(), O_RDWR | O_CREAT, 0644);
  ASSERT_EQ(::flock(fd, LOCK_EX), 0);
  EXPECT_EQ(run_grid(dir, quote(grid.string()) + " --out busy --no-cache").err,
            "twosq grid: another twosq grid is running in busy (it holds busy/.grid.lock); wait for it to finish\n");
  ::close(fd);
  write(dir / "full" / "mine.txt", "mine");
  const auto r = run_grid(dir, quote(grid.string()) + " --out full --no-cache");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.substr(r.err.find("twosq grid: --out")),
            "twosq grid: --out full is not empty and holds no grid (no grid.json); nothing in it is touched: choose "
            "a new or empty directory\n");
  EXPECT_EQ(read_text(dir / "full" / "mine.txt"), "mine");
  // A task file that is something else: refused without echoing its lines.
  const auto task = run_grid(dir, quote(grid.string()) + " --task-file /etc/passwd --task 0 --out t --no-cache");
  EXPECT_EQ(task.code, 2);
  EXPECT_EQ(task.err,
            "twosq grid: line 1 of /etc/passwd names no run of this grid (a task file lists run ids, one per line, as "
            "twosq grid writes it)\n");
}
