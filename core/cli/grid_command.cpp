// twosq grid: parses the command line and shows progress; core (twosq/core/grid_execution.hpp) validates every
// cell × case, runs the missing ones (local processes or a Slurm job array, each through `twosq grid --run ID`)
// and keeps results.csv / results.md current; plot.png at the end.
#include <unistd.h>

#include <boost/program_options.hpp>
#include <chrono>
#include <iomanip>
#include <iostream>

#include "commands.hpp"
#include "twosq/core/grid_execution.hpp"
#include "twosq/core/node_cache.hpp"
#include "twosq/resources.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace twosq::cli {

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kMaxJobs = 256;

/// Progress: a bar on a terminal, one line per finished run otherwise.
class Progress {
 public:
  Progress(std::size_t total, std::size_t done) : total_(total), done_(done), tty_(::isatty(2) == 1) {}
  void finished(const core::GridRun& run, const core::RunOutcome& o, double seconds) {
    ++done_;
    failed_ += o.status != "ok";
    if (tty_) {
      if (o.status != "ok")
        std::cerr << "\r\33[K"
                  << "twosq grid: " << run.id << " " << o.status << ": " << o.error << "\n";
      draw();
      return;
    }
    std::cerr << "twosq grid: [" << done_ << "/" << total_ << "] " << run.id << " " << o.status;
    if (o.status == "ok" && seconds > 0) std::cerr << " in " << std::fixed << std::setprecision(1) << seconds << " s";
    if (!o.error.empty()) std::cerr << ": " << o.error;
    std::cerr << "\n";
  }
  void draw() {
    if (!tty_) return;
    const int width = 30;
    const int filled = total_ ? int(double(done_) / double(total_) * width) : width;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
    std::cerr << "\r\33[K[" << std::string(std::size_t(filled), '#') << std::string(std::size_t(width - filled), '.')
              << "] " << done_ << "/" << total_ << " runs";
    if (failed_) std::cerr << ", " << failed_ << " failed";
    std::cerr << ", " << int(elapsed) << " s" << std::flush;
  }
  void end() {
    if (tty_) std::cerr << "\n";
  }

 private:
  std::size_t total_, done_, failed_ = 0;
  bool tty_;
  Clock::time_point start_ = Clock::now();
};

const char* kGridUsage =
    "twosq grid GRID [options]: runs every cell × case of an ablation grid (see configs/grids/)\n"
    "  --out DIR            the grid's directory (default runs/<grid name>): cells/<cell>[/<case>]/ run\n"
    "                       directories, results.csv, results.md, plot.png\n"
    "  --jobs N             runs at a time (default 1; Slurm: the array's %N throttle)\n"
    "  --backend B          local (default) or slurm (one job array, sbatch)\n"
    "  --cache DIR          the node cache shared by cells and grids (default: twosq's node cache)\n"
    "  --no-cache           compute every node in every cell\n"
    "  --retry-failed       rerun runs that failed before (default: kept as failed)\n"
    "  --overwrite          replace the results of another grid in --out (its runs the new grid lacks are\n"
    "                       deleted; a run with the same config is resumed)\n"
    "  --no-wait            slurm: submit and return (collect later with --collect)\n"
    "  --collect            slurm: wait for the grid's submitted job and gather its results\n"
    "  --sbatch-arg ARG     slurm: one more sbatch argument (repeatable), e.g. --sbatch-arg=--time=10\n"
    "A grid killed and run again runs only what is missing; exit code 0 when every run succeeded, 1 otherwise.\n";

/// A worker: one run, by id (--run, local jobs) or by array index into a task file (--task-file, --task: Slurm).
/// Returns the exit code.
int run_worker(const po::variables_map& vm, const fs::path& grid_file, const fs::path& out, int threads,
               const fs::path& cache, const core::Registry& registry) {
  if (!vm.count("run") && !vm.count("task")) throw UsageError("twosq grid: --task-file needs --task N");
  const core::GridTask task = vm.count("run") ? core::plan_grid_run(grid_file, vm["run"].as<std::string>(), registry)
                                              : core::plan_grid_task(grid_file, vm["task-file"].as<std::string>(),
                                                                     vm["task"].as<long>(), registry);
  return core::run_grid_run(task.plan, task.plan.runs[task.run], out, threads, cache, registry, &std::cout);
}

}  // namespace

