#include "twosq/core/registry.hpp"

#include "twosq/config_node.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

void Registry::add(RegisteredType type) {
  if (const RegisteredType* existing = find(type.name)) {
    auto origin = [](const RegisteredType& t) { return t.library.empty() ? t.plugin : t.library.string(); };
    throw PluginError("plugin type '" + type.name + "' is registered twice: by " + origin(*existing) + " and by " +
                      origin(type));
  }
  const std::string name = type.name;
  types_.emplace(name, std::move(type));
}

void Registry::add_in_process(StageType type, std::string origin) {
  RegisteredType r;
  r.kind = type.kind;
  r.name = type.name;
  r.doc = type.doc;
  r.params = type.create()->parameters();
  r.plugin = std::move(origin);
  r.factory = std::move(type.create);
  add(std::move(r));
}

std::string with_article(StageKind kind) {
  const std::string_view text = to_string(kind);
  const bool vowel = std::string_view("aeiou").find(text.front()) != std::string_view::npos;
  return (vowel ? "an " : "a ") + std::string(text);
}

const RegisteredType& Registry::find(StageKind kind, const std::string& name, const Mark& mark,
                                     const std::string& path) const {
  const std::string kind_text(to_string(kind));
  const std::vector<std::string> available = names(kind);
  const std::string list = available.empty() ? std::string("none") : join(available);
  const RegisteredType* type = find(name);
  if (!type)
    throw ConfigError(
        mark, path,
        "unknown " + kind_text + " plugin '" + name + "' (available: " + list + ")" + did_you_mean(name, available));
  if (type->kind != kind)
    throw ConfigError(mark, path,
                      "plugin '" + name + "' is " + with_article(type->kind) + ", not " + with_article(kind) + " (" +
                          kind_text + " plugins: " + list + ")");
  return *type;
}

const RegisteredType* Registry::find(std::string_view name) const {
  auto it = types_.find(name);
  return it == types_.end() ? nullptr : &it->second;
}

std::vector<std::string> Registry::names(StageKind kind) const {
  std::vector<std::string> out;
  for (const auto& [name, t] : types_)
    if (t.kind == kind) out.push_back(name);
  return out;
}

std::vector<const RegisteredType*> Registry::all() const {
  std::vector<const RegisteredType*> out;
  for (StageKind kind : all_stage_kinds())
    for (const auto& [name, t] : types_)
      if (t.kind == kind) out.push_back(&t);
  return out;
}

bool Registry::has_library(const fs::path& canonical) const {
  std::error_code ec;
  for (const auto& [name, t] : types_)
    if (!t.library.empty() && fs::equivalent(t.library, canonical, ec)) return true;
  return false;
}

}  // namespace twosq::core
