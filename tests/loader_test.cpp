// Golden tests of plugin loading with deliberately broken libraries (tests/plugins/*.cpp, each built into
// its own directory): wrong ABI, no entry point, a missing file, two libraries registering one name; the
// TWOSQ_PLUGIN_PATH parsing and the search-path rules; and the registry cache (lazy loading). ctest runs every
// case in a process of its own, so "loaded" means loaded by that case.
#include "twosq/core/loader.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <string>

#include "test_support.hpp"
#include "twosq/core/registry.hpp"
#include "twosq/error.hpp"
#include "twosq/version.hpp"

namespace fs = std::filesystem;
using namespace twosq;

namespace {

template <class F>
std::string plugin_error(F&& f) {
  return twosq::test::error_text<PluginError>(f);
}

/// Sets (or, with nullopt, unsets) TWOSQ_PLUGIN_PATH for the lifetime of the object.
class PluginPathEnv {
 public:
  explicit PluginPathEnv(const std::optional<std::string>& value) {
    if (const char* old = std::getenv("TWOSQ_PLUGIN_PATH")) old_ = old;
    if (value)
      ::setenv("TWOSQ_PLUGIN_PATH", value->c_str(), 1);
    else
      ::unsetenv("TWOSQ_PLUGIN_PATH");
  }
  ~PluginPathEnv() {
    if (old_)
      ::setenv("TWOSQ_PLUGIN_PATH", old_->c_str(), 1);
    else
      ::unsetenv("TWOSQ_PLUGIN_PATH");
  }

 private:
  std::optional<std::string> old_;
};

TEST(Loader, WrongAbiVersion) {
  core::Registry registry;
  EXPECT_EQ(plugin_error([&] { core::load_plugin(TWOSQ_BAD_ABI_LIB, registry); }),
            std::string(TWOSQ_BAD_ABI_LIB) + ": plugin ABI version " + std::to_string(TWOSQ_ABI_VERSION + 1) +
                " does not match this twosq (ABI version " + std::to_string(TWOSQ_ABI_VERSION) +
                ", SDK " TWOSQ_SDK_VERSION "); rebuild the plugin against this SDK");
  EXPECT_TRUE(registry.all().empty());  // (its register function aborts if called)
}

TEST(Loader, NewerSdkMinorVersion) {
  core::Registry registry;
  const std::string newer =
      std::to_string(TWOSQ_SDK_VERSION_MAJOR) + "." + std::to_string(TWOSQ_SDK_VERSION_MINOR + 1) + ".0";
  EXPECT_EQ(plugin_error([&] { core::load_plugin(TWOSQ_NEWER_SDK_LIB, registry); }),
            std::string(TWOSQ_NEWER_SDK_LIB) + ": plugin built against twosquared SDK " + newer +
                ", this twosq's SDK is " TWOSQ_SDK_VERSION
                " (a plugin needs the same major version and a minor one no newer); rebuild the plugin against this "
                "SDK");
  EXPECT_TRUE(registry.all().empty());  // (its register function aborts if called)
}

TEST(Loader, NoEntryPoint) {
  core::Registry registry;
  EXPECT_EQ(
      plugin_error([&] { core::load_plugin(TWOSQ_NO_ENTRY_LIB, registry); }),
      std::string(TWOSQ_NO_ENTRY_LIB) +
          ": not a twosquared plugin: it exports no entry point 'twosq_plugin_info' (define one with TWOSQ_PLUGIN)");
}

TEST(Loader, NonexistentFile) {
  core::Registry registry;
  const fs::path missing = fs::path(TWOSQ_DUP_A_DIR) / "no_such_plugin.so";
  EXPECT_EQ(plugin_error([&] { core::load_plugin(missing, registry); }),
            missing.string() + ": cannot load plugin: no such file");
}

TEST(Loader, DuplicateRegistrationNamesBothLibraries) {
  core::Registry registry;
  EXPECT_EQ(plugin_error([&] {
              core::load_plugins({TWOSQ_DUP_A_DIR, TWOSQ_DUP_B_DIR}, registry);
            }),
            "plugin type 'duplicate_type' is registered twice: by " + std::string(TWOSQ_DUP_A_LIB) + " and by " +
                std::string(TWOSQ_DUP_B_LIB));
}

TEST(Loader, LoadsEveryLibraryOfADirectoryAndTagsItsTypes) {
  core::Registry registry;
  core::load_plugins({TWOSQ_DUP_A_DIR}, registry);
  const core::RegisteredType* t = registry.find("duplicate_type");
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->kind, StageKind::generator);
  EXPECT_EQ(t->plugin, "dup_a");
  EXPECT_EQ(t->plugin_version, "0.0.1");
  EXPECT_EQ(t->library, fs::path(TWOSQ_DUP_A_LIB));
  EXPECT_EQ(t->create()->kind(), StageKind::generator);
}

