// twosq — run, validate and inspect twosquared pipeline graphs.
// Exit codes: 0 ok, 2 config/usage/input error, 1 run failure.
#include <unistd.h>

#include <boost/program_options.hpp>
#include <csignal>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "commands.hpp"
#include "twosq/core/config.hpp"
#include "twosq/core/describe.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/core/grid_execution.hpp"
#include "twosq/core/loader.hpp"
#include "twosq/core/node_cache.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/io.hpp"
#include "twosq/version.hpp"

namespace twosq::cli {
core::Registry load_registry() {
  core::Registry registry;
  core::load_plugins(core::plugin_search_path(), registry, core::registry_cache_path(),
                     [](const std::string& warning) { std::cerr << "twosq: warning: " << warning << "\n"; });
  return registry;
}
}  // namespace twosq::cli

namespace po = boost::program_options;
namespace fs = std::filesystem;
using namespace twosq;

namespace {

const char* kUsage =
    "usage: twosq <command> [options]\n"
    "\n"
    "commands:\n"
    "  run CONFIG [--out DIR] [--set key.path=value]... [--resume|--overwrite] [--cache DIR|default]\n"
    "                                                     run a pipeline graph\n"
    "  validate CONFIG [--set key.path=value]...          check a graph without running it\n"
    "  grid GRID [--out DIR] [--jobs N] [--backend local|slurm]\n"
    "                                                     run an ablation grid (cells × dataset cases)\n"
    "  plugins [NAME] [--json]                            list plugin types and their parameters\n"
    "  cache list|clear [--cache DIR] [--json]            show or empty the node cache\n"
    "  view RUN_DIR [--port N] [--node ID] [--no-serve]   play a run's animation.glb in a browser (127.0.0.1)\n"
    "\n"
    "options:\n"
    "  -h, --help       this help (or `twosq <command> --help`)\n"
    "  --version        print the version\n"
    "\n"
    "Plugins are found in the plugin directory beside the twosq libraries and on TWOSQ_PLUGIN_PATH\n"
    "(':'-separated directories or library files); a library is loaded only when a graph uses one of its\n"
    "types. What each library provides is kept in a registry cache (TWOSQ_REGISTRY_CACHE=FILE moves it,\n"
    "TWOSQ_REGISTRY_CACHE= turns it off; default $XDG_CACHE_HOME/twosquared or ~/.cache/twosquared).\n"
    "The node cache (run --cache) keeps descriptor and matcher outputs for later runs; `default` is\n"
    "$TWOSQ_NODE_CACHE, else $XDG_CACHE_HOME/twosquared/nodes, else ~/.cache/twosquared/nodes (a local\n"
    "filesystem: concurrent runs coordinate through flock).\n"
    "Exit codes: 0 success, 2 bad config, usage or input, 1 run failure.\n";

using cli::load_registry;
using cli::UsageError;

ConfigNode load_with_overrides(const fs::path& config, const std::vector<std::string>& overrides) {
  ConfigNode root = core::load_config(config);
  for (const auto& o : overrides) core::apply_override(root, o);
  return root;
}

po::variables_map parse(const std::vector<std::string>& args, po::options_description& options,
                        const po::positional_options_description& positional, const std::string& command) {
  options.add_options()("help,h", "help for this command");
  po::variables_map vm;
  try {
    po::store(po::command_line_parser(args).options(options).positional(positional).run(), vm);
    if (vm.count("help")) return vm;
    po::notify(vm);
  } catch (const po::error& e) {
    throw UsageError("twosq " + command + ": " + e.what());
  }
  return vm;
}

/// The CONFIG argument of run and validate, with the usage line when it is missing.
fs::path config_argument(const po::variables_map& vm, const std::string& command) {
  if (!vm.count("config") || vm["config"].as<std::string>().empty())
    throw UsageError("twosq " + command + ": missing the CONFIG argument (usage: twosq " + command +
                     " CONFIG [options]; see twosq " + command + " --help)");
  return vm["config"].as<std::string>();
}

/// The --cache DIR of run and cache: `default` (or, for `cache`, no --cache) names default_node_cache().
fs::path cache_argument(const po::variables_map& vm, const std::string& command) {
  const std::string value = vm.count("cache") ? vm["cache"].as<std::string>() : "default";
  if (value.empty())
    throw UsageError("twosq " + command + ": --cache is empty (it names the node cache directory, or 'default')");
  if (value != "default") return value;
  fs::path cache = core::default_node_cache();
  if (cache.empty())
    throw UsageError("twosq " + command +
                     ": no default node cache: set TWOSQ_NODE_CACHE, XDG_CACHE_HOME or HOME, or pass --cache DIR");
  return cache;
}

int cmd_run(const std::vector<std::string>& args) {
  po::options_description options("twosq run CONFIG [options]");
  options.add_options()("config", po::value<std::string>(), "graph config (YAML)")(
      "out,o", po::value<std::string>(), "run directory (default: runs/<config name>)")(
      "set,s", po::value<std::vector<std::string>>()->composing(), "override key.path=value (repeatable)")(
      "resume", "continue the run in --out: completed nodes keep their outputs (the config must be unchanged)")(
      "overwrite", "replace a run already in --out")(
      "cache", po::value<std::string>(),
      "node cache directory: descriptor and matcher outputs are reused from it and stored in it ('default': the "
      "location `twosq --help` names)");
  po::positional_options_description positional;
  positional.add("config", 1);
  auto vm = parse(args, options, positional, "run");
  if (vm.count("resume") && vm.count("overwrite"))
    throw UsageError("twosq run: --resume and --overwrite exclude each other");
  if (vm.count("help")) return std::cout << options, 0;
  const fs::path config = config_argument(vm, "run");
  const auto overrides = vm.count("set") ? vm["set"].as<std::vector<std::string>>() : std::vector<std::string>{};
  const fs::path out = vm.count("out") ? fs::path(vm["out"].as<std::string>()) : fs::path("runs") / config.stem();
  if (out.empty()) throw UsageError("twosq run: --out is empty (it names the run directory)");
  if (std::error_code ec; fs::exists(out, ec) && !fs::is_directory(out, ec))
    throw UsageError("twosq run: --out " + out.string() + " is " + file_kind(out) + ", not a directory");
  const fs::path cache = vm.count("cache") ? cache_argument(vm, "run") : fs::path();
  if (std::error_code ec; !cache.empty() && fs::exists(cache, ec) && !fs::is_directory(cache, ec))
    throw UsageError("twosq run: --cache " + cache.string() + " is " + file_kind(cache) + ", not a directory");

  core::Registry registry = load_registry();
  core::Graph graph = core::build_graph(load_with_overrides(config, overrides), registry);
  const auto existing = vm.count("resume")      ? core::ExistingRun::resume
                        : vm.count("overwrite") ? core::ExistingRun::overwrite
                                                : core::ExistingRun::refuse;
  core::RunOptions run_options;
  run_options.out = out;
  run_options.overrides = overrides;
  run_options.progress = &std::cout;
  run_options.existing = existing;
  run_options.cache = cache;
  run_options.progress_bars = ::isatty(STDOUT_FILENO) == 1;
  const auto report = core::run_graph(graph, run_options);
  std::cout << "twosq: done in " << std::fixed << std::setprecision(2) << report.wall_seconds << " s; outputs in "
            << fs::absolute(out).string() << "/\n";
  for (const auto& node : report.nodes)
    for (const auto& f : node.files)
      if (&f == &node.files.front()) {
        std::cout << "  " << node.id << ": " << f.lexically_relative(out).string();
        if (node.files.size() > 1) std::cout << " (+" << node.files.size() - 1 << " more)";
        std::cout << "\n";
      }
  return 0;
}

int cmd_validate(const std::vector<std::string>& args) {
  po::options_description options("twosq validate CONFIG [options]");
  options.add_options()("config", po::value<std::string>(), "graph config (YAML)")(
      "set,s", po::value<std::vector<std::string>>()->composing(), "override key.path=value (repeatable)");
  po::positional_options_description positional;
  positional.add("config", 1);
  auto vm = parse(args, options, positional, "validate");
  if (vm.count("help")) return std::cout << options, 0;
  const fs::path config = config_argument(vm, "validate");
  const auto overrides = vm.count("set") ? vm["set"].as<std::vector<std::string>>() : std::vector<std::string>{};
  core::Registry registry = load_registry();
  core::Graph graph = core::build_graph(load_with_overrides(config, overrides), registry);
  for (const std::string& warning : graph.warnings) std::cerr << "twosq: warning: " << warning << "\n";
  std::cout << config.string() << ": ok, " << graph.nodes.size() << " nodes in order:";
  for (const auto& n : graph.nodes) std::cout << " " << n.id;
  std::cout << "\n";
  return 0;
}

int cmd_plugins(const std::vector<std::string>& args) {
  po::options_description options("twosq plugins [NAME] [options]");
  options.add_options()("name", po::value<std::string>(), "show one plugin type")("json", "print JSON");
  po::positional_options_description positional;
  positional.add("name", 1);
  auto vm = parse(args, options, positional, "plugins");
  if (vm.count("help")) return std::cout << options, 0;
  core::Registry registry = load_registry();
  std::vector<const core::RegisteredType*> types = registry.all();
  if (vm.count("name")) {
    const std::string name = vm["name"].as<std::string>();
    const auto* t = registry.find(name);
    if (!t) {
      std::vector<std::string> all;
      for (const auto* x : types) all.push_back(x->name);
      throw UsageError("twosq plugins: no plugin type '" + name + "'" + did_you_mean(name, all));
    }
    types = {t};
  }
  if (vm.count("json")) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto* t : types) out.push_back(nlohmann::json::parse(core::describe_json(*t)));
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  for (const auto* t : types) {
    const auto d = nlohmann::json::parse(core::describe_json(*t));
    std::cout << to_string(t->kind) << " " << t->name << " — " << t->doc << "\n"
              << "  from " << t->plugin << " " << t->plugin_version << " (" << t->library.string() << ")\n";
    for (const auto& p : d["params"]) {
      std::cout << "  " << p["name"].get<std::string>() << " (" << p["type"].get<std::string>();
      if (p.contains("default"))
        std::cout << ", default " << p["default"].get<std::string>();
      else
        std::cout << ", required";
      if (p.contains("constraint")) std::cout << ", " << p["constraint"].get<std::string>();
      if (p.contains("renamed_from"))
        std::cout << ", formerly " << join(p["renamed_from"].get<std::vector<std::string>>(), ", ");
      std::cout << "): " << p["doc"].get<std::string>() << "\n";
    }
  }
  return 0;
}

