#include "twosq/core/runner.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <iomanip>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <set>
#include <sstream>
#include <thread>
#include <variant>

#include "twosq/core/config.hpp"
#include "twosq/core/library_identity.hpp"
#include "twosq/core/node_cache.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"
#include "twosq/meshio/mesh_io.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Peak resident set size (VmHWM) of this process in MiB; reset_peak() starts a new measurement window
// (Linux ≥ 4.0: writing 5 to clear_refs resets VmHWM to the current RSS).
double peak_rss_mb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  return 0;
}
void reset_peak() {
  std::ofstream clear("/proc/self/clear_refs");
  clear << "5";
}

/// What a node hands to the nodes after it.
using Output =
    std::variant<std::monostate, Mesh, Features, Correspondences, std::shared_ptr<const Deformation>, Evaluation>;
using Outputs = std::map<std::string, Output>;

// A node's outputs are complete once this marker exists (written atomically after them). It holds the node's
// key (what its outputs were computed from) and, for a descriptor, the descriptor's name (features.npy does not
// keep it).
const char* const kCompleteMarker = ".complete";
// Every file a run wrote, relative to the run directory: --overwrite deletes these and nothing else.
const char* const kManifest = ".twosq-manifest";

// ---- 1. the run directory ---------------------------------------------------------------------------------

/// FNV-1a over bytes in N independent streams (from different offset bases): what a node's outputs were computed
/// from. One stream (Key) tells on --resume whether a node's outputs still hold; two (WideKey, 128 bits) name its
/// entry in the node cache, which many runs share.
template <std::size_t N>
struct FnvKey {
  std::array<std::uint64_t, N> value = offsets();
  FnvKey& bytes(const void* data, std::size_t size) {
    for (std::uint64_t& v : value) v = fnv1a(data, size, v);
    return *this;
  }
  FnvKey& text(const std::string& s) { return bytes(s.data(), s.size()).bytes("\0", 1); }
  template <class M>
  FnvKey& matrix(const M& m) {
    const Index rows = m.rows(), cols = m.cols();
    bytes(&rows, sizeof rows).bytes(&cols, sizeof cols);
    return bytes(m.data(), std::size_t(m.size()) * sizeof(typename M::Scalar));
  }
  std::string hex() const {
    std::string out;
    for (const std::uint64_t v : value) {
      char digits[17];
      std::snprintf(digits, sizeof digits, "%016llx", static_cast<unsigned long long>(v));
      out += digits;
    }
    return out;
  }

 private:
  static std::array<std::uint64_t, N> offsets() {
    std::array<std::uint64_t, N> o;
    for (std::size_t i = 0; i < N; ++i) o[i] = kFnv1aOffset ^ (0x9e3779b97f4a7c15ull * i);  // stream 0: FNV's own
    return o;
  }
};
using Key = FnvKey<1>;
using WideKey = FnvKey<2>;

/// The files a run wrote, one relative path a line in <out>/.twosq-manifest, appended (and flushed) as each is
/// written: a run killed at any moment has listed everything it completed (a torn last line names no file).
class Manifest {
 public:
  explicit Manifest(fs::path out) : out_(std::move(out)) {}
  static std::optional<std::vector<std::string>> read(const fs::path& out) {
    if (!is_regular(out / kManifest)) return std::nullopt;
    std::vector<std::string> files;
    std::ifstream in(out / kManifest);
    for (std::string line; std::getline(in, line);)
      if (!line.empty()) files.push_back(line);
    return files;
  }
  /// The files already listed (a resumed run's); they are not listed again.
  void keep(std::vector<std::string> files) {
    for (auto& f : files) files_.insert(std::move(f));
  }
  /// Records `path` (a file inside the run directory) when it is new. Thread-safe.
  void add(const fs::path& path) {
    const fs::path relative = path.lexically_relative(out_);
    if (relative.empty() || *relative.begin() == ".." || relative == kManifest) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (!files_.insert(relative.string()).second) return;
    if (!file_.is_open()) file_.open(out_ / kManifest, std::ios::app);
    file_ << relative.string() << '\n' << std::flush;
  }

 private:
  fs::path out_;
  std::set<std::string> files_;
  std::ofstream file_;
  std::mutex mutex_;
};

/// `path` lies inside `directory` (both made absolute and normal, symbolic links resolved where they exist).
bool inside(const fs::path& path, const fs::path& directory) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::absolute(path), ec),
                 d = fs::weakly_canonical(fs::absolute(directory), ec);
  auto pi = p.begin(), di = d.begin();
  for (; di != d.end(); ++di, ++pi)
    if (di->empty() && std::next(di) == d.end())
      break;  // a trailing separator
    else if (pi == p.end() || *pi != *di)
      return false;
  return true;
}

/// A run must not write where its inputs are: --overwrite would delete them, and its outputs would shadow them.
void refuse_inputs_inside(const Graph& graph, const fs::path& out) {
  for (const Node& node : graph.nodes)
    for (const ParamSpec& spec : node.type->params.specs()) {
      if (spec.type != ParamType::path) continue;
      const std::string& value = std::get<std::string>(node.params->value(spec.name));
      if (!value.empty() && inside(value, out))
        throw node.params->error(spec.name, "the input '" + value + "' lies inside the run directory '" + out.string() +
                                                "', which the run writes (and --overwrite clears); move the input or "
                                                "choose another --out");
    }
}

