// twosq grid: validates every cell × case of a grid, runs the missing ones (local processes or a Slurm job
// array, each through `twosq grid --run ID`), and keeps results.csv / results.md current; plot.png at the end.
#include <fcntl.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/program_options.hpp>
#include <chrono>
#include <csignal>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "commands.hpp"
#include "twosq/core/config.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/core/grid.hpp"
#include "twosq/core/node_cache.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/io.hpp"
#include "twosq/resources.hpp"

extern char** environ;

namespace po = boost::program_options;
namespace fs = std::filesystem;

namespace twosq::cli {

namespace {

using Clock = std::chrono::steady_clock;

constexpr int kMaxJobs = 256;
const char* const kGridMarker = "grid.json";

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out.append(c == '\'' ? "'\\''" : std::string(1, c));
  return out.append("'");
}

/// Runs a program and returns its exit status and stdout (stderr joins stdout).
std::pair<int, std::string> capture(const std::vector<std::string>& args) {
  int pipe_fds[2];
  if (::pipe(pipe_fds) != 0) return {-1, "pipe failed"};
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], 1);
  posix_spawn_file_actions_adddup2(&actions, pipe_fds[1], 2);
  posix_spawn_file_actions_addclose(&actions, pipe_fds[0]);
  std::vector<std::string> copy = args;
  std::vector<char*> argv;
  for (auto& a : copy) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(pipe_fds[1]);
  std::string output;
  if (spawned == 0) {
    char buffer[4096];
    for (ssize_t n; (n = ::read(pipe_fds[0], buffer, sizeof buffer)) != 0;)
      if (n > 0)
        output.append(buffer, std::size_t(n));
      else if (errno != EINTR)
        break;
  }
  ::close(pipe_fds[0]);
  if (spawned != 0) return {-1, std::string("cannot start ") + args[0] + ": " + std::strerror(spawned)};
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), output};
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ' || s.back() == '\r')) s.pop_back();
  return s;
}

std::string last_lines(const fs::path& file, int lines) {
  if (!is_regular(file)) return "";  // a log replaced by a FIFO or a device is not read
  std::ifstream in(file);
  std::vector<std::string> all;
  for (std::string line; std::getline(in, line);) all.push_back(line);
  std::string out;
  for (std::size_t i = all.size() > std::size_t(lines) ? all.size() - lines : 0; i < all.size(); ++i)
    out.append(out.empty() ? "" : " / ").append(all[i]);
  return out;
}

/// The grid, its runs, each run's resolved-config hash, validated: every graph is built before anything runs.
struct Plan {
  core::Grid grid;
  std::vector<core::GridRun> runs;
  std::vector<std::string> hashes;
  const core::GridRun* find(const std::string& id) const {
    for (const auto& r : runs)
      if (r.id == id) return &r;
    return nullptr;
  }
};

std::string describe_cell(const core::Grid& grid, const core::GridRun& run) {
  const auto columns = grid.columns();
  std::string out;
  for (std::size_t i = 0; i < columns.size(); ++i)
    out.append(i ? ", " : "").append(columns[i]).append("=").append(run.values[i]);
  return out;
}

/// Builds one run's graph; errors name the cell (and its swept values) and the case.
core::Graph build_run(const Plan& plan, const core::GridRun& run, const core::Registry& registry, int threads) {
  ConfigNode config = run.config;
  if (threads > 0) {
    ConfigNode value;
    value.kind = ConfigNode::Kind::scalar;
    value.scalar = std::to_string(threads);
    value.mark = Mark{"<twosq grid --threads>"};
    const ConfigNode* run_settings = config.find("run");
    const ConfigNode* t = run_settings ? run_settings->find("threads") : nullptr;
    if (!t || (t->is_scalar() && t->scalar == "0")) core::set_value(config, "run.threads", value);
  }
  try {
    return core::build_graph(config, registry);
  } catch (const ConfigError& e) {
    std::string where = "cell " + run.cell + " (" + describe_cell(plan.grid, run) + ")";
    if (!run.case_id.empty()) where.append(", case '" + run.case_id + "'");
    throw ConfigError(e.mark(), e.path(), where + ": " + e.message());
  }
}