int cmd_grid(const std::vector<std::string>& args) {
  po::options_description options("twosq grid GRID [options]");
  options.add_options()("grid", po::value<std::string>(), "grid file")("out,o", po::value<std::string>(), "")(
      "jobs,j", po::value<int>()->default_value(1), "")("backend", po::value<std::string>()->default_value("local"),
                                                        "")("cache", po::value<std::string>(), "")("no-cache", "")(
      "retry-failed", "")("overwrite", "")("no-wait", "")("collect", "")(
      "sbatch-arg", po::value<std::vector<std::string>>(), "")("run", po::value<std::string>(), "")(
      "task-file", po::value<std::string>(), "")("task", po::value<long>(), "")(
      "threads", po::value<int>()->default_value(0), "")("help,h", "");
  po::positional_options_description positional;
  positional.add("grid", 1);
  po::variables_map vm;
  try {
    po::store(po::command_line_parser(args).options(options).positional(positional).run(), vm);
    po::notify(vm);
  } catch (const po::error& e) {
    throw UsageError(std::string("twosq grid: ") + e.what() + " (see twosq grid --help)");
  }
  if (vm.count("help")) return std::cout << kGridUsage, 0;
  if (!vm.count("grid"))
    throw UsageError("twosq grid: missing the GRID argument (usage: twosq grid GRID [options]; see twosq grid --help)");
  const fs::path grid_file = vm["grid"].as<std::string>();
  const int jobs = vm["jobs"].as<int>();
  if (jobs < 1 || jobs > kMaxJobs)
    throw UsageError("twosq grid: --jobs " + std::to_string(jobs) + " is out of range (1 … " +
                     std::to_string(kMaxJobs) + ")");
  const int threads = vm["threads"].as<int>();
  if (threads < 0 || threads > 4 * max_threads())
    throw UsageError("twosq grid: --threads " + std::to_string(threads) + " is out of range (0 … " +
                     std::to_string(4 * max_threads()) + ")");
  const std::string backend = vm["backend"].as<std::string>();
  if (backend != "local" && backend != "slurm")
    throw UsageError("twosq grid: unknown --backend '" + backend + "' (accepted: local, slurm)");
  if (vm.count("cache") && vm.count("no-cache"))
    throw UsageError("twosq grid: --cache and --no-cache exclude each other");
  fs::path cache;
  if (!vm.count("no-cache")) {
    cache = vm.count("cache") ? fs::path(vm["cache"].as<std::string>()) : core::default_node_cache();
    if (vm.count("cache") && cache.empty()) throw UsageError("twosq grid: --cache is empty (it names a directory)");
  }
  const fs::path out = vm.count("out") ? fs::path(vm["out"].as<std::string>()) : fs::path("runs") / grid_file.stem();
  if (out.empty()) throw UsageError("twosq grid: --out is empty (it names the grid's directory)");

  const auto started = Clock::now();
  core::Registry registry = load_registry();

  if (vm.count("run") || vm.count("task-file")) return run_worker(vm, grid_file, out, threads, cache, registry);

  // The coordinator: validate everything, then run what is missing.
  const core::GridPlan plan = core::plan_grid(grid_file, registry, &std::cerr);
  core::claim_grid_directory(plan, grid_file, out, vm.count("overwrite") > 0);
  core::GridExecution grid{
      .plan = plan, .out = out, .worker = core::grid_worker_command(core::current_executable(), grid_file, out, cache)};
  const std::vector<std::size_t> pending = grid.pending(vm.count("retry-failed") > 0);
  std::cerr << "twosq grid: " << plan.runs.size() << " runs ("
            << plan.runs.size() / std::max<std::size_t>(1, plan.grid.dataset ? plan.grid.dataset->cases.size() : 1)
            << " cells), all validated; " << pending.size() << " to run, " << plan.runs.size() - pending.size()
            << " done before" << (cache.empty() ? "" : "; node cache " + cache.string()) << "\n";
  Progress progress(plan.runs.size(), plan.runs.size() - pending.size());
  grid.on_finished = [&](const core::GridRun& run, const core::RunOutcome& o, double s) {
    progress.finished(run, o, s);
  };
  grid.on_waiting = [&] { progress.draw(); };
  const std::vector<std::string> extra =
      vm.count("sbatch-arg") ? vm["sbatch-arg"].as<std::vector<std::string>>() : std::vector<std::string>{};
  if (vm.count("collect")) {
    const auto job = core::read_slurm_job(out);
    if (!job) throw UsageError("twosq grid: --collect: " + out.string() + " holds no submitted Slurm job");
    core::wait_for_slurm_job(*job, grid);
  } else if (!pending.empty() && backend == "slurm") {
    const core::SlurmJob job = core::submit_slurm_job(grid, pending, jobs, grid_file.stem().string(), extra);
    std::cerr << "twosq grid: submitted Slurm job array " << job.id << " (" << job.tasks.size() << " tasks)\n";
    if (vm.count("no-wait")) {
      std::cerr << "twosq grid: collect its results with: twosq grid " << grid_file.string() << " --out "
                << out.string() << " --collect\n";
      return 0;
    }
    core::wait_for_slurm_job(job, grid);
  } else if (!pending.empty()) {
    core::run_grid_locally(grid, pending, jobs);
  }
  progress.end();
  grid.refresh();
  const std::size_t ok = grid.succeeded();
  if (const std::string why = core::write_plot(plan.grid, plan.runs, grid.outcomes, out); !why.empty())
    std::cerr << "twosq grid: no plot: " << why << "\n";
  std::cout << "twosq grid: " << ok << " of " << plan.runs.size() << " runs succeeded (" << std::fixed
            << std::setprecision(1) << std::chrono::duration<double>(Clock::now() - started).count()
            << " s); results in " << fs::absolute(out).string() << "/results.md\n";
  return ok == plan.runs.size() ? 0 : 1;
}

}  // namespace twosq::cli