/// Removes the temporaries that a killed run left behind (they never become outputs). Returns their count.
int remove_temporaries(const fs::path& out) {
  int removed = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(out, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec))
    if (is_temporary(it->path()) && it->is_regular_file(ec)) removed += fs::remove(it->path(), ec) ? 1 : 0;
  return removed;
}

/// Where two resolved configs first differ: "<key path> (<then> then, <now> now)", "" when they do not.
std::string first_difference(const ConfigNode& then, const ConfigNode& now, const std::string& path) {
  auto shown = [](const ConfigNode* n) {
    if (!n) return std::string("absent");
    return n->is_scalar() ? "'" + n->scalar + "'" : n->describe();
  };
  auto at = [&](const std::string& key) { return path.empty() ? key : path + "." + key; };
  auto differs = [&](const ConfigNode* a, const ConfigNode* b, const std::string& where) {
    return where + " (" + shown(a) + " then, " + shown(b) + " now)";
  };
  if (then.kind != now.kind) return differs(&then, &now, path.empty() ? "the top level" : path);
  if (then.is_scalar()) return then.scalar == now.scalar ? "" : differs(&then, &now, path);
  if (then.kind == ConfigNode::Kind::sequence) {
    for (std::size_t i = 0; i < std::max(then.items.size(), now.items.size()); ++i) {
      const std::string where = path + "[" + std::to_string(i) + "]";
      if (i >= then.items.size() || i >= now.items.size())
        return differs(i < then.items.size() ? &then.items[i] : nullptr, i < now.items.size() ? &now.items[i] : nullptr,
                       where);
      if (std::string d = first_difference(then.items[i], now.items[i], where); !d.empty()) return d;
    }
    return "";
  }
  for (const ConfigEntry& e : then.entries) {
    const ConfigNode* other = now.find(e.first);
    if (!other) return differs(&e.second, nullptr, at(e.first));
    if (std::string d = first_difference(e.second, *other, at(e.first)); !d.empty()) return d;
  }
  for (const ConfigEntry& e : now.entries)
    if (!then.find(e.first)) return differs(nullptr, &e.second, at(e.first));
  return "";
}

/// Refuses, resumes or starts over a run directory, then writes config.yaml and overrides.yaml. A directory
/// that is not empty must hold a twosq run; --overwrite deletes only the files that run listed in its manifest.
/// Returns whether the run resumes, and fills `manifest` with what stays.
bool prepare_run_directory(const Graph& graph, const RunOptions& options, const std::string& config_text,
                           Manifest& manifest, std::vector<std::string>& notes) {
  const fs::path& out = options.out;
  const Mark at{out.string()};
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    throw ConfigError(at, "", "the run directory is " + file_kind(out) + ", not a directory");
  refuse_inputs_inside(graph, out);
  const fs::path previous_config = out / "config.yaml";
  const bool exists = fs::exists(previous_config, ec);
  if (!exists && fs::is_directory(out, ec) && !fs::is_empty(out, ec))
    throw ConfigError(at, "",
                      "the run directory is not empty and holds no twosq run (no config.yaml); nothing in it is "
                      "touched: choose a new or empty directory");
  if (exists && options.existing == ExistingRun::refuse)
    throw ConfigError(
        at, "", "the run directory already holds a run; pass --resume to continue it or --overwrite to replace it");
  const bool resume = exists && options.existing == ExistingRun::resume;
  // No output of a run is written through a link, nor deleted through one by --overwrite.
  for (const Node& node : graph.nodes)
    if (fs::is_symlink(fs::symlink_status(out / node.id, ec)))
      throw ConfigError(Mark{(out / node.id).string()}, "",
                        "node '" + node.id +
                            "''s folder is a symbolic link; a run writes nothing through a link "
                            "(remove the link, or choose another --out)");
  const std::optional<std::vector<std::string>> previous = Manifest::read(out);
  if (resume) {
    const std::string previous_text = read_whole_file(previous_config, "config", std::size_t(1) << 26);
    if (previous_text != config_text) {
      std::string where;
      try {
        where = first_difference(parse_yaml(previous_text, previous_config.string()),
                                 parse_yaml(config_text, "the resolved config"), "");
      } catch (const Error&) {  // a config.yaml edited into something else: no key to name
      }
      throw ConfigError(Mark{previous_config.string()}, "",
                        "cannot resume: the resolved config differs from the one this run was started with" +
                            (where.empty() ? std::string() : " at " + where) +
                            " (run into a new directory, or pass --overwrite)");
    }
    if (previous) manifest.keep(*previous);
  }
  if (exists && !resume) {  // --overwrite: delete what the previous run wrote, nothing else
    if (!previous)
      throw ConfigError(at, "",
                        "cannot overwrite: the run directory has no manifest of the files its run wrote (a run of an "
                        "older twosq); remove it yourself or choose another --out");
    for (const std::string& file : *previous) {
      const fs::path p = out / file;
      if (inside(p, out) && fs::is_regular_file(fs::symlink_status(p, ec))) fs::remove(p, ec);
    }
    for (const Node& node : graph.nodes)  // node folders the deletion emptied
      if (fs::is_directory(out / node.id, ec) && fs::is_empty(out / node.id, ec)) fs::remove(out / node.id, ec);
    fs::remove(out / kManifest, ec);
  }
  if (exists)
    if (const int n = remove_temporaries(out); n > 0)
      notes.push_back("removed " + plural(n, "temporary file") + " an interrupted run left");
  fs::create_directories(out);
  write_file_atomically(previous_config, config_text);
  ConfigNode overrides;
  overrides.kind = ConfigNode::Kind::sequence;
  for (const auto& o : options.overrides) {
    ConfigNode item;
    item.kind = ConfigNode::Kind::scalar;
    item.scalar = o;
    overrides.items.push_back(std::move(item));
  }
  write_file_atomically(out / "overrides.yaml", to_yaml(overrides));
  return resume;
}