/// Validates every run; a grid whose validation takes longer than 5 s says how far it is every 5 s on stderr.
Plan make_plan(const fs::path& grid_file, const core::Registry& registry) {
  Plan plan{core::load_grid(grid_file), {}, {}};
  plan.runs = core::grid_runs(plan.grid);
  const auto start = Clock::now();
  auto said = start;
  for (const auto& run : plan.runs) {
    core::Graph graph = build_run(plan, run, registry, 0);
    plan.hashes.push_back(core::run_config_hash(core::to_yaml(core::resolved_config(graph))));
    if (const auto now = Clock::now(); now - said >= std::chrono::seconds(5)) {
      said = now;
      std::cerr << "twosq grid: validating: " << plan.hashes.size() << " of " << plan.runs.size() << " runs built, "
                << std::chrono::duration_cast<std::chrono::seconds>(now - start).count() << " s\n";
    }
  }
  return plan;
}

/// The worker: one cell × case, in its run directory (resumed when it holds the same config, replaced when it
/// holds another). Records ok / failed in status.json. Returns the exit code.
int run_one(const Plan& plan, const core::GridRun& run, const fs::path& out, int threads, const fs::path& cache,
            const core::Registry& registry) {
  const std::size_t index = std::size_t(&run - plan.runs.data());
  const fs::path dir = out / run.dir;
  std::error_code ec;
  fs::remove(dir / "status.json", ec);
  try {
    core::Graph graph = build_run(plan, run, registry, threads);
    const std::string resolved = core::to_yaml(core::resolved_config(graph));
    auto existing = core::ExistingRun::refuse;
    if (is_regular(dir / "config.yaml"))
      existing = read_whole_file(dir / "config.yaml", "config", std::size_t(1) << 26) == resolved
                     ? core::ExistingRun::resume
                     : core::ExistingRun::overwrite;
    std::vector<std::string> overrides = run.overrides;
    for (const auto& d : run.dropped) overrides.push_back("~nodes." + d);
    core::RunOptions options;
    options.out = dir;
    options.overrides = overrides;
    options.progress = &std::cout;
    options.existing = existing;
    options.cache = cache;
    core::run_graph(graph, options);
  } catch (const std::exception& e) {
    std::cerr << "twosq grid: " << run.id << " failed: " << e.what() << "\n";
    core::write_outcome(dir, plan.hashes[index], "failed", e.what());
    return 1;
  }
  core::write_outcome(dir, plan.hashes[index], "ok", "");
  return 0;
}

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

struct Coordinator {
  const Plan& plan;
  fs::path out;
  std::vector<core::RunOutcome> outcomes;
  void refresh() { core::write_results(plan.grid, plan.runs, outcomes, out); }
};

/// This executable, for the workers. A twosq rebuilt while a grid runs is unlinked and written anew: the link then
/// reads "<path> (deleted)", and the workers run the new file at <path>.
std::string self_exe() {
  std::string path = fs::read_symlink("/proc/self/exe").string();
  const std::string deleted = " (deleted)";
  if (path.size() > deleted.size() && path.compare(path.size() - deleted.size(), deleted.size(), deleted) == 0)
    path.resize(path.size() - deleted.size());
  return path;
}

std::vector<std::string> worker_args(const fs::path& grid_file, const fs::path& out, const fs::path& cache) {
  std::vector<std::string> args = {self_exe(), "grid", fs::absolute(grid_file).string(), "--out",
                                   fs::absolute(out).string()};
  if (cache.empty())
    args.push_back("--no-cache");
  else
    args.insert(args.end(), {"--cache", fs::absolute(cache).string()});
  return args;
}

