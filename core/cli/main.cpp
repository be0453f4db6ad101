// twosq — run, validate and inspect twosquared pipeline graphs.
// Exit codes: 0 ok, 2 config/usage/input error, 1 run failure.
#include <boost/program_options.hpp>
#include <csignal>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>

#include "twosq/core/config.hpp"
#include "twosq/core/graph.hpp"
#include "twosq/core/loader.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/version.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using namespace twosq;

namespace {

const char* kUsage =
    "usage: twosq <command> [options]\n"
    "\n"
    "commands:\n"
    "  run CONFIG [--out DIR] [--set key.path=value]... [--resume|--overwrite]\n"
    "                                                     run a pipeline graph\n"
    "  validate CONFIG [--set key.path=value]...          check a graph without running it\n"
    "  plugins [NAME] [--json]                            list plugin types and their parameters\n"
    "\n"
    "options:\n"
    "  -h, --help       this help (or `twosq <command> --help`)\n"
    "  --version        print the version\n"
    "\n"
    "Plugins are found in the plugin directory beside the twosq libraries and on TWOSQ_PLUGIN_PATH\n"
    "(':'-separated directories or library files); a library is loaded only when a graph uses one of its\n"
    "types. What each library provides is kept in a registry cache (TWOSQ_REGISTRY_CACHE=FILE moves it,\n"
    "TWOSQ_REGISTRY_CACHE= turns it off; default $XDG_CACHE_HOME/twosquared or ~/.cache/twosquared).\n"
    "Exit codes: 0 success, 2 bad config, usage or input, 1 run failure.\n";

struct UsageError : Error {
  using Error::Error;
};

core::Registry load_registry() {
  core::Registry registry;
  core::load_plugins(core::plugin_search_path(), registry, core::registry_cache_path(),
                     [](const std::string& warning) { std::cerr << "twosq: warning: " << warning << "\n"; });
  return registry;
}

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

int cmd_run(const std::vector<std::string>& args) {
  po::options_description options("twosq run CONFIG [options]");
  options.add_options()("config", po::value<std::string>(), "graph config (YAML)")(
      "out,o", po::value<std::string>(), "run directory (default: runs/<config name>)")(
      "set,s", po::value<std::vector<std::string>>()->composing(), "override key.path=value (repeatable)")(
      "resume", "continue the run in --out: completed nodes keep their outputs (the config must be unchanged)")(
      "overwrite", "replace a run already in --out");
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

  core::Registry registry = load_registry();
  core::Graph graph = core::build_graph(load_with_overrides(config, overrides), registry);
  const auto existing = vm.count("resume")      ? core::ExistingRun::resume
                        : vm.count("overwrite") ? core::ExistingRun::overwrite
                                                : core::ExistingRun::refuse;
  const auto report = core::run_graph(graph, {out, overrides, &std::cout, existing});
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
  std::cout << config.string() << ": ok, " << graph.nodes.size() << " nodes in order:";
  for (const auto& n : graph.nodes) std::cout << " " << n.id;
  std::cout << "\n";
  return 0;
}

nlohmann::json describe(const core::RegisteredType& t) {
  nlohmann::json params = nlohmann::json::array();
  for (const auto& spec : t.params.specs()) {
    nlohmann::json p = {
        {"name", spec.name}, {"type", to_string(spec.type)}, {"doc", spec.doc}, {"required", spec.required()}};
    if (spec.default_value) p["default"] = format_value(*spec.default_value);
    if (!spec.constraint().empty()) p["constraint"] = spec.constraint();
    if (!spec.choices.empty()) p["choices"] = spec.choices;
    params.push_back(p);
  }
  return {{"name", t.name},     {"kind", to_string(t.kind)},   {"doc", t.doc},
          {"plugin", t.plugin}, {"version", t.plugin_version}, {"library", t.library.string()},
          {"params", params}};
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
      const std::string guess = closest_match(name, all);
      throw UsageError("twosq plugins: no plugin type '" + name + "'" +
                       (guess.empty() ? std::string() : "; did you mean '" + guess + "'?"));
    }
    types = {t};
  }
  if (vm.count("json")) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto* t : types) out.push_back(describe(*t));
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  for (const auto* t : types) {
    const auto d = describe(*t);
    std::cout << to_string(t->kind) << " " << t->name << " — " << t->doc << "\n"
              << "  from " << t->plugin << " " << t->plugin_version << " (" << t->library.string() << ")\n";
    for (const auto& p : d["params"]) {
      std::cout << "  " << p["name"].get<std::string>() << " (" << p["type"].get<std::string>();
      if (p.contains("default"))
        std::cout << ", default " << p["default"].get<std::string>();
      else
        std::cout << ", required";
      if (p.contains("constraint")) std::cout << ", " << p["constraint"].get<std::string>();
      std::cout << "): " << p["doc"].get<std::string>() << "\n";
    }
  }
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
    const std::string guess = closest_match(command, {"run", "validate", "plugins"});
    throw UsageError("twosq: unknown command '" + command + "'" +
                     (guess.empty() ? std::string() : "; did you mean '" + guess + "'?") + " (see twosq --help)");
  } catch (const UsageError& e) {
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
