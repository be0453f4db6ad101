// A grid's plan, its directory and the worker that runs one cell × case (grid_execution.hpp).
#include "twosq/core/grid_execution.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <ostream>
#include <set>
#include <sstream>

#include "twosq/core/config.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/io.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

GridRefused::~GridRefused() = default;

namespace {

using Clock = std::chrono::steady_clock;

const char* const kGridMarker = "grid.json";

std::string describe_cell(const Grid& grid, const GridRun& run) {
  const auto columns = grid.columns();
  std::string out;
  for (std::size_t i = 0; i < columns.size(); ++i)
    out.append(i ? ", " : "").append(columns[i]).append("=").append(run.values[i]);
  return out;
}

std::string hash_of(const Graph& graph) { return run_config_hash(to_yaml(resolved_config(graph))); }

/// A grid.json text field ("" when the marker lacks it or is not an object).
std::string marker_text(const nlohmann::json& marker, const char* key) {
  return marker.is_object() && marker.value(key, nlohmann::json()).is_string() ? marker[key].get<std::string>() : "";
}

/// --overwrite: the old grid's run directories the new one does not have go (only real directories inside).
void remove_old_runs(const GridPlan& plan, const nlohmann::json& previous, const fs::path& out) {
  if (!previous.is_object() || !previous.value("dirs", nlohmann::json()).is_array()) return;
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

}  // namespace

const GridRun* GridPlan::find(const std::string& id) const {
  for (const auto& r : runs)
    if (r.id == id) return &r;
  return nullptr;
}

Graph build_grid_run(const GridPlan& plan, const GridRun& run, const Registry& registry, int threads) {
  ConfigNode config = run.config;
  if (threads > 0) {
    ConfigNode value;
    value.kind = ConfigNode::Kind::scalar;
    value.scalar = std::to_string(threads);
    value.mark = Mark{"<twosq grid --threads>"};
    const ConfigNode* run_settings = config.find("run");
    const ConfigNode* t = run_settings ? run_settings->find("threads") : nullptr;
    if (!t || (t->is_scalar() && t->scalar == "0")) set_value(config, "run.threads", value);
  }
  try {
    return build_graph(config, registry);
  } catch (const ConfigError& e) {
    std::string where = "cell " + run.cell + " (" + describe_cell(plan.grid, run) + ")";
    if (!run.case_id.empty()) where.append(", case '" + run.case_id + "'");
    throw ConfigError(e.mark(), e.path(), where + ": " + e.message());
  }
}

GridPlan plan_grid(const fs::path& grid_file, const Registry& registry, std::ostream* progress) {
  GridPlan plan{load_grid(grid_file), {}, {}};
  plan.runs = grid_runs(plan.grid);
  const auto start = Clock::now();
  auto said = start;
  for (const auto& run : plan.runs) {
    plan.hashes.push_back(hash_of(build_grid_run(plan, run, registry, 0)));
    if (const auto now = Clock::now(); progress && now - said >= std::chrono::seconds(5)) {
      said = now;
      *progress << "twosq grid: validating: " << plan.hashes.size() << " of " << plan.runs.size() << " runs built, "
                << std::chrono::duration_cast<std::chrono::seconds>(now - start).count() << " s\n";
    }
  }
  return plan;
}

namespace {

/// The grid's runs with only `run`'s graph built and hashed.
GridTask plan_one(GridPlan plan, const GridRun& run, const Registry& registry) {
  const std::size_t index = plan.index(run);
  plan.hashes.assign(plan.runs.size(), "");
  plan.hashes[index] = hash_of(build_grid_run(plan, run, registry, 0));
  return GridTask{std::move(plan), index};
}

}  // namespace

GridTask plan_grid_run(const fs::path& grid_file, const std::string& id, const Registry& registry) {
  GridPlan plan{load_grid(grid_file), {}, {}};
  plan.runs = grid_runs(plan.grid);
  const GridRun* run = plan.find(id);
  if (!run) throw GridRefused("twosq grid: the grid has no run '" + id + "'");
  return plan_one(std::move(plan), *run, registry);
}

GridTask plan_grid_task(const fs::path& grid_file, const fs::path& task_file, long task, const Registry& registry) {
  std::istringstream in(read_whole_file(task_file, "task file", std::size_t(1) << 26));
  std::string id;
  for (long n = task; n >= 0 && std::getline(in, id); --n)
    if (n > 0) id.clear();
  if (id.empty() || task < 0)
    throw GridRefused("twosq grid: task " + std::to_string(task) + " is not in " + task_file.string());
  GridPlan plan{load_grid(grid_file), {}, {}};
  plan.runs = grid_runs(plan.grid);
  const GridRun* run = plan.find(id);
  if (!run)  // the line is not echoed: the file may be anything
    throw GridRefused("twosq grid: line " + std::to_string(task + 1) + " of " + task_file.string() +
                      " names no run of this grid (a task file lists run ids, one per line, as twosq grid writes "
                      "it)");
  return plan_one(std::move(plan), *run, registry);
}

int run_grid_run(const GridPlan& plan, const GridRun& run, const fs::path& out, int threads, const fs::path& cache,
                 const Registry& registry, std::ostream* progress) {
  const std::string& hash = plan.hashes[plan.index(run)];
  const fs::path dir = out / run.dir;
  std::error_code ec;
  fs::remove(dir / "status.json", ec);
  try {
    Graph graph = build_grid_run(plan, run, registry, threads);
    const std::string resolved = to_yaml(resolved_config(graph));
    auto existing = ExistingRun::refuse;
    if (is_regular(dir / "config.yaml"))
      existing = read_whole_file(dir / "config.yaml", "config", std::size_t(1) << 26) == resolved
                     ? ExistingRun::resume
                     : ExistingRun::overwrite;
    RunOptions options;
    options.out = dir;
    options.overrides = run.overrides;
    for (const auto& d : run.dropped) options.overrides.push_back("~nodes." + d);
    options.progress = progress;
    options.existing = existing;
    options.cache = cache;
    run_graph(graph, options);
  } catch (const std::exception& e) {
    if (progress) *progress << "twosq grid: " << run.id << " failed: " << e.what() << "\n";
    write_outcome(dir, hash, "failed", e.what());
    return 1;
  }
  write_outcome(dir, hash, "ok", "");
  return 0;
}

void claim_grid_directory(const GridPlan& plan, const fs::path& grid_file, const fs::path& out, bool overwrite) {
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    throw GridRefused("twosq grid: --out " + out.string() + " is " + file_kind(out) + ", not a directory");
  if (fs::is_directory(out, ec) && !fs::is_empty(out, ec) && !is_regular(out / kGridMarker))
    throw GridRefused("twosq grid: --out " + out.string() +
                      " is not empty and holds no grid (no grid.json); nothing in it is touched: choose a new or "
                      "empty directory");
  fs::create_directories(out);
  // One coordinator per grid directory: a second would run the same cells into the same run directories.
  const int lock_fd = ::open((out / ".grid.lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd < 0 || ::flock(lock_fd, LOCK_EX | LOCK_NB) != 0)
    throw GridRefused("twosq grid: another twosq grid is running in " + out.string() + " (it holds " +
                      (out / ".grid.lock").string() + "); wait for it to finish");
  // The grid a directory holds is its runs with their resolved configs: only that grid resumes there.
  std::string runs_text;
  nlohmann::json dirs = nlohmann::json::array();
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    runs_text += plan.runs[i].dir.generic_string() + "\t" + plan.hashes[i] + "\n";
    dirs.push_back(plan.runs[i].dir.generic_string());
  }
  const std::string fingerprint = run_config_hash(runs_text);
  const std::string grid_path = fs::absolute(grid_file).lexically_normal().string();
  if (is_regular(out / kGridMarker)) {
    nlohmann::json previous;
    try {
      previous = nlohmann::json::parse(read_whole_file(out / kGridMarker, "grid marker", std::size_t(1) << 26));
    } catch (const nlohmann::json::exception&) {
      previous = nlohmann::json::object();
    }
    const std::string named = marker_text(previous, "grid");
    const std::string old_grid = named.empty() ? std::string("a grid of unknown name") : named;
    const std::string old_fingerprint = marker_text(previous, "fingerprint");
    // A marker of an older twosq has no fingerprint: the same grid file is taken for the same grid.
    const bool same = old_fingerprint.empty() ? old_grid == grid_path : old_fingerprint == fingerprint;
    if (!same && !overwrite)
      throw GridRefused("twosq grid: --out " + out.string() + " holds the results of another grid (" + old_grid +
                        (old_fingerprint.empty() || old_grid != grid_path ? "" : ", with other runs or values") +
                        "); pass --overwrite to replace them, or choose another --out");
    if (!same) remove_old_runs(plan, previous, out);
  }
  write_file_atomically(
      out / kGridMarker,
      nlohmann::json({{"grid", grid_path}, {"runs", plan.runs.size()}, {"fingerprint", fingerprint}, {"dirs", dirs}})
              .dump(2) +
          "\n");
}

fs::path current_executable() {
  std::string path = fs::read_symlink("/proc/self/exe").string();
  const std::string deleted = " (deleted)";
  if (path.size() > deleted.size() && path.compare(path.size() - deleted.size(), deleted.size(), deleted) == 0)
    path.resize(path.size() - deleted.size());
  return path;
}

std::vector<std::string> grid_worker_command(const fs::path& executable, const fs::path& grid_file, const fs::path& out,
                                             const fs::path& cache) {
  std::vector<std::string> args = {fs::absolute(executable).string(), "grid", fs::absolute(grid_file).string(), "--out",
                                   fs::absolute(out).string()};
  if (cache.empty())
    args.push_back("--no-cache");
  else
    args.insert(args.end(), {"--cache", fs::absolute(cache).string()});
  return args;
}

}  // namespace twosq::core
