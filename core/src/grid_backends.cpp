// The grid backends (grid_execution.hpp): local worker processes and a Slurm job array.
#include <fcntl.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "twosq/core/grid_execution.hpp"
#include "twosq/io.hpp"
#include "twosq/resources.hpp"

extern char** environ;

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

using Clock = std::chrono::steady_clock;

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

fs::path log_of(const fs::path& out, const GridRun& run) {
  std::string name = run.id;
  std::replace(name.begin(), name.end(), '/', '_');
  return out / "logs" / (name + ".txt");
}

/// Starts one worker (its output in `log`); a killed grid takes its runs with it.
pid_t start_worker(std::vector<std::string> args, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid < 0) throw RunError(std::string("twosq grid: fork failed: ") + std::strerror(errno));
  if (pid > 0) return pid;
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);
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

/// What a worker that left no status became: killed by a signal, or failed with its exit code and last words.
RunOutcome judge_exit(int status, const fs::path& log) {
  RunOutcome o;
  if (WIFSIGNALED(status)) {
    o.status = "killed";
    o.error =
        std::string("killed by signal ") + std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
  } else {
    o.status = "failed";
    o.error = "exit code " + std::to_string(WEXITSTATUS(status)) + ": " + last_lines(log, 2);
  }
  return o;
}

fs::path slurm_dir(const fs::path& out) { return out / "slurm"; }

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

/// Writes the job's task file and the script each array task runs; returns the script.
fs::path write_task_script(const GridExecution& e, const std::vector<std::string>& tasks) {
  std::string text;
  for (const auto& id : tasks) text.append(id).append("\n");
  write_file_atomically(slurm_dir(e.out) / "tasks.txt", text);
  std::string script = "#!/bin/sh\n# One cell × case of the grid per array task (written by twosq grid).\nexec";
  std::vector<std::string> args = e.worker;
  args.insert(args.end(), {"--task-file", fs::absolute(slurm_dir(e.out) / "tasks.txt").string()});
  for (const auto& a : args) script.append(" ").append(shell_quote(a));
  script.append(" --task \"$SLURM_ARRAY_TASK_ID\" --threads \"${SLURM_CPUS_PER_TASK:-1}\"\n");
  const fs::path file = slurm_dir(e.out) / "task.sh";
  write_file_atomically(file, script);
  fs::permissions(file, fs::perms::owner_all | fs::perms::group_read | fs::perms::others_read);
  return fs::absolute(file);
}

/// Why a task left no result: Slurm's own record (while slurmctld keeps it), else its log's last words.
RunOutcome slurm_verdict(const SlurmJob& job, std::size_t task, const fs::path& out) {
  RunOutcome o;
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

}  // namespace

std::vector<std::size_t> GridExecution::pending(bool retry_failed) {
  std::vector<std::size_t> todo;
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    outcomes[i] = read_outcome(out, plan.runs[i], plan.hashes[i]);
    const bool done = outcomes[i].status == "ok" || (outcomes[i].status == "failed" && !retry_failed);
    if (!done) {
      outcomes[i] = RunOutcome{};
      todo.push_back(i);
    }
  }
  refresh();
  return todo;
}

void GridExecution::record(std::size_t i, RunOutcome outcome, double seconds) {
  outcomes[i] = std::move(outcome);
  refresh();
  if (on_finished) on_finished(plan.runs[i], outcomes[i], seconds);
}

void GridExecution::refresh() const { write_results(plan.grid, plan.runs, outcomes, out); }

std::size_t GridExecution::succeeded() const {
  return std::size_t(std::count_if(outcomes.begin(), outcomes.end(), [](const auto& o) { return o.status == "ok"; }));
}

