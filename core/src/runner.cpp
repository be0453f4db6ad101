#include "twosq/core/runner.hpp"

#include <chrono>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <sstream>
#include <variant>

#include "twosq/core/config.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/mesh_io.hpp"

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
using Output = std::variant<std::monostate, Mesh, Features, Correspondences, std::shared_ptr<const Deformation>>;
using Outputs = std::map<std::string, Output>;

// A node's outputs are complete once this marker exists (written atomically after them). A descriptor's
// marker holds the descriptor's name, which features.npy does not keep.
const char* const kCompleteMarker = ".complete";

// ---- 1. the run directory ---------------------------------------------------------------------------------

/// Refuses, resumes or starts over a run directory that holds a run, then writes config.yaml and
/// overrides.yaml. Returns whether the run resumes.
bool prepare_run_directory(const Graph& graph, const RunOptions& options, const std::string& config_text) {
  const fs::path previous_config = options.out / "config.yaml";
  const bool exists = fs::exists(previous_config);
  if (exists && options.existing == ExistingRun::refuse)
    throw ConfigError(
        Mark{options.out.string()}, "",
        "the run directory already holds a run; pass --resume to continue it or --overwrite to replace it");
  const bool resume = exists && options.existing == ExistingRun::resume;
  if (resume) {
    std::ifstream in(previous_config);
    std::stringstream previous;
    previous << in.rdbuf();
    if (previous.str() != config_text)
      throw ConfigError(Mark{previous_config.string()}, "",
                        "cannot resume: the resolved config differs from the one this run was started with (run into "
                        "a new directory, or pass --overwrite)");
  }
  if (exists && !resume)  // --overwrite: start from empty node folders, so no stale frame survives
    for (const Node& node : graph.nodes) fs::remove_all(options.out / node.id);
  fs::create_directories(options.out);
  write_file_atomically(previous_config, config_text);
  ConfigNode overrides;
  overrides.kind = ConfigNode::Kind::sequence;
  for (const auto& o : options.overrides) {
    ConfigNode item;
    item.kind = ConfigNode::Kind::scalar;
    item.scalar = o;
    overrides.items.push_back(std::move(item));
  }
  write_file_atomically(options.out / "overrides.yaml", to_yaml(overrides));
  return resume;
}

// ---- 2. the log -------------------------------------------------------------------------------------------

/// log.txt (appended to on resume) and the progress stream.
class RunLog {
 public:
  RunLog(const RunOptions& options, bool resume)
      : file_(options.out / "log.txt", resume ? std::ios::app : std::ios::trunc), progress_(options.progress) {}
  void operator()(const std::string& line) {
    file_ << line << '\n' << std::flush;
    if (progress_) *progress_ << line << '\n' << std::flush;
  }

 private:
  std::ofstream file_;
  std::ostream* progress_;
};

class RunContext final : public Context {
 public:
  RunContext(fs::path dir, const RunSettings& settings, RunLog& log)
      : dir_(std::move(dir)), settings_(settings), log_(log) {}
  void log(const std::string& line) override { log_("  " + line); }
  void metric(const std::string& name, double value) override { metrics_[name] = value; }
  std::uint64_t seed() const override { return settings_.seed; }
  int threads() const override { return settings_.threads; }
  const fs::path& output_dir() const override { return dir_; }
  const std::map<std::string, double>& metrics() const { return metrics_; }

 private:
  fs::path dir_;
  const RunSettings& settings_;
  RunLog& log_;
  std::map<std::string, double> metrics_;
};

// ---- 3. stored outputs ------------------------------------------------------------------------------------

/// Writes the node's output into its folder (generators: mesh.ply, descriptors: features.npy, matchers:
/// correspondences.csv; deformers keep nothing, exporters wrote their files themselves).
void store(const Node& node, const Output& output, const fs::path& dir, NodeReport& report) {
  switch (node.kind) {
    case StageKind::generator:
      report.files.push_back(dir / "mesh.ply");
      write_mesh(report.files.back(), std::get<Mesh>(output));
      break;
    case StageKind::descriptor:
      report.files.push_back(dir / "features.npy");
      write_npy(report.files.back(), std::get<Features>(output).values);
      break;
    case StageKind::matcher:
      report.files.push_back(dir / "correspondences.csv");
      write_correspondences_csv(report.files.back(), std::get<Correspondences>(output));
      break;
    case StageKind::deformer:
    case StageKind::exporter:
      break;
  }
  const auto* features = std::get_if<Features>(&output);
  write_file_atomically(dir / kCompleteMarker, features ? features->descriptor + "\n" : "");
}