// ---- 2. the log -------------------------------------------------------------------------------------------

/// log.txt (appended to on resume) and the progress stream. A long step's progress is a line at each tenth of the
/// way in both (but none sooner than 2 s after the step's previous one, so a quick step logs only its end), or, on a
/// terminal, a bar redrawn in place (at most ten times a second) that the next line replaces (and lines in log.txt).
/// While a node runs, a line is written whenever nothing was for RunOptions::heartbeat: the node, its time so far
/// and its last progress ("  fm: working, 15 s (300/1000 iterations)"), so a step that reports no progress (one
/// network evaluation, a solver's factorisation) is seen to be alive; on a terminal whose bar moved within that time
/// it goes to log.txt alone.
class RunLog {
 public:
  /// Opens log.txt without following a link (a link there is refused: the run writes nothing through one).
  RunLog(const RunOptions& options, bool resume)
      : fd_(::open((options.out / "log.txt").c_str(),
                   O_WRONLY | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC | (resume ? O_APPEND : O_TRUNC), 0644)),
        progress_(options.progress),
        bars_(options.progress && options.progress_bars),
        heartbeat_(options.heartbeat) {
    const fs::path path = options.out / "log.txt";
    if (fd_ < 0) {
      const int error = errno;
      if (error == ELOOP)
        throw InputError(path.string() + ": is a symbolic link; a run writes nothing through a link (remove it)");
      if (error == ENXIO || error == EISDIR)  // a FIFO no one reads, a directory
        throw InputError(path.string() + ": is " + file_kind(path) + ", not a regular file (the run's log goes there)");
      throw RunError(path.string() + ": cannot open the run's log: " + std::strerror(error));
    }
    struct stat st {};
    if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd_);
      throw InputError(path.string() + ": is " + file_kind(path) + ", not a regular file (the run's log goes there)");
    }
    written_ = std::chrono::steady_clock::now();
    beat_ = std::thread([this] { beat(); });
  }
  ~RunLog() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    beat_.join();
    ::close(fd_);
  }
  RunLog(const RunLog&) = delete;
  RunLog& operator=(const RunLog&) = delete;
  void operator()(const std::string& line) {
    const std::lock_guard<std::mutex> lock(mutex_);
    write(line, true);
  }

  /// While it lives, `node` is the running node the heartbeat names.
  class Working {
   public:
    Working(RunLog& log, const std::string& node) : log_(log) {
      {
        const std::lock_guard<std::mutex> lock(log_.mutex_);
        log_.active_ = node;
        log_.figures_.clear();
        log_.started_ = log_.written_ = std::chrono::steady_clock::now();
      }
      log_.wake_.notify_all();
    }
    ~Working() {
      const std::lock_guard<std::mutex> lock(log_.mutex_);
      log_.active_.clear();
    }
    Working(const Working&) = delete;
    Working& operator=(const Working&) = delete;

   private:
    RunLog& log_;
  };
  /// Progress of `task` in node `node`.
  void progress(const std::string& node, std::string_view task, std::int64_t done, std::int64_t total,
                std::string_view status) {
    if (total <= 0) return;
    done = std::clamp<std::int64_t>(done, 0, total);
    const std::lock_guard<std::mutex> lock(mutex_);
    const std::string key = node + '\n' + std::string(task);
    const auto now = std::chrono::steady_clock::now();
    if (key != task_ || done < done_) task_ = key, tenth_ = 0, line_ = now;  // a new task, or the same anew
    done_ = done;
    const double share = double(done) / double(total);  // in [0, 1]: no overflow for any count
    const int tenth = done < total ? std::min(int(share * 10), 9) : 10;
    const std::string figures = std::to_string(done) + "/" + std::to_string(total) + " " + std::string(task) +
                                (status.empty() ? std::string() : ", " + std::string(status));
    if (node == active_) figures_ = figures;
    if (tenth > tenth_ && (done == total || now - line_ >= std::chrono::seconds(2))) {
      tenth_ = tenth;
      line_ = now;
      write("  " + node + ": " + std::to_string(tenth * 10) + "% (" + figures + ")", !bars_);
    }
    if (!bars_) return;
    if (done < total && now - drawn_ < std::chrono::milliseconds(100)) return;
    drawn_ = now;
    const int width = 24, filled = int(share * width);
    *progress_ << "\r\33[K  " << node << " [" << std::string(std::size_t(filled), '#')
               << std::string(std::size_t(width - filled), '.') << "] " << figures << std::flush;
    bar_ = true;
  }

 private:
  /// The heartbeat thread: sleeps until `heartbeat_` after the last line, then writes one if a node still runs.
  void beat() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (!stop_) {
      if (active_.empty()) {
        wake_.wait(lock, [this] { return stop_ || !active_.empty(); });
        continue;
      }
      const auto due = written_ + heartbeat_;
      if (std::chrono::steady_clock::now() < due) {
        wake_.wait_until(lock, due);
        continue;
      }
      const auto now = std::chrono::steady_clock::now();
      const auto seconds = std::chrono::duration_cast<std::chrono::seconds>(now - started_).count();
      const bool bar_moved = bars_ && bar_ && now - drawn_ < heartbeat_;
      write("  " + active_ + ": working, " + std::to_string(seconds) + " s" +
                (figures_.empty() ? std::string() : " (" + figures_ + ")"),
            !bar_moved);
    }
  }

  /// A line into log.txt and, with `shown`, onto the progress stream (replacing the bar).
  void write(const std::string& line, bool shown) {
    written_ = std::chrono::steady_clock::now();
    const std::string text = line + '\n';
    for (std::size_t at = 0; at < text.size();) {  // a failed write (a full disk) loses the log line, not the run
      const ssize_t n = ::write(fd_, text.data() + at, text.size() - at);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) break;
      at += std::size_t(n);
    }
    if (!progress_ || !shown) return;
    if (bar_) *progress_ << "\r\33[K";
    bar_ = false;
    *progress_ << line << '\n' << std::flush;
  }

  std::mutex mutex_;
  int fd_;
  std::ostream* progress_;
  bool bars_, bar_ = false;
  std::string task_;
  int tenth_ = 0;
  std::int64_t done_ = 0;
  std::chrono::steady_clock::time_point line_{}, drawn_{};
  // The heartbeat: the running node (or ""), its last progress figures, when it started, when a line was last
  // written; the thread that writes it (started last: every member above exists when it runs).
  std::chrono::milliseconds heartbeat_;
  std::string active_, figures_;
  std::chrono::steady_clock::time_point started_{}, written_{};
  bool stop_ = false;
  std::condition_variable wake_;
  std::thread beat_;
};

