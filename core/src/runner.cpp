#include "twosq/core/runner.hpp"

#include <chrono>
#include <fstream>
#include <iomanip>
#include <map>
#include <nlohmann/json.hpp>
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

using Output = std::variant<std::monostate, Mesh, Features, Correspondences, std::shared_ptr<const Deformation>>;

class RunContext final : public Context {
 public:
  RunContext(fs::path dir, const RunSettings& settings, std::function<void(const std::string&)> sink)
      : dir_(std::move(dir)), settings_(settings), sink_(std::move(sink)) {}
  void log(const std::string& line) override { sink_("  " + line); }
  void metric(const std::string& name, double value) override { metrics_[name] = value; }
  std::uint64_t seed() const override { return settings_.seed; }
  int threads() const override { return settings_.threads; }
  const fs::path& output_dir() const override { return dir_; }
  const std::map<std::string, double>& metrics() const { return metrics_; }

 private:
  fs::path dir_;
  const RunSettings& settings_;
  std::function<void(const std::string&)> sink_;
  std::map<std::string, double> metrics_;
};

template <class T>
const T& input(const std::map<std::string, Output>& outputs, const Node& node, const std::string& port) {
  return std::get<T>(outputs.at(node.inputs.at(port)));
}

}  // namespace

// A node's outputs are complete once its marker exists (written atomically after them).
const char* const kCompleteMarker = ".complete";