TEST(Loader, SkipsMissingSearchPathEntries) {
  core::Registry registry;
  EXPECT_NO_THROW(core::load_plugins({"/nonexistent/twosq/plugins", TWOSQ_DUP_A_DIR}, registry));
  EXPECT_NE(registry.find("duplicate_type"), nullptr);
}

TEST(Loader, LoadsTheSameFileOnlyOnce) {
  const fs::path dir = fs::temp_directory_path() / ("twosq_loader_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::create_symlink(TWOSQ_DUP_A_LIB, dir / "alias.so");  // the same file under another name
  core::Registry registry;
  // Registering dup_a's type twice would throw "registered twice".
  EXPECT_NO_THROW(core::load_plugins({TWOSQ_DUP_A_DIR, TWOSQ_DUP_A_LIB, dir, TWOSQ_DUP_A_DIR}, registry));
  EXPECT_EQ(registry.all().size(), 1u);
  fs::remove_all(dir);
}

TEST(Loader, EveryRegistryGetsTheTypesOfAnAlreadyLoadedLibrary) {
  core::Registry first, second;
  core::load_plugin(TWOSQ_DUP_A_LIB, first);
  core::load_plugin(TWOSQ_DUP_A_LIB, second);
  EXPECT_NE(first.find("duplicate_type"), nullptr);
  EXPECT_NE(second.find("duplicate_type"), nullptr);
}

TEST(Loader, BuiltInPluginsAreFoundBesideTheLibraries) {
  const PluginPathEnv env(std::nullopt);
  const auto path = core::plugin_search_path();
  ASSERT_EQ(path.size(), 1u);
  EXPECT_EQ(path[0].filename(), "plugins");
  EXPECT_EQ(path[0].parent_path().filename(), "twosquared");
  core::Registry registry;
  core::load_plugins(path, registry);
  for (const char* name : {"mesh_file", "ply_sequence", "obj_sequence", "correspondence_file", "linear_interpolation"})
    EXPECT_NE(registry.find(name), nullptr) << name;
}

TEST(Loader, PluginPathEnvironmentIsColonSeparatedAndSkipsEmptyEntries) {
  const PluginPathEnv env(std::string("/a/b::/c:"));
  const auto path = core::plugin_search_path();
  ASSERT_EQ(path.size(), 3u);
  EXPECT_EQ(path[1], fs::path("/a/b"));
  EXPECT_EQ(path[2], fs::path("/c"));
}

// ---- the registry cache ---------------------------------------------------------------------------------

/// A scratch folder with a cache file path and a plugin folder.
struct CacheDir {
  fs::path dir = twosq::test::scratch_dir("loader");
  fs::path cache = dir / "registry.json";
  fs::path plugins = dir / "plugins";
  CacheDir() { fs::create_directories(plugins); }
  ~CacheDir() { fs::remove_all(dir); }
  /// Runs `twosq plugins` in another process with this cache and plugin path (it writes the cache).
  void describe_in_another_process(const std::string& plugin_path) const {
    const std::string command = "TWOSQ_REGISTRY_CACHE='" + cache.string() + "' TWOSQ_PLUGIN_PATH='" + plugin_path +
                                "' '" TWOSQ_EXE "' plugins > /dev/null";
    ASSERT_EQ(std::system(command.c_str()), 0) << command;
  }
};

TEST(RegistryCache, TypesComeFromTheCacheWithoutLoadingTheirLibraries) {
  const CacheDir d;
  const fs::path library = d.plugins / "a.so";
  fs::copy_file(TWOSQ_DUP_A_LIB, library);
  d.describe_in_another_process(d.plugins.string());
  ASSERT_TRUE(fs::exists(d.cache));
  core::Registry registry;
  core::load_plugins({d.plugins}, registry, d.cache);
  const core::RegisteredType* t = registry.find("duplicate_type");
  ASSERT_NE(t, nullptr);
  EXPECT_EQ(t->doc, "a triangle (from dup_a)");
  EXPECT_EQ(t->plugin, "dup_a");
  EXPECT_FALSE(core::is_loaded(library)) << "described from the cache";
  EXPECT_EQ(t->create()->kind(), StageKind::generator);
  EXPECT_TRUE(core::is_loaded(library)) << "loaded once a stage of it was created";
}

TEST(RegistryCache, AChangedLibraryIsDescribedAnew) {
  const CacheDir d;
  const fs::path library = d.plugins / "a.so";
  fs::copy_file(TWOSQ_DUP_A_LIB, library);
  d.describe_in_another_process(d.plugins.string());
  fs::remove(library);
  fs::copy_file(TWOSQ_DUP_B_LIB, library);  // same path, other contents (size, inode, mtime)
  core::Registry registry;
  core::load_plugins({d.plugins}, registry, d.cache);
  ASSERT_NE(registry.find("duplicate_type"), nullptr);
  EXPECT_EQ(registry.find("duplicate_type")->doc, "a triangle (from dup_b)");
  EXPECT_TRUE(core::is_loaded(library));  // described by loading it
}

TEST(RegistryCache, ADamagedCacheIsIgnoredAndRewritten) {
  const CacheDir d;
  std::ofstream(d.cache) << "{ not json";
  core::Registry registry;
  core::load_plugins({TWOSQ_DUP_A_DIR}, registry, d.cache);
  EXPECT_NE(registry.find("duplicate_type"), nullptr);
  std::ifstream in(d.cache);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"duplicate_type\""), std::string::npos) << text;
}

