#include "twosq/core/config.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <unordered_map>

#include "twosq/error.hpp"
#include "twosq/io.hpp"
#include "twosq/yaml.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

constexpr std::uintmax_t kMaxConfigBytes = std::uintmax_t(16) << 20;  // a config file itself

// Re-roots the paths of a subtree (after merging or overriding, paths must match positions).
void set_paths(ConfigNode& node, const std::string& path) {
  node.path = path;
  for (std::size_t i = 0; i < node.items.size(); ++i) set_paths(node.items[i], path + "[" + std::to_string(i) + "]");
  for (auto& [k, v] : node.entries) set_paths(v, join_path(path, k));
}

void merge_into(ConfigNode& base, ConfigNode child) {
  if (base.is_map() && child.is_map()) {
    for (auto& [key, value] : child.entries) {
      if (ConfigNode* existing = base.find(key))
        merge_into(*existing, std::move(value));
      else
        base.entries.emplace_back(key, std::move(value));
    }
    base.mark = child.mark;
    return;
  }
  const Mark key_mark = base.key_mark;
  base = std::move(child);
  if (!base.key_mark.known()) base.key_mark = key_mark;
}

ConfigNode load_recursive(const fs::path& path, std::vector<fs::path>& stack) {
  ConfigNode root = parse_yaml_file(path);
  const ConfigNode* base = root.is_map() ? root.find("base") : nullptr;
  if (!base) return root;
  if (!base->is_scalar() || base->scalar.empty())
    throw ConfigError(base->mark, "base", "expected the path of a base config file, got " + base->describe());
  fs::path base_path = fs::path(base->scalar);
  if (base_path.is_relative()) base_path = path.parent_path() / base_path;
  base_path = base_path.lexically_normal();
  if (!is_regular(base_path)) {
    const std::string kind = file_kind(base_path);
    throw ConfigError(base->mark, "base",
                      "base config '" + base_path.string() + "' " +
                          (kind == "missing" ? std::string("not found") : "is " + kind + ", expected a YAML file"));
  }
  const fs::path canonical = fs::canonical(base_path);
  if (std::find(stack.begin(), stack.end(), canonical) != stack.end()) {
    std::string chain;
    for (auto it = std::find(stack.begin(), stack.end(), canonical); it != stack.end(); ++it)
      chain += it->string() + " -> ";
    throw ConfigError(base->mark, "base", "base config cycle: " + chain + canonical.string());
  }
  stack.push_back(canonical);
  ConfigNode merged = load_recursive(base_path, stack);
  stack.pop_back();
  root.erase("base");
  if (!merged.is_map()) return root;
  merge_into(merged, std::move(root));
  set_paths(merged, "");
  return merged;
}

void emit(YAML::Emitter& out, const ConfigNode& node) {
  switch (node.kind) {
    case ConfigNode::Kind::null:
      out << YAML::Null;
      break;
    case ConfigNode::Kind::scalar:
      out << node.scalar;
      break;
    case ConfigNode::Kind::sequence:
      out << YAML::Flow << YAML::BeginSeq;
      for (const auto& item : node.items) emit(out, item);
      out << YAML::EndSeq;
      break;
    case ConfigNode::Kind::map:
      out << YAML::BeginMap;
      for (const auto& [k, v] : node.entries) {
        out << YAML::Key << k << YAML::Value;
        emit(out, v);
      }
      out << YAML::EndMap;
      break;
  }
}

}  // namespace

ConfigNode parse_yaml_file(const fs::path& path) { return read_yaml_map(path, "config file", kMaxConfigBytes); }

ConfigNode load_config(const fs::path& path) {
  std::vector<fs::path> stack;
  if (is_regular(path)) stack.push_back(fs::canonical(path));
  return load_recursive(path, stack);
}

void apply_override(ConfigNode& root, const std::string& assignment) {
  const std::string source = "<--set " + assignment + ">";
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError(Mark{source}, "", "expected an override of the form key.path=value");
  const std::string key_path = assignment.substr(0, eq);
  std::vector<std::string> keys;
  for (std::size_t start = 0;;) {
    const auto dot = key_path.find('.', start);
    keys.push_back(key_path.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (keys.back().empty()) throw ConfigError(Mark{source}, key_path, "empty key in override path");
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  ConfigNode value;
  try {
    value = parse_yaml(assignment.substr(eq + 1), source);
  } catch (const ConfigError& e) {
    const std::string malformed = "malformed YAML: ";
    const std::string& why = e.message();
    throw ConfigError(Mark{source}, key_path,
                      why.rfind(malformed, 0) == 0 ? "malformed YAML value: " + why.substr(malformed.size()) : why);
  }
  set_paths(value, key_path);
  // Command-line values have no line in a file: keep only the source name.
  std::function<void(ConfigNode&)> strip = [&](ConfigNode& n) {
    n.mark = Mark{source};
    n.key_mark = Mark{source};
    for (auto& i : n.items) strip(i);
    for (auto& [k, v] : n.entries) strip(v);
  };
  strip(value);
  set_value(root, key_path, std::move(value));
}

void set_value(ConfigNode& root, const std::string& key_path, ConfigNode value) {
  const Mark source = value.mark;
  std::vector<std::string> keys;
  for (std::size_t start = 0;;) {
    const auto dot = key_path.find('.', start);
    keys.push_back(key_path.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (keys.back().empty()) throw ConfigError(source, key_path, "empty key in the key path '" + key_path + "'");
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  ConfigNode* node = &root;
  std::string path;
  for (std::size_t i = 0; i + 1 < keys.size(); ++i) {
    path = join_path(path, keys[i]);
    ConfigNode* next = node->find(keys[i]);
    if (!next) {
      ConfigNode map;
      map.kind = ConfigNode::Kind::map;
      map.mark = map.key_mark = source;
      map.path = path;
      next = &node->set(keys[i], std::move(map));
    } else if (next->is_null()) {
      next->kind = ConfigNode::Kind::map;
    } else if (!next->is_map()) {
      throw ConfigError(source, path,
                        "cannot set '" + key_path + "': '" + path + "' is " + next->describe() + ", not a map");
    }
    node = next;
  }
  if (!value.key_mark.known()) value.key_mark = source;
  node->set(keys.back(), std::move(value));
  set_paths(root, "");
}

std::string to_yaml(const ConfigNode& node) {
  YAML::Emitter out;
  emit(out, node);
  return std::string(out.c_str()) + "\n";
}

}  // namespace twosq::core