class RunContext final : public Context {
 public:
  RunContext(std::string node, fs::path dir, const RunSettings& settings, RunLog& log)
      : node_(std::move(node)), dir_(std::move(dir)), settings_(settings), log_(log) {}
  void log(const std::string& line) override { log_("  " + line); }
  void progress(std::string_view task, std::int64_t done, std::int64_t total, std::string_view status) override {
    log_.progress(node_, task, done, total, status);
  }
  void metric(const std::string& name, double value) override { metrics_[name] = value; }
  std::uint64_t seed() const override { return settings_.seed; }
  int threads() const override { return settings_.threads; }
  const fs::path& output_dir() const override { return dir_; }
  const std::map<std::string, double>& metrics() const { return metrics_; }

 private:
  std::string node_;
  fs::path dir_;
  const RunSettings& settings_;
  RunLog& log_;
  std::map<std::string, double> metrics_;
};

// ---- 3. stored outputs ------------------------------------------------------------------------------------

nlohmann::json evaluation_json(const Evaluation& e) {
  return {{"summary", e.summary}, {"times", e.times}, {"per_frame", e.per_frame}};
}

/// The file that holds a descriptor's or a matcher's output in its folder (and in the node cache); "" for the
/// other kinds.
std::string output_file(StageKind kind) {
  return kind == StageKind::descriptor ? "features.npy" : kind == StageKind::matcher ? "correspondences.csv" : "";
}

/// Marks a node's folder complete: its key and, for a descriptor, the descriptor's name.
void mark_complete(const fs::path& dir, const std::string& key, const Output& output) {
  const auto* features = std::get_if<Features>(&output);
  write_file_atomically(dir / kCompleteMarker, key + "\n" + (features ? features->descriptor + "\n" : ""));
}

/// Writes the node's output into its folder (generators: mesh.ply, descriptors: features.npy, matchers:
/// correspondences.csv, metrics: evaluation.json; deformers keep nothing, exporters wrote their files themselves).
void store(const Node& node, const Output& output, const fs::path& dir, const std::string& key, NodeReport& report) {
  switch (node.kind) {
    case StageKind::generator:
      report.files.push_back(dir / "mesh.ply");
      write_mesh(report.files.back(), std::get<Mesh>(output));
      break;
    case StageKind::descriptor:
      report.files.push_back(dir / output_file(node.kind));
      write_npy(report.files.back(), std::get<Features>(output).values);
      break;
    case StageKind::matcher:
      report.files.push_back(dir / output_file(node.kind));
      write_correspondences_csv(report.files.back(), std::get<Correspondences>(output));
      break;
    case StageKind::metric:
      report.files.push_back(dir / "evaluation.json");
      write_file_atomically(report.files.back(), evaluation_json(std::get<Evaluation>(output)).dump(2) + "\n");
      break;
    case StageKind::deformer:
    case StageKind::exporter:
      break;
  }
  mark_complete(dir, key, output);
}