/// The stored output of a node that a previous run completed, when resuming can reuse it: descriptors and
/// matchers are read back, exporters are skipped (monostate). Generators (cheap, and their meshes carry more
/// than mesh.ply keeps) and deformers (a Deformation has no file form yet) are recomputed, deterministically
/// under the same seed: nullopt.
std::optional<Output> stored(const Node& node, const fs::path& dir) {
  if (!fs::exists(dir / kCompleteMarker)) return std::nullopt;
  switch (node.kind) {
    case StageKind::descriptor: {
      Features f;
      std::getline(std::ifstream(dir / kCompleteMarker), f.descriptor);
      f.values = read_npy(dir / "features.npy");
      return Output(std::move(f));
    }
    case StageKind::matcher:
      return Output(read_correspondences_csv(dir / "correspondences.csv"));
    case StageKind::exporter:
      return Output();
    case StageKind::generator:
    case StageKind::deformer:
      break;
  }
  return std::nullopt;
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
      report.files = static_cast<Exporter&>(*node.stage).write(*deformation, mesh, context);
      return Output();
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
  void node(const Node& node, const NodeReport& report, const std::map<std::string, double>& metrics) {
    nodes_[node.id] = {{"stage", to_string(node.kind)},
                       {"plugin", node.plugin},
                       {"wall_seconds", report.wall_seconds},
                       {"peak_rss_mb", report.peak_rss_mb},
                       {"metrics", metrics}};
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

std::string progress_line(std::size_t i, std::size_t total, const Node& node, const NodeReport& r) {
  std::ostringstream line;
  line << "[" << i + 1 << "/" << total << "] " << node.id << " (" << to_string(node.kind) << " " << node.plugin
       << "): ";
  if (r.resumed)
    line << "resumed (outputs of the previous run kept)";
  else
    line << std::fixed << std::setprecision(3) << r.wall_seconds << " s, peak " << std::setprecision(1) << r.peak_rss_mb
         << " MiB";
  return line.str();
}

}  // namespace

RunReport run_graph(Graph& graph, const RunOptions& options) {
  const auto start = Clock::now();
  const bool resume = prepare_run_directory(graph, options, to_yaml(resolved_config(graph)));
  RunLog say(options, resume);
  MetricsFile metrics(options.out / "metrics.json", resume);
  say("twosq: " + std::string(resume ? "resuming " : "running ") + std::to_string(graph.nodes.size()) + " nodes in " +
      options.out.string());

  RunReport report;
  Outputs outputs;
  for (std::size_t i = 0; i < graph.nodes.size(); ++i) {
    Node& node = graph.nodes[i];
    const std::string label = "node '" + node.id + "' (" + to_string(node.kind) + " " + node.plugin + ")";
    const fs::path dir = options.out / node.id;
    fs::create_directories(dir);
    RunContext context(dir, graph.settings, say);
    NodeReport nr;
    nr.id = node.id;
    reset_peak();
    const auto t0 = Clock::now();
    try {
      std::optional<Output> kept = resume ? stored(node, dir) : std::nullopt;
      nr.resumed = kept.has_value();
      if (kept) {
        outputs[node.id] = std::move(*kept);
      } else {
        outputs[node.id] = run(node, graph, outputs, context, nr);
        store(node, outputs[node.id], dir, nr);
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
    say(progress_line(i, graph.nodes.size(), node, nr));
    if (nr.resumed)
      metrics.resumed(node.id);
    else
      metrics.node(node, nr, context.metrics());
    report.nodes.push_back(std::move(nr));
  }
  report.wall_seconds = since(start);
  metrics.finish(report.wall_seconds);
  return report;
}

}  // namespace twosq::core