/// Runs the pending runs as local processes, `jobs` at a time.
void run_local(Coordinator& c, const std::vector<std::size_t>& pending, int jobs, const fs::path& grid_file,
               const fs::path& cache, Progress& progress) {
  const int threads = std::max(1, max_threads() / std::max(1, jobs));
  std::map<pid_t, std::pair<std::size_t, Clock::time_point>> live;
  std::size_t next = 0;
  fs::create_directories(c.out / "logs");
  while (next < pending.size() || !live.empty()) {
    while (next < pending.size() && int(live.size()) < jobs) {
      const std::size_t i = pending[next++];
      const core::GridRun& run = c.plan.runs[i];
      std::vector<std::string> args = worker_args(grid_file, c.out, cache);
      args.insert(args.end(), {"--run", run.id, "--threads", std::to_string(threads)});
      std::string log_name = run.id;
      std::replace(log_name.begin(), log_name.end(), '/', '_');
      const fs::path log = c.out / "logs" / (log_name + ".txt");
      const pid_t pid = ::fork();
      if (pid < 0) throw RunError(std::string("twosq grid: fork failed: ") + std::strerror(errno));
      if (pid == 0) {
        ::prctl(PR_SET_PDEATHSIG, SIGTERM);  // a killed grid takes its runs with it
        const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
          ::dup2(fd, 1);
          ::dup2(fd, 2);
          ::close(fd);
        }
        std::vector<char*> argv;
        for (auto& a : args) argv.push_back(a.data());
        argv.push_back(nullptr);
        ::execv(argv[0], argv.data());
        const std::string why = std::string("twosq grid: cannot run ") + argv[0] + ": " + std::strerror(errno) + "\n";
        [[maybe_unused]] const auto written = ::write(2, why.data(), why.size());
        ::_exit(127);
      }
      live[pid] = {i, Clock::now()};
    }
    int status = 0;
    const pid_t pid = ::waitpid(-1, &status, 0);
    if (pid < 0) {
      if (errno == EINTR) continue;
      break;
    }
    const auto it = live.find(pid);
    if (it == live.end()) continue;
    const auto [i, t0] = it->second;
    live.erase(it);
    const core::GridRun& run = c.plan.runs[i];
    core::RunOutcome o = core::read_outcome(c.out, run, c.plan.hashes[i]);
    if (o.status == "pending") {  // it left no status: killed, or it could not record one
      std::string log_name = run.id;
      std::replace(log_name.begin(), log_name.end(), '/', '_');
      if (WIFSIGNALED(status)) {
        o.status = "killed";
        o.error = std::string("killed by signal ") + std::to_string(WTERMSIG(status)) + " (" +
                  strsignal(WTERMSIG(status)) + ")";
      } else {
        o.status = "failed";
        o.error = "exit code " + std::to_string(WEXITSTATUS(status)) + ": " +
                  last_lines(c.out / "logs" / (log_name + ".txt"), 2);
      }
    }
    c.outcomes[i] = o;
    c.refresh();
    progress.finished(run, o, std::chrono::duration<double>(Clock::now() - t0).count());
  }
}

// ---- Slurm -------------------------------------------------------------------------------------------------

struct SlurmJob {
  std::string id;
  std::vector<std::string> tasks;  ///< run ids, by array index
};

fs::path slurm_dir(const fs::path& out) { return out / "slurm"; }

std::optional<SlurmJob> read_job(const fs::path& out) {
  const fs::path file = slurm_dir(out) / "job.json";
  if (!is_regular(file)) return std::nullopt;
  try {
    const auto j = nlohmann::json::parse(read_whole_file(file, "Slurm job record", 1 << 24));
    return SlurmJob{j.at("job_id").get<std::string>(), j.at("tasks").get<std::vector<std::string>>()};
  } catch (const std::exception& e) {
    throw ConfigError(Mark{file.string()}, "", std::string("unreadable Slurm job record: ") + e.what());
  }
}

/// Whether any task of the job is still queued or running (squeue forgets finished jobs: "Invalid job id").
bool job_queued(const std::string& job) {
  for (int attempt = 0;; ++attempt) {
    const auto [rc, text] = capture({"squeue", "-h", "-j", job, "-o", "%i"});
    if (rc == 0) return !trim(text).empty();
    if (text.find("Invalid job id") != std::string::npos) return false;
    if (attempt == 10)
      throw RunError("twosq grid: squeue failed (exit code " + std::to_string(rc) + "): " + trim(text));
    std::this_thread::sleep_for(std::chrono::seconds(1));  // slurmctld busy or restarting
  }
}