/// The key in a completed node's marker ("" when there is none).
std::string stored_key(const fs::path& dir) {
  if (!is_regular(dir / kCompleteMarker)) return "";
  std::string key;
  std::getline(std::ifstream(dir / kCompleteMarker), key);
  return key;
}

/// A descriptor's or matcher's output read back from its file in `dir` (a descriptor named `descriptor`).
Output read_output(const Node& node, const fs::path& dir, std::string descriptor) {
  if (node.kind == StageKind::descriptor) {
    Features f;
    f.descriptor = std::move(descriptor);
    f.values = read_npy(dir / output_file(node.kind));
    return Output(std::move(f));
  }
  return Output(read_correspondences_csv(dir / output_file(node.kind)));
}

/// The stored output of a node that a previous run completed from the same inputs (`key`), when resuming can
/// reuse it: descriptors and matchers are read back, exporters are skipped (monostate). Generators (cheap, and
/// their meshes carry more than mesh.ply keeps) and deformers (a Deformation has no file form yet) are
/// recomputed, deterministically under the same seed: nullopt.
std::optional<Output> stored(const Node& node, const fs::path& dir, const std::string& key) {
  if (stored_key(dir) != key) return std::nullopt;
  switch (node.kind) {
    case StageKind::descriptor: {
      std::ifstream marker(dir / kCompleteMarker);
      std::string ignored, descriptor;
      std::getline(marker, ignored);  // the key
      std::getline(marker, descriptor);
      return read_output(node, dir, descriptor);
    }
    case StageKind::matcher:
      return read_output(node, dir, "");
    case StageKind::exporter:
      return Output();
    case StageKind::generator:
    case StageKind::deformer:
    case StageKind::metric:  // its deformer is recomputed, so is it (cheap beside the deformer)
      break;
  }
  return std::nullopt;
}

// ---- 3b. the node cache -----------------------------------------------------------------------------------

/// The kinds the node cache keeps: those whose output has a file form and costs more than reading it.
bool cacheable(StageKind kind) { return kind == StageKind::descriptor || kind == StageKind::matcher; }

/// A cache hit: the entry's file goes into the node's folder byte for byte and is read back as the node's output;
/// then the folder is marked complete. Throws (InputError) when the file does not read back.
Output restore(const Node& node, const NodeCacheEntry& entry, const fs::path& dir, const std::string& key,
               NodeReport& report) {
  const std::string name = output_file(node.kind);
  const auto file = entry.files.find(name);
  if (file == entry.files.end()) throw InputError("the entry holds no " + name);
  report.files.push_back(dir / name);
  write_file_atomically(report.files.back(), file->second);
  Output output = read_output(node, dir, entry.descriptor);
  mark_complete(dir, key, output);
  return output;
}

/// What the node cache keeps of a node that just ran: the file its output was stored in, and its stage metrics.
NodeCacheEntry cache_entry(const Node& node, const Output& output, const fs::path& dir, const std::string& key,
                           const std::map<std::string, double>& metrics) {
  NodeCacheEntry entry;
  entry.kind = to_string(node.kind);
  entry.key = key;
  entry.plugin = node.plugin;
  entry.library = node.type->plugin;
  entry.plugin_version = node.type->plugin_version;
  if (const auto* features = std::get_if<Features>(&output)) entry.descriptor = features->descriptor;
  const std::string name = output_file(node.kind);
  entry.files[name] = read_whole_file(dir / name, name, std::numeric_limits<std::uintmax_t>::max());
  entry.metrics = metrics;
  return entry;
}

/// Runs a descriptor or a matcher through the node cache. Under the entry's lock (one process at a time looks an
/// entry up and computes it when it is missing), a valid entry is a hit: its file goes into `dir` and becomes
/// `output`, and `figures` are the stage metrics of the run that computed it. Otherwise `compute` runs the stage
/// (storing its output in `dir`), and the output is published for later runs. Returns "hit", "stored", or "" when
/// the entry could not be published.
std::string through_cache(const NodeCache& cache, const Node& node, const fs::path& dir, const std::string& key,
                          const std::function<void()>& compute, const RunContext& context, RunLog& say, Output& output,
                          NodeReport& report, std::map<std::string, double>& figures) {
  const std::string kind = to_string(node.kind), name = kind + "/" + report.cache_key;
  const NodeCache::Lock lock = cache.lock(kind, report.cache_key, [&] {
    say("twosq: node '" + node.id + "' waits for another twosq computing cache entry " + name);
  });
  std::string problem;
  if (std::optional<NodeCacheEntry> entry = cache.find(kind, report.cache_key, problem)) {
    try {
      output = restore(node, *entry, dir, key, report);
      report.cached = true;
      figures = std::move(entry->metrics);
      return "hit";
    } catch (const std::exception& e) {
      problem = output_file(node.kind).append(" does not read back: ").append(e.what());
      cache.remove(kind, report.cache_key);
      report.files.clear();
    }
  }
  if (!problem.empty()) say("twosq: cache entry " + name + " is corrupt (" + problem + "); recomputed");
  compute();
  try {  // a node cache that cannot be written costs the reuse, not the run
    return cache.publish(cache_entry(node, output, dir, report.cache_key, context.metrics())) ? "stored" : "";
  } catch (const std::exception& e) {
    say("twosq: warning: cannot store cache entry " + name + ": " + e.what());
    return "";
  }
}

