#include "twosq/core/runner.hpp"

#include <algorithm>
#include <chrono>
#include <fstream>
#include <functional>
#include <iomanip>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "run_directory.hpp"
#include "run_log.hpp"
#include "stage_kinds.hpp"
#include "twosq/core/config.hpp"
#include "twosq/core/library_identity.hpp"
#include "twosq/core/node_cache.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

using namespace run_parts;  // the run directory and the log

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

using kinds::Output;
using kinds::Outputs;
using kinds::rules;

// ---- stored outputs ------------------------------------------------------------------------------------

/// Marks a node's folder complete: its key and, for a descriptor, the descriptor's name.
void mark_complete(const fs::path& dir, const std::string& key, const Output& output) {
  const auto* features = std::get_if<Features>(&output);
  write_file_atomically(dir / kCompleteMarker, key + "\n" + (features ? features->descriptor + "\n" : ""));
}

/// Writes the node's output into its folder (generators: mesh.ply, descriptors: features.npy, matchers:
/// correspondences.csv, metrics: evaluation.json; deformers keep nothing, exporters wrote their files themselves)
/// and marks the folder complete.
void store(const Node& node, const Output& output, const fs::path& dir, const std::string& key, NodeReport& report) {
  const kinds::KindRules& r = rules(node.kind);
  if (*r.file) {
    report.files.push_back(dir / r.file);
    r.write(report.files.back(), output);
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

/// The stored output of a node that a previous run completed from the same inputs (`key`), when resuming can
/// reuse it (rules(kind).resume): read back from its file (a descriptor's name from the marker), or nothing to
/// hand on (monostate); nullopt when it is recomputed.
std::optional<Output> stored(const Node& node, const fs::path& dir, const std::string& key) {
  if (stored_key(dir) != key) return std::nullopt;
  const kinds::KindRules& r = rules(node.kind);
  if (r.resume == kinds::Resume::skip) return Output();
  if (r.resume == kinds::Resume::recompute) return std::nullopt;
  std::ifstream marker(dir / kCompleteMarker);
  std::string ignored, descriptor;
  std::getline(marker, ignored);  // the key
  std::getline(marker, descriptor);
  return r.read(dir / r.file, descriptor);
}

// ---- the node cache -----------------------------------------------------------------------------------

/// A cache hit: the entry's file goes into the node's folder byte for byte and is read back as the node's output;
/// then the folder is marked complete. Throws (InputError) when the file does not read back.
Output restore(const Node& node, const NodeCacheEntry& entry, const fs::path& dir, const std::string& key,
               NodeReport& report) {
  const kinds::KindRules& r = rules(node.kind);
  const auto file = entry.files.find(r.file);
  if (file == entry.files.end()) throw InputError(std::string("the entry holds no ") + r.file);
  report.files.push_back(dir / r.file);
  write_file_atomically(report.files.back(), file->second);
  Output output = r.read(report.files.back(), entry.descriptor);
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
  const std::string name = rules(node.kind).file;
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
      problem = std::string(rules(node.kind).file).append(" does not read back: ").append(e.what());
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

// ---- metrics.json --------------------------------------------------------------------------------------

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

}  // namespace

Interrupted::~Interrupted() = default;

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
    if (options.on_progress)
      options.on_progress(node.id, "nodes", std::int64_t(i), std::int64_t(graph.nodes.size()), "");
    fs::create_directories(dir);
    RunContext context(node.id, dir, graph.settings, say, options.on_progress);
    const RunLog::Working working(say, node.id);
    NodeReport nr;
    nr.id = node.id;
    std::string cache_status;  // "hit", "stored" or "" (no cache, or not a cached kind)
    std::map<std::string, double> cached_metrics;
    reset_peak();
    const auto t0 = Clock::now();
    try {
      const kinds::KindRules& r = rules(node.kind);
      if (r.keyed_by_output) {  // always run: its mesh is part of every key downstream
        outputs[node.id] = r.run(node, graph, outputs, context, nr);
        const Mesh& mesh = std::get<Mesh>(outputs[node.id]);
        keys[node.id] = node_key(node, keys, &mesh);
        if (cache) cache_keys[node.id] = cache_key(node, cache_keys, &mesh, graph.settings);
        store(node, outputs[node.id], dir, keys[node.id], nr);
      } else {
        keys[node.id] = node_key(node, keys, nullptr);
        if (cache && r.cacheable) cache_keys[node.id] = cache_key(node, cache_keys, nullptr, graph.settings);
        std::optional<Output> kept = resume ? stored(node, dir, keys[node.id]) : std::nullopt;
        nr.resumed = kept.has_value();
        if (kept) {
          outputs[node.id] = std::move(*kept);
        } else {
          if (const std::string previous = resume ? stored_key(dir) : "";
              !previous.empty() && previous != keys[node.id])
            say("twosq: node '" + node.id + "' was completed from other inputs (a changed input file); recomputed");
          auto compute = [&] {
            outputs[node.id] = r.run(node, graph, outputs, context, nr);
            store(node, outputs[node.id], dir, keys[node.id], nr);
          };
          if (cache && r.cacheable) {
            nr.cache_key = cache_keys[node.id];
            cache_status = through_cache(*cache, node, dir, keys[node.id], compute, context, say, outputs[node.id], nr,
                                         cached_metrics);
          } else {
            compute();
          }
        }
      }
    } catch (const Interrupted&) {
      throw;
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