TEST(RegistryCache, AGraphLoadsOnlyTheLibrariesItUses) {
  const PluginPathEnv env(std::nullopt);
  const CacheDir d;
  d.describe_in_another_process("");
  core::Registry registry;
  const auto path = core::plugin_search_path();
  core::load_plugins(path, registry, d.cache);
  const fs::path plugins = path[0];
  for (const char* library : {"twosq_mesh_file.so", "twosq_pcl_descriptors.so", "twosq_velocity_mlp.so"})
    EXPECT_FALSE(core::is_loaded(plugins / library)) << library;
  registry.find("mesh_file")->create();
  EXPECT_TRUE(core::is_loaded(plugins / "twosq_mesh_file.so"));
  EXPECT_FALSE(core::is_loaded(plugins / "twosq_velocity_mlp.so"));
  EXPECT_FALSE(core::is_loaded(plugins / "twosq_pcl_descriptors.so"));
}

TEST(RegistryCache, LocationFromTheEnvironment) {
  ::setenv("TWOSQ_REGISTRY_CACHE", "/x/cache.json", 1);
  EXPECT_EQ(core::registry_cache_path(), fs::path("/x/cache.json"));
  ::setenv("TWOSQ_REGISTRY_CACHE", "", 1);
  EXPECT_EQ(core::registry_cache_path(), std::nullopt);  // empty: no cache
  ::unsetenv("TWOSQ_REGISTRY_CACHE");
  ::setenv("XDG_CACHE_HOME", "/xdg", 1);
  const auto path = core::registry_cache_path();
  ASSERT_TRUE(path.has_value());
  EXPECT_EQ(path->parent_path(), fs::path("/xdg/twosquared"));
  const std::string name = path->filename().string();  // registry-abi<N>-<16 hex digits>.json
  const std::string prefix = "registry-abi" + std::to_string(TWOSQ_ABI_VERSION) + "-";
  EXPECT_EQ(name.rfind(prefix, 0), 0u) << name;
  EXPECT_EQ(name.size(), prefix.size() + 16 + 5) << name;
  ::unsetenv("XDG_CACHE_HOME");
  ::setenv("HOME", "/home/someone", 1);
  EXPECT_EQ(core::registry_cache_path()->parent_path(), fs::path("/home/someone/.cache/twosquared"));
}

TEST(Loader, EmptyPluginPathEnvironmentAddsNothing) {
  const PluginPathEnv env(std::string(""));
  EXPECT_EQ(core::plugin_search_path().size(), 1u);
}

}  // namespace