// ---- 4. running one node ----------------------------------------------------------------------------------

template <class T>
const T& input(const Outputs& outputs, const Node& node, std::string_view port) {
  return std::get<T>(outputs.at(node.inputs.at(std::string(port))));
}

/// Calls the node's typed stage entry on its inputs.
Output run(Node& node, const Graph& graph, const Outputs& outputs, Context& context, NodeReport& report) {
  switch (node.kind) {
    case StageKind::generator:
      return static_cast<Generator&>(*node.stage).generate(context);
    case StageKind::descriptor:
      return static_cast<Descriptor&>(*node.stage).describe(input<Mesh>(outputs, node, port::mesh), context);
    case StageKind::matcher: {
      auto features = [&](std::string_view p) -> const Features* {
        return node.inputs.count(std::string(p)) ? &input<Features>(outputs, node, p) : nullptr;
      };
      return static_cast<Matcher&>(*node.stage)
          .match(input<Mesh>(outputs, node, port::source), input<Mesh>(outputs, node, port::target),
                 features(port::source_features), features(port::target_features), context);
    }
    case StageKind::deformer:
      return static_cast<Deformer&>(*node.stage)
          .deform(input<Mesh>(outputs, node, port::source), input<Mesh>(outputs, node, port::target),
                  input<Correspondences>(outputs, node, port::correspondences), context);
    case StageKind::exporter: {
      const std::string& deformer_id = node.inputs.at(std::string(port::deformation));
      const Node& deformer = graph.node(deformer_id);
      // The mesh to move: the exporter's own `mesh` input, else the deformer's source.
      const Mesh& mesh = node.inputs.count(std::string(port::mesh)) ? input<Mesh>(outputs, node, port::mesh)
                                                                    : input<Mesh>(outputs, deformer, port::source);
      const auto& deformation = std::get<std::shared_ptr<const Deformation>>(outputs.at(deformer_id));
      ExportInputs in;
      in.deformation = deformation.get();
      in.mesh = &mesh;
      in.source = &input<Mesh>(outputs, deformer, port::source);
      in.target = &input<Mesh>(outputs, deformer, port::target);
      in.correspondences = &input<Correspondences>(outputs, deformer, port::correspondences);
      report.files = static_cast<Exporter&>(*node.stage).write(in, context);
      return Output();
    }
    case StageKind::metric: {
      // Source, target and correspondences: the node's own inputs, else its deformer's.
      const auto d = node.inputs.find(std::string(port::deformation));
      const Node* deformer = d != node.inputs.end() ? &graph.node(d->second) : nullptr;
      auto from = [&]<class T>(std::string_view p) -> const T* {
        if (node.inputs.count(std::string(p))) return &input<T>(outputs, node, p);
        return deformer ? &input<T>(outputs, *deformer, p) : nullptr;
      };
      MetricInputs in;
      if (deformer) in.deformation = std::get<std::shared_ptr<const Deformation>>(outputs.at(d->second)).get();
      in.source = from.operator()<Mesh>(port::source);
      in.target = from.operator()<Mesh>(port::target);
      in.correspondences = from.operator()<Correspondences>(port::correspondences);
      Evaluation e = static_cast<Metric&>(*node.stage).evaluate(in, context);
      for (const auto& [name, value] : e.summary) context.metric(name, value);
      return Output(std::move(e));
    }
  }
  return Output();
}

// ---- 5. metrics.json --------------------------------------------------------------------------------------

class MetricsFile {
 public:
  MetricsFile(fs::path path, bool resume) : path_(std::move(path)) {
    if (!resume || !fs::exists(path_)) return;
    try {
      std::ifstream in(path_);
      previous_ = nlohmann::json::parse(in).at("nodes");
    } catch (const std::exception&) {
      previous_ = nlohmann::json::object();  // unreadable: resumed nodes are reported without figures
    }
  }
  /// A resumed node keeps the figures of the run that computed it.
  void resumed(const std::string& id) {
    if (previous_.contains(id)) nodes_[id] = previous_[id];
  }
  /// `cache`: "hit" or "stored" for a node the node cache served or now keeps ("": none), recorded with its entry's
  /// key; a hit's `metrics` are those of the run that computed it.
  void node(const Node& node, const NodeReport& report, const std::map<std::string, double>& metrics,
            const Evaluation* evaluation, const std::string& cache) {
    nodes_[node.id] = {{"stage", to_string(node.kind)},
                       {"plugin", node.plugin},
                       {"wall_seconds", report.wall_seconds},
                       {"peak_rss_mb", report.peak_rss_mb},
                       {"metrics", metrics}};
    if (!cache.empty()) {
      nodes_[node.id]["cache"] = cache;
      nodes_[node.id]["cache_key"] = report.cache_key;
    }
    if (evaluation && !evaluation->times.empty()) {
      nodes_[node.id]["times"] = evaluation->times;
      nodes_[node.id]["per_frame"] = evaluation->per_frame;
    }
    write();
  }
  void finish(double wall_seconds) {
    wall_seconds_ = wall_seconds;
    write();
  }