SlurmJob submit(const Plan& plan, const std::vector<std::size_t>& pending, const fs::path& out,
                const fs::path& grid_file, const fs::path& cache, int jobs, const std::vector<std::string>& extra) {
  const std::string sbatch = core::find_program("sbatch");
  if (sbatch.empty())
    throw UsageError(
        "twosq grid: --backend slurm needs Slurm's sbatch, and there is none on PATH; nothing was submitted "
        "(install Slurm's client commands, or run with --backend local)");
  if (const auto previous = read_job(out); previous && job_queued(previous->id))
    throw UsageError("twosq grid: Slurm job " + previous->id +
                     " of this grid is still queued or running; wait for it "
                     "with --collect, or scancel it, before submitting again");
  fs::create_directories(slurm_dir(out));
  SlurmJob job;
  std::string tasks;
  for (std::size_t i : pending) {
    job.tasks.push_back(plan.runs[i].id);
    tasks.append(plan.runs[i].id).append("\n");
  }
  write_file_atomically(slurm_dir(out) / "tasks.txt", tasks);
  std::string script = "#!/bin/sh\n# One cell × case of the grid per array task (written by twosq grid).\nexec";
  std::vector<std::string> args = worker_args(grid_file, out, cache);
  args.insert(args.end(), {"--task-file", fs::absolute(slurm_dir(out) / "tasks.txt").string()});
  for (const auto& a : args) script.append(" ").append(shell_quote(a));
  script.append(" --task \"$SLURM_ARRAY_TASK_ID\" --threads \"${SLURM_CPUS_PER_TASK:-1}\"\n");
  write_file_atomically(slurm_dir(out) / "task.sh", script);
  fs::permissions(slurm_dir(out) / "task.sh", fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
  std::vector<std::string> command = {sbatch,
                                      "--parsable",
                                      "--array=0-" + std::to_string(pending.size() - 1) + "%" + std::to_string(jobs),
                                      "--job-name=twosq-" + grid_file.stem().string(),
                                      "--output=" + fs::absolute(slurm_dir(out)).string() + "/task-%a.log",
                                      "--chdir=" + fs::absolute(out).string()};
  command.insert(command.end(), extra.begin(), extra.end());
  command.push_back(fs::absolute(slurm_dir(out) / "task.sh").string());
  const auto [rc, text] = capture(command);
  if (rc != 0) throw RunError("twosq grid: sbatch failed (exit code " + std::to_string(rc) + "): " + trim(text));
  job.id = trim(text);
  if (const auto semicolon = job.id.find(';'); semicolon != std::string::npos) job.id.resize(semicolon);
  if (job.id.empty() || job.id.find_first_not_of("0123456789") != std::string::npos)
    throw RunError("twosq grid: sbatch did not print a job id: '" + trim(text) + "'");
  nlohmann::json j = {{"job_id", job.id}, {"tasks", job.tasks}};
  write_file_atomically(slurm_dir(out) / "job.json", j.dump(2) + "\n");
  return job;
}

/// Why a task left no result: Slurm's own record (while slurmctld keeps it), else its log's last words.
core::RunOutcome slurm_verdict(const SlurmJob& job, std::size_t task, const fs::path& out) {
  core::RunOutcome o;
  const auto [rc, text] = capture({"scontrol", "-o", "show", "job", job.id + "_" + std::to_string(task)});
  std::string state;
  if (rc == 0)
    if (const auto at = text.find("JobState="); at != std::string::npos)
      state = text.substr(at + 9, text.find(' ', at) - at - 9);
  const fs::path log_file = slurm_dir(out) / ("task-" + std::to_string(task) + ".log");
  const std::string log = last_lines(log_file, 3);
  if (state.empty() && !fs::exists(log_file)) {  // a pending task scancel removed: it never started
    o.status = "killed";
    o.error = "killed by Slurm (CANCELLED before it started: it left no log and Slurm no record)";
    return o;
  }
  for (const char* killed : {"CANCELLED", "TIMEOUT", "OUT_OF_MEMORY", "NODE_FAIL", "PREEMPTED", "DEADLINE"})
    if (state == killed || (state.empty() && log.find(std::string("*** ") + "JOB") != std::string::npos &&
                            log.find(killed) != std::string::npos)) {
      o.status = "killed";
      o.error = "killed by Slurm (" + std::string(killed) + ")";
      return o;
    }
  o.status = "failed";
  o.error = "no result from Slurm task " + job.id + "_" + std::to_string(task) +
            (state.empty() ? std::string() : " (state " + state + ")") + (log.empty() ? "" : ": " + log);
  return o;
}

void wait_for(const SlurmJob& job, Coordinator& c, Progress& progress) {
  std::vector<bool> seen(c.plan.runs.size(), false);
  for (std::size_t i = 0; i < c.plan.runs.size(); ++i) seen[i] = c.outcomes[i].status != "pending";
  for (;;) {
    const bool queued = job_queued(job.id);
    for (std::size_t i = 0; i < c.plan.runs.size(); ++i) {
      if (seen[i]) continue;
      core::RunOutcome o = core::read_outcome(c.out, c.plan.runs[i], c.plan.hashes[i]);
      if (o.status == "pending") continue;
      seen[i] = true;
      c.outcomes[i] = o;
      c.refresh();
      progress.finished(c.plan.runs[i], o, 0);
    }
    if (!queued) break;
    progress.draw();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  for (std::size_t t = 0; t < job.tasks.size(); ++t) {
    const core::GridRun* run = c.plan.find(job.tasks[t]);
    if (!run) continue;
    const std::size_t i = std::size_t(run - c.plan.runs.data());
    if (c.outcomes[i].status != "pending") continue;
    c.outcomes[i] = slurm_verdict(job, t, c.out);
    c.refresh();
    progress.finished(*run, c.outcomes[i], 0);
  }
}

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
  std::string id;
  if (vm.count("run")) {
    id = vm["run"].as<std::string>();
  } else {
    if (!vm.count("task")) throw UsageError("twosq grid: --task-file needs --task N");
    // The task file is read whole through the regular-file check (a FIFO or a device is refused, not read).
    std::istringstream in(read_whole_file(vm["task-file"].as<std::string>(), "task file", std::size_t(1) << 26));
    long n = vm["task"].as<long>();
    for (std::string line; n >= 0 && std::getline(in, line); --n) id = n == 0 ? line : "";
    if (id.empty())
      throw UsageError("twosq grid: task " + std::to_string(vm["task"].as<long>()) + " is not in " +
                       vm["task-file"].as<std::string>());
  }
  // The worker trusts the coordinator's validation of the other runs: it builds only its own graph.
  Plan plan{core::load_grid(grid_file), {}, {}};
  plan.runs = core::grid_runs(plan.grid);
  const core::GridRun* run = plan.find(id);
  if (!run && vm.count("task-file"))  // the line is not echoed: the file may be anything
    throw UsageError("twosq grid: line " + std::to_string(vm["task"].as<long>() + 1) + " of " +
                     vm["task-file"].as<std::string>() +
                     " names no run of this grid (a task file lists run ids, one per line, as twosq grid writes "
                     "it)");
  if (!run) throw UsageError("twosq grid: the grid has no run '" + id + "'");
  plan.hashes.assign(plan.runs.size(), "");
  core::Graph graph = build_run(plan, *run, registry, 0);
  plan.hashes[std::size_t(run - plan.runs.data())] = core::run_config_hash(core::to_yaml(core::resolved_config(graph)));
  return run_one(plan, *run, out, threads, cache, registry);
}

/// Makes `out` the directory of this grid: refuses a file, a directory holding anything but a grid, one another
/// coordinator holds (its lock stays taken until the process ends) and one of another grid unless `overwrite`
/// (then the old grid's run directories the new one lacks are removed); writes grid.json.
void claim_directory(const Plan& plan, const fs::path& grid_file, const fs::path& out, bool overwrite) {
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    throw UsageError("twosq grid: --out " + out.string() + " is " + file_kind(out) + ", not a directory");
  if (fs::is_directory(out, ec) && !fs::is_empty(out, ec) && !is_regular(out / kGridMarker))
    throw UsageError("twosq grid: --out " + out.string() +
                     " is not empty and holds no grid (no grid.json); nothing in it is touched: choose a new or "
                     "empty directory");
  fs::create_directories(out);
  // One coordinator per grid directory: a second would run the same cells into the same run directories.
  const int lock_fd = ::open((out / ".grid.lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd < 0 || ::flock(lock_fd, LOCK_EX | LOCK_NB) != 0)
    throw UsageError("twosq grid: another twosq grid is running in " + out.string() + " (it holds " +
                     (out / ".grid.lock").string() + "); wait for it to finish");
  // The grid a directory holds is its runs with their resolved configs: only that grid resumes there.
  std::string runs_text;
  nlohmann::json dirs = nlohmann::json::array();
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    runs_text += plan.runs[i].dir.generic_string() + "\t" + plan.hashes[i] + "\n";
    dirs.push_back(plan.runs[i].dir.generic_string());
  }
  const std::string fingerprint = core::run_config_hash(runs_text);
  const std::string grid_path = fs::absolute(grid_file).lexically_normal().string();
  if (is_regular(out / kGridMarker)) {
    nlohmann::json previous;
    try {
      previous = nlohmann::json::parse(read_whole_file(out / kGridMarker, "grid marker", std::size_t(1) << 26));
    } catch (const nlohmann::json::exception&) {
      previous = nlohmann::json::object();
    }
    const std::string old_grid = previous.is_object() && previous.value("grid", nlohmann::json()).is_string()
                                     ? previous["grid"].get<std::string>()
                                     : std::string("a grid of unknown name");
    const std::string old_fingerprint =
        previous.is_object() && previous.value("fingerprint", nlohmann::json()).is_string()
            ? previous["fingerprint"].get<std::string>()
            : "";
    // A marker of an older twosq has no fingerprint: the same grid file is taken for the same grid.
    const bool same = old_fingerprint.empty() ? old_grid == grid_path : old_fingerprint == fingerprint;
    if (!same && !overwrite)
      throw UsageError("twosq grid: --out " + out.string() + " holds the results of another grid (" + old_grid +
                       (old_fingerprint.empty() || old_grid != grid_path ? "" : ", with other runs or values") +
                       "); pass --overwrite to replace them, or choose another --out");
    if (!same && previous.is_object() && previous.value("dirs", nlohmann::json()).is_array()) {
      // --overwrite: the old grid's run directories the new one does not have go (only real directories inside).
      std::set<std::string> kept;
      for (const auto& r : plan.runs) kept.insert(r.dir.generic_string());
      for (const auto& d : previous["dirs"]) {
        if (!d.is_string() || kept.count(d.get<std::string>())) continue;
        const fs::path dir = (out / d.get<std::string>()).lexically_normal();
        std::error_code e;
        const auto rel = dir.lexically_relative(out);
        if (rel.empty() || *rel.begin() == ".." || !fs::is_directory(fs::symlink_status(dir, e))) continue;
        fs::remove_all(dir, e);
      }
    }
  }
  write_file_atomically(
      out / kGridMarker,
      nlohmann::json({{"grid", grid_path}, {"runs", plan.runs.size()}, {"fingerprint", fingerprint}, {"dirs", dirs}})
              .dump(2) +
          "\n");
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
  const Plan plan = make_plan(grid_file, registry);
  claim_directory(plan, grid_file, out, vm.count("overwrite") > 0);
  Coordinator c{plan, out, std::vector<core::RunOutcome>(plan.runs.size())};
  std::vector<std::size_t> pending;
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    c.outcomes[i] = core::read_outcome(out, plan.runs[i], plan.hashes[i]);
    const bool done = c.outcomes[i].status == "ok" || (c.outcomes[i].status == "failed" && !vm.count("retry-failed"));
    if (!done) {
      c.outcomes[i] = core::RunOutcome{};
      pending.push_back(i);
    }
  }
  c.refresh();
  std::cerr << "twosq grid: " << plan.runs.size() << " runs ("
            << plan.runs.size() / std::max<std::size_t>(1, plan.grid.dataset ? plan.grid.dataset->cases.size() : 1)
            << " cells), all validated; " << pending.size() << " to run, " << plan.runs.size() - pending.size()
            << " done before" << (cache.empty() ? "" : "; node cache " + cache.string()) << "\n";
  Progress progress(plan.runs.size(), plan.runs.size() - pending.size());
  const std::vector<std::string> extra =
      vm.count("sbatch-arg") ? vm["sbatch-arg"].as<std::vector<std::string>>() : std::vector<std::string>{};
  if (vm.count("collect")) {
    const auto job = read_job(out);
    if (!job) throw UsageError("twosq grid: --collect: " + out.string() + " holds no submitted Slurm job");
    wait_for(*job, c, progress);
  } else if (!pending.empty() && backend == "slurm") {
    const SlurmJob job = submit(plan, pending, out, grid_file, cache, jobs, extra);
    std::cerr << "twosq grid: submitted Slurm job array " << job.id << " (" << job.tasks.size() << " tasks)\n";
    if (vm.count("no-wait")) {
      std::cerr << "twosq grid: collect its results with: twosq grid " << grid_file.string() << " --out "
                << out.string() << " --collect\n";
      return 0;
    }
    wait_for(job, c, progress);
  } else if (!pending.empty()) {
    run_local(c, pending, jobs, grid_file, cache, progress);
  }
  progress.end();
  c.refresh();
  std::size_t ok = 0;
  for (const auto& o : c.outcomes) ok += o.status == "ok";
  if (const std::string why = core::write_plot(plan.grid, plan.runs, c.outcomes, out); !why.empty())
    std::cerr << "twosq grid: no plot: " << why << "\n";
  std::cout << "twosq grid: " << ok << " of " << plan.runs.size() << " runs succeeded (" << std::fixed
            << std::setprecision(1) << std::chrono::duration<double>(Clock::now() - started).count()
            << " s); results in " << fs::absolute(out).string() << "/results.md\n";
  return ok == plan.runs.size() ? 0 : 1;
}

}  // namespace twosq::cli
