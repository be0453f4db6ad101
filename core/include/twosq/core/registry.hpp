// Stage types registered by loaded plugin libraries, by kind and name.
#pragma once
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "twosq/plugin.hpp"

namespace twosq::core {

struct RegisteredType {
  StageType type;
  std::filesystem::path library;  ///< the plugin library that registered it
  std::string plugin;             ///< PluginInfo::name of that library
  std::string plugin_version;
};

class Registry {
 public:
  /// Adds a type; throws PluginError if the name is taken (naming both libraries).
  void add(RegisteredType type);
  /// The type with this name (any kind), or null.
  const RegisteredType* find(std::string_view name) const;
  /// Names of all types of one kind, sorted.
  std::vector<std::string> names(StageKind kind) const;
  /// All types, sorted by kind then name.
  std::vector<const RegisteredType*> all() const;

 private:
  std::map<std::string, RegisteredType, std::less<>> types_;
};

}  // namespace twosq::core