 private:
  void write() const {
    nlohmann::json j = {{"nodes", nodes_}};
    if (wall_seconds_) j["wall_seconds"] = *wall_seconds_;
    write_file_atomically(path_, j.dump(2) + "\n");
  }

  fs::path path_;
  nlohmann::json previous_ = nlohmann::json::object(), nodes_ = nlohmann::json::object();
  std::optional<double> wall_seconds_;
};

/// `cache`: "hit", "stored" or "" as for metrics.json.
std::string progress_line(std::size_t i, std::size_t total, const Node& node, const NodeReport& r,
                          const std::string& cache) {
  std::ostringstream line;
  line << "[" << i + 1 << "/" << total << "] " << node.id << " (" << to_string(node.kind) << " " << node.plugin
       << "): ";
  const std::string key = r.cache_key.substr(0, 8) + "…";
  if (r.resumed)
    line << "resumed (outputs of the previous run kept)";
  else if (r.cached)
    line << "cached (key " << key << ")";
  else
    line << std::fixed << std::setprecision(3) << r.wall_seconds << " s, peak " << std::setprecision(1) << r.peak_rss_mb
         << " MiB";
  if (cache == "stored") line << "; stored in the node cache (key " << key << ")";
  return line.str();
}

/// Adds what a node's outputs are computed from to `k`: its plugin, its parameters, the keys of its inputs (in
/// `keys`) and, for a generator, the mesh it made (so a changed input file changes every key downstream).
template <class K>
void add_node(K& k, const Node& node, const std::map<std::string, std::string>& keys, const Mesh* generated) {
  k.text(node.plugin);
  for (const auto& [name, value] : node.params->values()) k.text(name).text(format_value(value));
  for (const auto& [port, id] : node.inputs) k.text(port).text(keys.at(id));
  if (generated)
    k.matrix(generated->vertices)
        .matrix(generated->triangles)
        .matrix(generated->normals)
        .matrix(generated->uvs)
        .matrix(generated->colours)
        .bytes(generated->texture.pixels.data(), generated->texture.pixels.size());
}

/// The key --resume compares with a node folder's marker.
std::string node_key(const Node& node, const std::map<std::string, std::string>& keys, const Mesh* generated) {
  Key k;
  add_node(k, node, keys, generated);
  return k.hex();
}

/// Adds the content of a file (in 1 MiB reads) to `k`, or a mark that there is none.
void add_file(WideKey& k, const std::string& path) {
  if (path.empty() || !is_regular(path)) {
    k.text("no file");
    return;
  }
  std::ifstream in(path, std::ios::binary);
  std::vector<char> buffer(std::size_t(1) << 20);
  while (in.read(buffer.data(), std::streamsize(buffer.size())) || in.gcount() > 0)
    k.bytes(buffer.data(), std::size_t(in.gcount()));
  k.text("end of file");
}

/// The name of a node's entry in the node cache (128 bits): the resume key's ingredients (with the input nodes'
/// cache keys in `keys`), the plugin library, its version and its code (library_fingerprint: the library and the
/// non-system libraries it needs; the executable for an in-process type), the run's seed and, but for a generator
/// (whose mesh is in the key), the content of the files its path parameters name (a changed correspondence file
/// misses the cache; the files those files name are not read). For the generators, descriptors and matchers of a
/// cached run.
std::string cache_key(const Node& node, const std::map<std::string, std::string>& keys, const Mesh* generated,
                      const RunSettings& settings) {
  WideKey k;
  k.text("twosq node cache 1").text(to_string(node.kind)).text(node.type->plugin).text(node.type->plugin_version);
  k.text(library_fingerprint(node.type->library.empty() ? fs::path("/proc/self/exe") : node.type->library));
  k.bytes(&settings.seed, sizeof settings.seed);
  add_node(k, node, keys, generated);
  if (generated) return k.hex();  // its mesh stands for the files it read
  for (const ParamSpec& spec : node.type->params.specs()) {
    const ParamValue& value = node.params->value(spec.name);
    if (spec.type == ParamType::path)
      add_file(k, std::get<std::string>(value));
    else if (spec.type == ParamType::path_list)
      for (const std::string& path : std::get<std::vector<std::string>>(value)) add_file(k, path);
  }
  return k.hex();
}

