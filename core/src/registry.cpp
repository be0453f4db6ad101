#include "twosq/core/registry.hpp"

#include <algorithm>

#include "twosq/error.hpp"

namespace twosq::core {

void Registry::add(RegisteredType type) {
  if (const RegisteredType* existing = find(type.type.name)) {
    throw PluginError("plugin type '" + type.type.name + "' is registered twice: by " + existing->library.string() +
                      " and by " + type.library.string());
  }
  const std::string name = type.type.name;
  types_.emplace(name, std::move(type));
}

const RegisteredType* Registry::find(std::string_view name) const {
  auto it = types_.find(name);
  return it == types_.end() ? nullptr : &it->second;
}

std::vector<std::string> Registry::names(StageKind kind) const {
  std::vector<std::string> out;
  for (const auto& [name, t] : types_)
    if (t.type.kind == kind) out.push_back(name);
  return out;
}

std::vector<const RegisteredType*> Registry::all() const {
  std::vector<const RegisteredType*> out;
  for (StageKind kind : all_stage_kinds())
    for (const auto& [name, t] : types_)
      if (t.type.kind == kind) out.push_back(&t);
  return out;
}

}  // namespace twosq::core
