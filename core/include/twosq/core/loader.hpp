// Plugin discovery and loading (Boost.DLL). The handshake: a library must export `twosq_plugin_info`
// (TWOSQ_PLUGIN); its abi_version is checked before anything else is read or called. Loaded libraries are
// never unloaded.
//
// Discovery is lazy, as GStreamer's registry is: what a library provides (its types, their kinds, docs and
// parameter specs, its name and version) is described once, by loading it, and kept in a registry cache
// keyed by the file's path, size, modification time and inode. While the file is unchanged, `twosq plugins`,
// `twosq validate` and the testing harness read the cache and load only the libraries whose types a graph
// creates. The cache is also stamped with the twosquared libraries of this process, so a rebuilt SDK or
// core describes every plugin anew.
#pragma once
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "twosq/core/registry.hpp"

namespace twosq::core {

/// Directories (or single library files) searched for plugins, in order: the plugin directory beside
/// the twosq libraries (lib/twosquared/plugins in the build tree or the install prefix, whichever this
/// twosq runs from), then each entry of TWOSQ_PLUGIN_PATH (':'-separated).
std::vector<std::filesystem::path> plugin_search_path();

/// The twosq command of this installation (build tree or install prefix): the bindir beside the libdir that holds
/// libtwosq_core. May not exist (a build without the CLI target built).
std::filesystem::path twosq_executable();
/// The registry cache file: $TWOSQ_REGISTRY_CACHE when set (empty: no cache), else
/// $XDG_CACHE_HOME/twosquared/registry-abi<N>-<H>.json, else $HOME/.cache/twosquared/registry-abi<N>-<H>.json
/// (<H>: a hash of where this twosquared's libraries are, one file per build tree or install prefix); nullopt
/// when there is none of these (every library is then described on each start).
std::optional<std::filesystem::path> registry_cache_path();

/// Describes one plugin library now (loading it) and registers its types. Throws PluginError for a library
/// that cannot be opened, has no entry point, was built for another ABI, or registers a name already taken.
void load_plugin(const std::filesystem::path& library, Registry& registry);

/// Where load_plugins reports what it skipped.
using Warn = std::function<void(const std::string&)>;

/// Registers the types of every `*.so` in the given directories (sorted by name) and of the given library
/// files, from the registry cache where a library is unchanged (described and cached otherwise). Before a
/// library is loaded its ELF headers are checked (a truncated file would fault inside dlopen), then its entry
/// point (a PluginInfo object, not null, not smaller). A bad library found in a directory, and a search path
/// entry that is missing or not a directory, are skipped with a warning; a bad library named on the path is a
/// PluginError, as are two libraries registering one name. The same file reached twice is registered once.
void load_plugins(const std::vector<std::filesystem::path>& search_path, Registry& registry,
                  const std::optional<std::filesystem::path>& cache = registry_cache_path(), const Warn& warn = {});

/// Whether the library at this canonical path is loaded into the process (tests of the lazy loading).
bool is_loaded(const std::filesystem::path& library);

}  // namespace twosq::core
