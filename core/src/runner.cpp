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
#include <variant>

#include "run_directory.hpp"
#include "run_log.hpp"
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

/// What a node hands to the nodes after it.
using Output =
    std::variant<std::monostate, Mesh, Features, Correspondences, std::shared_ptr<const Deformation>, Evaluation>;
using Outputs = std::map<std::string, Output>;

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
