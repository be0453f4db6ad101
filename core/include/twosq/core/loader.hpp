// Plugin loading (Boost.DLL). The handshake: the library must export `twosq_plugin` (TWOSQ_PLUGIN); its
// abi_version is checked before anything else is read or called. Libraries are never unloaded.
#pragma once
#include <filesystem>
#include <vector>

#include "twosq/core/registry.hpp"

namespace twosq::core {

/// Directories (or single library files) searched for plugins, in order: the plugin directory beside
/// the twosq libraries (lib/twosquared/plugins in the build tree or the install prefix, whichever this
/// twosq runs from), then each entry of TWOSQ_PLUGIN_PATH (':'-separated).
std::vector<std::filesystem::path> plugin_search_path();

/// Loads one plugin library and registers its types. Throws PluginError for a library that cannot be
/// opened, has no entry point, was built for another ABI, or registers a name already taken.
void load_plugin(const std::filesystem::path& library, Registry& registry);

/// Loads every `*.so` in the given directories (sorted by name) and the given library files. A search
/// path entry that does not exist is skipped. The same file reached twice is loaded once.
void load_plugins(const std::vector<std::filesystem::path>& search_path, Registry& registry);

}  // namespace twosq::core
