// The stage types that plugin libraries provide, by name, known without loading the libraries: each type's
// kind, doc, parameter specs and origin come from the registry cache (twosq/core/loader.hpp) or from
// describing its library once. A library is loaded only when one of its types is created.
#pragma once
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "twosq/error.hpp"
#include "twosq/params.hpp"
#include "twosq/plugin.hpp"

namespace twosq::core {

struct RegisteredType {
  StageKind kind = StageKind::generator;
  std::string name;
  std::string doc;
  ParamSpecs params;              ///< the parameters the type declares
  std::filesystem::path library;  ///< the plugin library that registers it (empty for an in-process type)
  std::string plugin;             ///< PluginInfo::name of that library
  std::string plugin_version;

  /// A new stage of this type (unconfigured), loading its library first if it is not loaded yet. Throws
  /// PluginError when the library cannot be loaded or no longer registers the type.
  std::unique_ptr<Stage> create() const;

  /// In-process types only: their factory (a library type is created through its loaded library).
  std::function<std::unique_ptr<Stage>()> factory;
};

/// "a matcher", "an exporter": a stage kind with its article, as messages name it.
std::string with_article(StageKind kind);

class Registry {
 public:
  /// Adds a type; throws PluginError if the name is taken (naming both libraries).
  void add(RegisteredType type);
  /// Adds a type implemented in this process (tests, programs embedding twosq): its specs are read from a
  /// stage the factory creates.
  void add_in_process(StageType type, std::string origin);
  /// The type with this name (any kind), or null.
  const RegisteredType* find(std::string_view name) const;
  /// The type `name` of stage kind `kind`, or a ConfigError at `mark` / `path` naming the types of that kind: an
  /// unknown name (with a did-you-mean) or a type of another kind. What a graph's `plugin:` and a Python call check.
  const RegisteredType& find(StageKind kind, const std::string& name, const Mark& mark, const std::string& path) const;
  /// Names of all types of one kind, sorted.
  std::vector<std::string> names(StageKind kind) const;
  /// All types, sorted by kind then name.
  std::vector<const RegisteredType*> all() const;
  /// True if some type comes from this library (canonical path).
  bool has_library(const std::filesystem::path& canonical) const;

 private:
  std::map<std::string, RegisteredType, std::less<>> types_;
};

}  // namespace twosq::core