RunReport run_graph(Graph& graph, const RunOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  const std::string config_text = to_yaml(resolved_config(graph));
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
  {
    ConfigNode overrides;
    overrides.kind = ConfigNode::Kind::sequence;
    for (const auto& o : options.overrides) {
      ConfigNode item;
      item.kind = ConfigNode::Kind::scalar;
      item.scalar = o;
      overrides.items.push_back(std::move(item));
    }
    write_file_atomically(options.out / "overrides.yaml", to_yaml(overrides));
  }
  std::ofstream log(options.out / "log.txt", resume ? std::ios::app : std::ios::trunc);
  auto say = [&](const std::string& line) {
    log << line << '\n' << std::flush;
    if (options.progress) *options.progress << line << '\n' << std::flush;
  };

  say("twosq: " + std::string(resume ? "resuming " : "running ") + std::to_string(graph.nodes.size()) + " nodes in " +
      options.out.string());
  RunReport report;
  nlohmann::json metrics = {{"nodes", nlohmann::json::object()}};
  nlohmann::json previous_metrics = nlohmann::json::object();
  if (resume && fs::exists(options.out / "metrics.json")) {
    try {
      std::ifstream in(options.out / "metrics.json");
      previous_metrics = nlohmann::json::parse(in).at("nodes");
    } catch (const std::exception&) {
      previous_metrics = nlohmann::json::object();  // unreadable: resumed nodes are reported without figures
    }
  }
  std::map<std::string, Output> outputs;
  const std::size_t total = graph.nodes.size();
  for (std::size_t i = 0; i < total; ++i) {
    Node& node = graph.nodes[i];
    const std::string label = "node '" + node.id + "' (" + std::string(to_string(node.kind)) + " " + node.plugin + ")";
    const fs::path dir = options.out / node.id;
    fs::create_directories(dir);
    RunContext context(dir, graph.settings, say);
    NodeReport nr;
    nr.id = node.id;
    reset_peak();
    const auto t0 = std::chrono::steady_clock::now();
    const bool completed = resume && fs::exists(dir / kCompleteMarker);
    try {
      if (completed && node.kind == StageKind::descriptor) {
        Features f;
        std::getline(std::ifstream(dir / kCompleteMarker), f.descriptor);  // the marker keeps the descriptor name
        f.values = read_npy(dir / "features.npy");
        outputs[node.id] = std::move(f);
        nr.resumed = true;
      } else if (completed && node.kind == StageKind::matcher) {
        outputs[node.id] = read_correspondences_csv(dir / "correspondences.csv");
        nr.resumed = true;
      } else if (completed && node.kind == StageKind::exporter) {
        nr.resumed = true;
      } else
        switch (node.kind) {
          case StageKind::generator: {
            Mesh mesh = static_cast<Generator&>(*node.stage).generate(context);
            nr.files.push_back(dir / "mesh.ply");
            write_mesh(nr.files.back(), mesh);
            outputs[node.id] = std::move(mesh);
            break;
          }
          case StageKind::descriptor: {
            Features f = static_cast<Descriptor&>(*node.stage).describe(input<Mesh>(outputs, node, "mesh"), context);
            nr.files.push_back(dir / "features.npy");
            write_npy(nr.files.back(), f.values);
            outputs[node.id] = std::move(f);
            break;
          }
          case StageKind::matcher: {
            auto features = [&](const char* port) -> const Features* {
              return node.inputs.count(port) ? &input<Features>(outputs, node, port) : nullptr;
            };
            Correspondences c = static_cast<Matcher&>(*node.stage)
                                    .match(input<Mesh>(outputs, node, "source"), input<Mesh>(outputs, node, "target"),
                                           features("source_features"), features("target_features"), context);
            nr.files.push_back(dir / "correspondences.csv");
            write_correspondences_csv(nr.files.back(), c);
            outputs[node.id] = std::move(c);
            break;
          }
          case StageKind::deformer: {
            outputs[node.id] = static_cast<Deformer&>(*node.stage)
                                   .deform(input<Mesh>(outputs, node, "source"), input<Mesh>(outputs, node, "target"),
                                           input<Correspondences>(outputs, node, "correspondences"), context);
            break;
          }
          case StageKind::exporter: {
            const std::string& deformer_id = node.inputs.at("deformation");
            const Node& deformer = graph.node(deformer_id);
            const Mesh& mesh = node.inputs.count("mesh") ? input<Mesh>(outputs, node, "mesh")
                                                         : std::get<Mesh>(outputs.at(deformer.inputs.at("source")));
            const auto& deformation = std::get<std::shared_ptr<const Deformation>>(outputs.at(deformer_id));
            nr.files = static_cast<Exporter&>(*node.stage).write(*deformation, mesh, context);
            break;
          }
        }
    } catch (const ConfigError& e) {
      throw ConfigError(e.mark(), e.path(), label + ": " + e.message());
    } catch (const InputError& e) {
      throw InputError(label + ": " + e.what());
    } catch (const std::exception& e) {
      throw RunError(label + " failed: " + e.what());
    }
    if (!nr.resumed) {
      const auto* features = std::get_if<Features>(&outputs[node.id]);
      write_file_atomically(dir / kCompleteMarker, features ? features->descriptor + "\n" : "");
    }
    nr.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    nr.peak_rss_mb = peak_rss_mb();
    std::ostringstream line;
    line << "[" << i + 1 << "/" << total << "] " << node.id << " (" << to_string(node.kind) << " " << node.plugin
         << "): ";
    if (nr.resumed)
      line << "resumed (outputs of the previous run kept)";
    else
      line << std::fixed << std::setprecision(3) << nr.wall_seconds << " s, peak " << std::setprecision(1)
           << nr.peak_rss_mb << " MiB";
    say(line.str());
    if (nr.resumed && previous_metrics.contains(node.id)) {
      metrics["nodes"][node.id] = previous_metrics[node.id];
      report.nodes.push_back(std::move(nr));
      continue;
    }
    metrics["nodes"][node.id] = {{"stage", to_string(node.kind)},
                                 {"plugin", node.plugin},
                                 {"wall_seconds", nr.wall_seconds},
                                 {"peak_rss_mb", nr.peak_rss_mb},
                                 {"metrics", context.metrics()}};
    report.nodes.push_back(std::move(nr));
    write_file_atomically(options.out / "metrics.json", metrics.dump(2) + "\n");
  }
  report.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  metrics["wall_seconds"] = report.wall_seconds;
  write_file_atomically(options.out / "metrics.json", metrics.dump(2) + "\n");
  return report;
}

}  // namespace twosq::core
