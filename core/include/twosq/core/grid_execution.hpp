// Running a grid (grid.hpp): the plan (every run's graph built and hashed before anything runs), the grid's
// directory, the worker that runs one cell × case, and the two backends that run the missing runs: local
// processes, `jobs` at a time, or one Slurm job array. Each run is a process of its own (the worker command), so
// a run that crashes or is killed takes nothing else with it; a grid run again runs only what is missing.
#pragma once
#include <cstddef>
#include <filesystem>
#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "twosq/core/graph.hpp"
#include "twosq/core/grid.hpp"
#include "twosq/core/registry.hpp"
#include "twosq/error.hpp"

namespace twosq::core {

/// A grid that cannot run as asked: its directory holds something else or another coordinator holds it, a Slurm
/// job of it is still queued, there is no sbatch, a worker names no run. Nothing was run; the message says why.
class GridRefused : public Error {
 public:
  using Error::Error;
  ~GridRefused() override;
};

/// The grid, its runs in order and each run's resolved-config hash (run_config_hash).
struct GridPlan {
  Grid grid;
  std::vector<GridRun> runs;
  std::vector<std::string> hashes;
  const GridRun* find(const std::string& id) const;
  std::size_t index(const GridRun& run) const { return std::size_t(&run - runs.data()); }
};

/// Loads the grid and builds every run's graph (ConfigError naming the cell, its swept values and the case).
/// When `progress` is given and validation takes longer than 5 s, says how far it is there every 5 s.
GridPlan plan_grid(const std::filesystem::path& grid_file, const Registry& registry, std::ostream* progress);

/// A worker's plan: the grid's runs with only the worker's run built and hashed (the coordinator validated the
/// others), and which run that is.
struct GridTask {
  GridPlan plan;
  std::size_t run = 0;
};

/// The worker of run `id`. GridRefused when the grid has no such run.
GridTask plan_grid_run(const std::filesystem::path& grid_file, const std::string& id, const Registry& registry);

/// A Slurm task's worker: the run on line `task` (0-based) of a task file the Slurm backend wrote, as
/// plan_grid_run. The file is read whole through the regular-file check (a FIFO or a device is refused).
/// GridRefused when there is no such line or it names no run.
GridTask plan_grid_task(const std::filesystem::path& grid_file, const std::filesystem::path& task_file, long task,
                        const Registry& registry);

/// One run's graph, with run.threads set to `threads` where the run leaves it 0 (`threads` 0: unchanged).
Graph build_grid_run(const GridPlan& plan, const GridRun& run, const Registry& registry, int threads);

/// Runs one cell × case in `out`/run.dir (resumed when that holds the same config, replaced when another) and
/// records ok or failed in its status.json. Progress goes to `progress`. Returns 0 (ok) or 1 (failed).
int run_grid_run(const GridPlan& plan, const GridRun& run, const std::filesystem::path& out, int threads,
                 const std::filesystem::path& cache, const Registry& registry, std::ostream* progress);

/// Makes `out` the directory of this grid: refuses a file, a directory holding anything but a grid, one another
/// coordinator holds (the lock stays taken until the process ends) and one of another grid unless `overwrite`
/// (then the old grid's run directories the new one lacks are removed); writes grid.json.
void claim_grid_directory(const GridPlan& plan, const std::filesystem::path& grid_file,
                          const std::filesystem::path& out, bool overwrite);

/// The running executable; a file rebuilt while it runs is named by its path, not "<path> (deleted)".
std::filesystem::path current_executable();

/// The command that runs one run of the grid: `EXECUTABLE grid GRID --out OUT (--cache DIR | --no-cache)`, every
/// path absolute. The backends append `--run ID --threads N` (local) or `--task-file FILE --task K --threads N`
/// (Slurm).
std::vector<std::string> grid_worker_command(const std::filesystem::path& executable,
                                             const std::filesystem::path& grid_file, const std::filesystem::path& out,
                                             const std::filesystem::path& cache);

/// A grid being run: the outcome of every run, kept in results.csv and results.md as outcomes arrive.
struct GridExecution {
  const GridPlan& plan;
  std::filesystem::path out;
  std::vector<std::string> worker;  ///< grid_worker_command
  std::vector<RunOutcome> outcomes = std::vector<RunOutcome>(plan.runs.size());
  /// Called for each run that finishes (`seconds` 0 when unknown); optional.
  std::function<void(const GridRun&, const RunOutcome&, double seconds)> on_finished = nullptr;
  /// Called while the backend waits; optional.
  std::function<void()> on_waiting = nullptr;

  /// Reads every run's stored outcome and returns the runs to do: those not ok, and not failed before unless
  /// `retry_failed`. Writes the tables.
  std::vector<std::size_t> pending(bool retry_failed);
  /// Stores run i's outcome, writes the tables, calls on_finished.
  void record(std::size_t i, RunOutcome outcome, double seconds);
  /// Writes results.csv and results.md.
  void refresh() const;
  std::size_t succeeded() const;
};

/// Runs the pending runs as local processes, `jobs` at a time, each with max_threads() / jobs threads and its
/// output in <out>/logs/<run>.txt. A run that leaves no status is killed (by a signal) or failed (its exit code
/// and its log's last lines).
void run_grid_locally(GridExecution& execution, const std::vector<std::size_t>& pending, int jobs);

/// A submitted Slurm job array: its id and the run of each array index.
struct SlurmJob {
  std::string id;
  std::vector<std::string> tasks;
};

/// The job last submitted for the grid in `out` (<out>/slurm/job.json), if any.
std::optional<SlurmJob> read_slurm_job(const std::filesystem::path& out);

/// Submits the pending runs as one job array (`jobs` at a time, named `name`, `sbatch_args` passed on) and records
/// it. GridRefused without sbatch or while the grid's previous job is still queued.
SlurmJob submit_slurm_job(const GridExecution& execution, const std::vector<std::size_t>& pending, int jobs,
                          const std::string& name, const std::vector<std::string>& sbatch_args);

/// Waits until the job has left Slurm's queue, recording each run as its status appears; a task that left none
/// is judged from Slurm's record or its log (killed: cancelled, timed out, out of memory …; failed otherwise).
void wait_for_slurm_job(const SlurmJob& job, GridExecution& execution);

}  // namespace twosq::core