int cmd_cache(const std::vector<std::string>& args) {
  po::options_description options("twosq cache list|clear [options]");
  options.add_options()("action", po::value<std::string>(), "list (the entries) or clear (remove them)")(
      "cache", po::value<std::string>(),
      "node cache directory (default: $TWOSQ_NODE_CACHE, else $XDG_CACHE_HOME/twosquared/nodes, else "
      "~/.cache/twosquared/nodes)")("json", "list: print JSON");
  po::positional_options_description positional;
  positional.add("action", 1);
  auto vm = parse(args, options, positional, "cache");
  if (vm.count("help")) return std::cout << options, 0;
  const std::string action = vm.count("action") ? vm["action"].as<std::string>() : "";
  if (action.empty())
    throw UsageError(
        "twosq cache: missing the action (usage: twosq cache list|clear [--cache DIR]; see twosq cache --help)");
  if (action != "list" && action != "clear") {
    throw UsageError("twosq cache: unknown action '" + action + "' (accepted: list, clear)" +
                     did_you_mean(action, {"list", "clear"}));
  }
  const fs::path cache = cache_argument(vm, "cache");
  if (action == "clear") {
    if (vm.count("json")) throw UsageError("twosq cache clear: --json is an option of list");
    const std::size_t removed = core::clear_node_cache(cache);
    std::cout << "twosq: removed " << removed << (removed == 1 ? " cache entry" : " cache entries") << " from "
              << cache.string() << "\n";
    return 0;
  }
  const std::vector<core::CacheEntryInfo> entries = core::list_node_cache(cache);
  std::uintmax_t bytes = 0;
  std::size_t corrupt = 0;
  for (const auto& e : entries) bytes += e.bytes, corrupt += e.valid ? 0 : 1;
  if (vm.count("json")) {
    nlohmann::json list = nlohmann::json::array();
    for (const auto& e : entries) {
      nlohmann::json j = {{"kind", e.kind},
                          {"key", e.key},
                          {"plugin", e.plugin},
                          {"library", e.library},
                          {"plugin_version", e.plugin_version},
                          {"bytes", e.bytes},
                          {"valid", e.valid}};
      if (!e.valid) j["problem"] = e.problem;
      list.push_back(j);
    }
    std::cout << nlohmann::json{{"cache", cache.string()}, {"entries", list}, {"bytes", bytes}}.dump(2) << "\n";
    return 0;
  }
  for (const auto& e : entries) {
    std::cout << e.kind << " " << e.key << " " << (e.plugin.empty() ? "?" : e.plugin);
    if (!e.library.empty() || !e.plugin_version.empty())
      std::cout << " (" << e.library << " " << e.plugin_version << ")";
    std::cout << " " << format_bytes(double(e.bytes));
    if (!e.valid) std::cout << "  corrupt: " << e.problem;
    std::cout << "\n";
  }
  std::cout << entries.size() << (entries.size() == 1 ? " entry" : " entries");
  if (corrupt) std::cout << " (" << corrupt << " corrupt)";
  std::cout << ", " << format_bytes(double(bytes)) << " in " << cache.string() << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // A closed stdout (`twosq run … | head -1`) must not kill a run: writes to it fail quietly instead.
  std::signal(SIGPIPE, SIG_IGN);
  // Ctrl-C or a kill mid-run leaves no temporary file behind (exit 130 / 143).
  remove_temporaries_on_interrupt();
  std::vector<std::string> args(argv + 1, argv + argc);
  try {
    if (args.empty()) {
      std::cerr << kUsage;
      return 2;
    }
    const std::string command = args.front();
    if (command == "-h" || command == "--help" || command == "help") return std::cout << kUsage, 0;
    if (command == "--version")
      return std::cout << "twosq " << TWOSQ_SDK_VERSION << " (plugin ABI " << TWOSQ_ABI_VERSION << ")\n", 0;
    const std::vector<std::string> rest(args.begin() + 1, args.end());
    if (command == "run") return cmd_run(rest);
    if (command == "validate") return cmd_validate(rest);
    if (command == "plugins") return cmd_plugins(rest);
    if (command == "cache") return cmd_cache(rest);
    if (command == "grid") return cli::cmd_grid(rest);
    if (command == "view") return cli::cmd_view(rest);
    throw UsageError("twosq: unknown command '" + command + "'" +
                     did_you_mean(command, {"run", "validate", "plugins", "grid", "cache", "view"}) +
                     " (see twosq --help)");
  } catch (const UsageError& e) {
    std::cerr << e.what() << "\n";
    return 2;
  } catch (const core::GridRefused& e) {
    std::cerr << e.what() << "\n";
    return 2;
  } catch (const ConfigError& e) {
    std::cerr << "twosq: config error: " << e.what() << "\n";
    return 2;
  } catch (const InputError& e) {
    std::cerr << "twosq: input error: " << e.what() << "\n";
    return 2;
  } catch (const PluginError& e) {
    std::cerr << "twosq: plugin error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "twosq: run failed: " << e.what() << "\n";
    return 1;
  }
}
