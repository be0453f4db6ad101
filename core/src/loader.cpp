#include "twosq/core/loader.hpp"

#include <algorithm>
#include <boost/dll/runtime_symbol_info.hpp>
#include <boost/dll/shared_library.hpp>
#include <cstdlib>
#include <map>

#include "twosq/error.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

// Loaded libraries live for the whole process: plugin objects, their vtables and their std::function
// factories point into them. Deliberately never destroyed.
std::vector<boost::dll::shared_library>& loaded_libraries() {
  static auto* libraries = new std::vector<boost::dll::shared_library>();
  return *libraries;
}

// The handshake of every library opened so far, by canonical path. A library is opened once per process;
// each Registry it is loaded into still gets its types.
std::map<fs::path, const PluginInfo*>& loaded_plugins() {
  static auto* plugins = new std::map<fs::path, const PluginInfo*>();
  return *plugins;
}

bool registered_from(const Registry& registry, const fs::path& canonical) {
  std::error_code ec;
  for (const RegisteredType* t : registry.all())
    if (fs::equivalent(t->library, canonical, ec)) return true;
  return false;
}

class TaggingRegistrar final : public Registrar {
 public:
  TaggingRegistrar(Registry& registry, fs::path library, const PluginInfo& info)
      : registry_(registry), library_(std::move(library)), info_(info) {}
  void add_type(StageType type) override {
    registry_.add(RegisteredType{std::move(type), library_, info_.name, info_.version});
  }

 private:
  Registry& registry_;
  fs::path library_;
  const PluginInfo& info_;
};

}  // namespace

std::vector<fs::path> plugin_search_path() {
  std::vector<fs::path> path;
  // This function lives in libtwosq_core, which sits in <prefix>/lib (build tree or install prefix).
  path.push_back(boost::dll::this_line_location().parent_path() / "twosquared" / "plugins");
  if (const char* env = std::getenv("TWOSQ_PLUGIN_PATH")) {
    std::string_view rest(env);
    while (!rest.empty()) {
      const auto colon = rest.find(':');
      const std::string_view entry = rest.substr(0, colon);
      if (!entry.empty()) path.emplace_back(std::string(entry));
      if (colon == std::string_view::npos) break;
      rest.remove_prefix(colon + 1);
    }
  }
  return path;
}

void load_plugin(const fs::path& library, Registry& registry) {
  std::error_code ec;
  const fs::path canonical = fs::canonical(library, ec);
  if (ec) throw PluginError(library.string() + ": cannot load plugin: no such file");
  if (auto it = loaded_plugins().find(canonical); it != loaded_plugins().end()) {
    if (registered_from(registry, canonical)) return;  // the same file reached twice
    TaggingRegistrar registrar(registry, library, *it->second);
    it->second->register_types(registrar);
    return;
  }
  boost::dll::shared_library lib;
  try {
    lib.load(canonical, boost::dll::load_mode::rtld_now | boost::dll::load_mode::rtld_local);
  } catch (const std::exception& e) {
    throw PluginError(library.string() + ": cannot load plugin: " + e.what());
  }
  if (!lib.has(TWOSQ_PLUGIN_SYMBOL))
    throw PluginError(library.string() + ": not a twosquared plugin: it exports no entry point '" TWOSQ_PLUGIN_SYMBOL
                                         "' (define one with TWOSQ_PLUGIN)");
  const PluginInfo& info = lib.get<const PluginInfo>(TWOSQ_PLUGIN_SYMBOL);
  // abi_version first: nothing else of a foreign layout may be read.
  if (info.abi_version != TWOSQ_ABI_VERSION)
    throw PluginError(library.string() + ": plugin ABI version " + std::to_string(info.abi_version) +
                      " does not match this twosq (ABI version " + std::to_string(TWOSQ_ABI_VERSION) +
                      ", SDK " TWOSQ_SDK_VERSION "); rebuild the plugin against this SDK");
  if (!info.register_types) throw PluginError(library.string() + ": plugin has no register function");
  // Keep the library before registering: even a registration that fails half-way leaves factories
  // that point into it.
  loaded_plugins().emplace(canonical, &info);
  loaded_libraries().push_back(std::move(lib));
  TaggingRegistrar registrar(registry, library, info);
  info.register_types(registrar);
}

void load_plugins(const std::vector<fs::path>& search_path, Registry& registry) {
  for (const auto& entry : search_path) {
    if (fs::is_regular_file(entry)) {
      load_plugin(entry, registry);
      continue;
    }
    if (!fs::is_directory(entry)) continue;
    std::vector<fs::path> libraries;
    for (const auto& f : fs::directory_iterator(entry))
      if (f.is_regular_file() && f.path().extension() == ".so") libraries.push_back(f.path());
    std::sort(libraries.begin(), libraries.end());
    for (const auto& library : libraries) load_plugin(library, registry);
  }
}

}  // namespace twosq::core