void run_grid_locally(GridExecution& e, const std::vector<std::size_t>& pending, int jobs) {
  const int threads = std::max(1, max_threads() / std::max(1, jobs));
  std::map<pid_t, std::pair<std::size_t, Clock::time_point>> live;
  std::size_t next = 0;
  fs::create_directories(e.out / "logs");
  while (next < pending.size() || !live.empty()) {
    while (next < pending.size() && int(live.size()) < jobs) {
      const std::size_t i = pending[next++];
      std::vector<std::string> args = e.worker;
      args.insert(args.end(), {"--run", e.plan.runs[i].id, "--threads", std::to_string(threads)});
      live[start_worker(std::move(args), log_of(e.out, e.plan.runs[i]))] = {i, Clock::now()};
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
    RunOutcome o = read_outcome(e.out, e.plan.runs[i], e.plan.hashes[i]);
    if (o.status == "pending") o = judge_exit(status, log_of(e.out, e.plan.runs[i]));  // it left no status
    e.record(i, std::move(o), std::chrono::duration<double>(Clock::now() - t0).count());
  }
}

std::optional<SlurmJob> read_slurm_job(const fs::path& out) {
  const fs::path file = slurm_dir(out) / "job.json";
  if (!is_regular(file)) return std::nullopt;
  try {
    const auto j = nlohmann::json::parse(read_whole_file(file, "Slurm job record", 1 << 24));
    return SlurmJob{j.at("job_id").get<std::string>(), j.at("tasks").get<std::vector<std::string>>()};
  } catch (const std::exception& e) {
    throw ConfigError(Mark{file.string()}, "", std::string("unreadable Slurm job record: ") + e.what());
  }
}

SlurmJob submit_slurm_job(const GridExecution& e, const std::vector<std::size_t>& pending, int jobs,
                          const std::string& name, const std::vector<std::string>& sbatch_args) {
  const std::string sbatch = find_program("sbatch");
  if (sbatch.empty())
    throw GridRefused(
        "twosq grid: --backend slurm needs Slurm's sbatch, and there is none on PATH; nothing was submitted "
        "(install Slurm's client commands, or run with --backend local)");
  if (const auto previous = read_slurm_job(e.out); previous && job_queued(previous->id))
    throw GridRefused("twosq grid: Slurm job " + previous->id +
                      " of this grid is still queued or running; wait for it "
                      "with --collect, or scancel it, before submitting again");
  fs::create_directories(slurm_dir(e.out));
  SlurmJob job;
  for (std::size_t i : pending) job.tasks.push_back(e.plan.runs[i].id);
  const fs::path script = write_task_script(e, job.tasks);
  std::vector<std::string> command = {sbatch,
                                      "--parsable",
                                      "--array=0-" + std::to_string(pending.size() - 1) + "%" + std::to_string(jobs),
                                      "--job-name=twosq-" + name,
                                      "--output=" + fs::absolute(slurm_dir(e.out)).string() + "/task-%a.log",
                                      "--chdir=" + fs::absolute(e.out).string()};
  command.insert(command.end(), sbatch_args.begin(), sbatch_args.end());
  command.push_back(script.string());
  const auto [rc, text] = capture(command);
  if (rc != 0) throw RunError("twosq grid: sbatch failed (exit code " + std::to_string(rc) + "): " + trim(text));
  job.id = trim(text);
  if (const auto semicolon = job.id.find(';'); semicolon != std::string::npos) job.id.resize(semicolon);
  if (job.id.empty() || job.id.find_first_not_of("0123456789") != std::string::npos)
    throw RunError("twosq grid: sbatch did not print a job id: '" + trim(text) + "'");
  write_file_atomically(slurm_dir(e.out) / "job.json",
                        nlohmann::json({{"job_id", job.id}, {"tasks", job.tasks}}).dump(2) + "\n");
  return job;
}

void wait_for_slurm_job(const SlurmJob& job, GridExecution& e) {
  std::vector<bool> seen(e.plan.runs.size(), false);
  for (std::size_t i = 0; i < e.plan.runs.size(); ++i) seen[i] = e.outcomes[i].status != "pending";
  for (;;) {
    const bool queued = job_queued(job.id);
    for (std::size_t i = 0; i < e.plan.runs.size(); ++i) {
      if (seen[i]) continue;
      RunOutcome o = read_outcome(e.out, e.plan.runs[i], e.plan.hashes[i]);
      if (o.status == "pending") continue;
      seen[i] = true;
      e.record(i, std::move(o), 0);
    }
    if (!queued) break;
    if (e.on_waiting) e.on_waiting();
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  for (std::size_t t = 0; t < job.tasks.size(); ++t) {
    const GridRun* run = e.plan.find(job.tasks[t]);
    if (!run || e.outcomes[e.plan.index(*run)].status != "pending") continue;
    e.record(e.plan.index(*run), slurm_verdict(job, t, e.out), 0);
  }
}

}  // namespace twosq::core