/// Records every file the run writes into the manifest while it lives.
class ManifestRecorder {
 public:
  explicit ManifestRecorder(Manifest& manifest) {
    observe_writes([&manifest](const fs::path& path) { manifest.add(path); });
  }
  ~ManifestRecorder() { observe_writes(nullptr); }
  ManifestRecorder(const ManifestRecorder&) = delete;
  ManifestRecorder& operator=(const ManifestRecorder&) = delete;
};

}  // namespace

RunReport run_graph(Graph& graph, const RunOptions& options) {
  const auto start = Clock::now();
  if (options.heartbeat < std::chrono::milliseconds(100) || options.heartbeat > std::chrono::hours(1))
    throw RunError("RunOptions::heartbeat is " + std::to_string(options.heartbeat.count()) +
                   " ms (accepted: 100 ms to 1 h)");
  Manifest manifest(options.out);
  std::vector<std::string> notes;
  const bool resume = prepare_run_directory(graph, options, to_yaml(resolved_config(graph)), manifest, notes);
  const ManifestRecorder recorder(manifest);
  for (const char* file : {"config.yaml", "overrides.yaml", "log.txt"}) manifest.add(options.out / file);
  RunLog say(options, resume);
  MetricsFile metrics(options.out / "metrics.json", resume);
  say("twosq: " + std::string(resume ? "resuming " : "running ") + std::to_string(graph.nodes.size()) + " nodes in " +
      options.out.string());
  for (const std::string& note : notes) say("twosq: " + note);
  for (const std::string& warning : graph.warnings) say("twosq: warning: " + warning);
  if (graph.settings.requested_threads > 0)
    say("twosq: run.threads = " + std::to_string(graph.settings.requested_threads) + " clamped to " +
        std::to_string(graph.settings.threads) + " (4 × the hardware threads)");

  std::optional<NodeCache> cache;
  if (!options.cache.empty()) {
    cache.emplace(options.cache);
    say("twosq: node cache " + options.cache.string());
  }

  RunReport report;
  Outputs outputs;
  std::map<std::string, std::string> keys, cache_keys;
  for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
    Node& node = graph.nodes[i];
    const std::string label = "node '" + node.id + "' (" + to_string(node.kind) + " " + node.plugin + ")";
    const fs::path dir = options.out / node.id;
    fs::create_directories(dir);
    RunContext context(node.id, dir, graph.settings, say);
    const RunLog::Working working(say, node.id);
    NodeReport nr;
    nr.id = node.id;
    std::string cache_status;  // "hit", "stored" or "" (no cache, or not a cached kind)
    std::map<std::string, double> cached_metrics;
    reset_peak();
    const auto t0 = Clock::now();
    try {
      if (node.kind == StageKind::generator) {  // always run: its mesh is part of every key downstream
        outputs[node.id] = run(node, graph, outputs, context, nr);
        const Mesh& mesh = std::get<Mesh>(outputs[node.id]);
        keys[node.id] = node_key(node, keys, &mesh);
        if (cache) cache_keys[node.id] = cache_key(node, cache_keys, &mesh, graph.settings);
        store(node, outputs[node.id], dir, keys[node.id], nr);
      } else {
        keys[node.id] = node_key(node, keys, nullptr);
        if (cache && cacheable(node.kind)) cache_keys[node.id] = cache_key(node, cache_keys, nullptr, graph.settings);
        std::optional<Output> kept = resume ? stored(node, dir, keys[node.id]) : std::nullopt;
        nr.resumed = kept.has_value();
        if (kept) {
          outputs[node.id] = std::move(*kept);
        } else {
          if (const std::string previous = resume ? stored_key(dir) : "";
              !previous.empty() && previous != keys[node.id])
            say("twosq: node '" + node.id + "' was completed from other inputs (a changed input file); recomputed");
          auto compute = [&] {
            outputs[node.id] = run(node, graph, outputs, context, nr);
            store(node, outputs[node.id], dir, keys[node.id], nr);
          };
          if (cache && cacheable(node.kind)) {
            nr.cache_key = cache_keys[node.id];
            cache_status = through_cache(*cache, node, dir, keys[node.id], compute, context, say, outputs[node.id], nr,
                                         cached_metrics);
          } else {
            compute();
          }
        }
      }
    } catch (const ConfigError& e) {
      throw ConfigError(e.mark(), e.path(), label + ": " + e.message());
    } catch (const InputError& e) {
      throw InputError(label + ": " + e.what());
    } catch (const std::exception& e) {
      throw RunError(label + " failed: " + e.what());
    }
    nr.wall_seconds = since(t0);
    nr.peak_rss_mb = peak_rss_mb();
    say(progress_line(i, graph.nodes.size(), node, nr, cache_status));
    if (nr.resumed)
      metrics.resumed(node.id);
    else
      metrics.node(node, nr, nr.cached ? cached_metrics : context.metrics(), std::get_if<Evaluation>(&outputs[node.id]),
                   cache_status);
    report.nodes.push_back(std::move(nr));
  }
  report.wall_seconds = since(start);
  metrics.finish(report.wall_seconds);
  return report;
}

}  // namespace twosq::core
