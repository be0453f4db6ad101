// YAML text and files into ConfigNode trees (yaml-cpp), with the limits every document read has.
#include "twosq/yaml.hpp"

#include <yaml-cpp/yaml.h>

#include <unordered_map>

#include "twosq/format.hpp"
#include "twosq/io.hpp"

namespace fs = std::filesystem;

namespace twosq {

namespace {

Mark mark_of(const YAML::Mark& m, const std::string& file) {
  if (m.line < 0) return Mark{file, 0, 0};
  return Mark{file, m.line + 1, m.column + 1};
}

// What one document (a config, a grid, a dataset, a model card) may hold once YAML aliases are expanded: every alias
// repeats what it refers to, so ten levels of ten aliases in 500 bytes would expand to 10^10 nodes (a "billion laughs"
// document).
constexpr std::size_t kMaxNodes = 1'000'000;
constexpr std::size_t kMaxTextBytes = std::size_t(64) << 20;  // keys and scalars, expanded
constexpr std::size_t kMaxDepth = 256;

struct Budget {
  std::size_t nodes = 0, bytes = 0;
  void count(const Mark& mark, const std::string& path, std::size_t text_bytes, std::size_t depth) {
    ++nodes;
    bytes += text_bytes;
    if (nodes > kMaxNodes)
      throw ConfigError(mark, path,
                        "the document expands to more than " + std::to_string(kMaxNodes) +
                            " values (YAML aliases repeat what they refer to); the limit is " +
                            std::to_string(kMaxNodes));
    if (bytes > kMaxTextBytes)
      throw ConfigError(mark, path,
                        "the document expands to more than " + std::to_string(kMaxTextBytes) +
                            " bytes of keys and values (YAML aliases repeat what they refer to); the limit is " +
                            std::to_string(kMaxTextBytes));
    if (depth > kMaxDepth)
      throw ConfigError(mark, path, "the document nests deeper than " + std::to_string(kMaxDepth) + " levels");
  }
};

ConfigNode convert(const YAML::Node& node, const std::string& file, const std::string& path, Budget& budget,
                   std::size_t depth = 0) {
  ConfigNode out;
  out.mark = mark_of(node.Mark(), file);
  out.path = path;
  budget.count(out.mark, path, node.IsScalar() ? node.Scalar().size() : 0, depth);
  switch (node.Type()) {
    case YAML::NodeType::Undefined:
    case YAML::NodeType::Null:
      out.kind = ConfigNode::Kind::null;
      break;
    case YAML::NodeType::Scalar:
      out.kind = ConfigNode::Kind::scalar;
      out.scalar = node.Scalar();
      break;
    case YAML::NodeType::Sequence: {
      out.kind = ConfigNode::Kind::sequence;
      std::size_t i = 0;
      for (const auto& item : node)
        out.items.push_back(convert(item, file, path + "[" + std::to_string(i++) + "]", budget, depth + 1));
      break;
    }
    case YAML::NodeType::Map: {
      out.kind = ConfigNode::Kind::map;
      std::unordered_map<std::string, int> first_line;  // key → line of its first occurrence
      for (const auto& kv : node) {
        const Mark key_mark = mark_of(kv.first.Mark(), file);
        if (!kv.first.IsScalar()) throw ConfigError(key_mark, path, "map keys must be plain scalars");
        const std::string key = kv.first.Scalar();
        const std::string child_path = join_path(path, key);
        budget.count(key_mark, child_path, key.size(), depth + 1);
        if (const auto [it, inserted] = first_line.emplace(key, key_mark.line); !inserted)
          throw ConfigError(key_mark, child_path,
                            "duplicate key '" + key + "' (first given at line " + std::to_string(it->second) + ")");
        ConfigNode child = convert(kv.second, file, child_path, budget, depth + 1);
        // An empty value (`key:`) has no position of its own: yaml-cpp gives it the position of the next
        // token, often lines below. Use the key's (an explicit `~` on the key's line keeps its own).
        if (child.is_null() && (!child.mark.known() || child.mark.line != key_mark.line)) child.mark = key_mark;
        child.key_mark = key_mark;
        out.entries.emplace_back(key, std::move(child));
      }
      break;
    }
  }
  return out;
}

}  // namespace

ConfigNode parse_yaml(const std::string& text, const std::string& file) {
  YAML::Node node;
  try {
    node = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(mark_of(e.mark, file), "", "malformed YAML: " + e.msg);
  }
  Budget budget;
  return convert(node, file, "", budget);
}

ConfigNode read_yaml_map(const fs::path& path, const std::string& what, std::uintmax_t max_bytes) {
  if (!is_regular(path)) {
    const std::string kind = file_kind(path);
    if (kind == "missing") throw ConfigError(Mark{path.string()}, "", what + " not found");
    throw ConfigError(Mark{path.string()}, "", "is " + kind + ", expected a YAML file");
  }
  std::string text;
  try {
    text = read_whole_file(path, what, max_bytes);
  } catch (const InputError& e) {
    const std::string what = e.what();
    throw ConfigError(Mark{path.string()}, "", what.substr(what.find(": ") + 2));  // the path is in the mark
  }
  ConfigNode root = parse_yaml(text, path.string());
  if (root.is_null()) throw ConfigError(Mark{path.string()}, "", what + " is empty");
  if (!root.is_map()) throw ConfigError(root.mark, "", "expected a map at the top level, got " + root.describe());
  return root;
}

void check_keys(const ConfigNode& map, const std::vector<std::string>& accepted, const std::string& noun,
                const std::string& where) {
  for (const auto& [key, value] : map.entries)
    if (std::find(accepted.begin(), accepted.end(), key) == accepted.end())
      throw ConfigError(value.key_mark, value.path,
                        "unknown " + noun + " '" + key + "'" + where + " (accepted: " + join(accepted) + ")" +
                            did_you_mean(key, accepted));
}

const ConfigNode& require_map(const ConfigNode& map, const std::string& key, const std::vector<std::string>& keys) {
  const ConfigNode* node = map.find(key);
  if (!node || node->is_null())
    throw ConfigError(node && node->mark.known() ? node->mark : map.mark, join_path(map.path, key),
                      "missing (a map of " + join(keys) + " is required)");
  if (!node->is_map()) throw ConfigError(node->mark, node->path, "expected a map, got " + node->describe());
  return *node;
}

ConfigNode without_keys(ConfigNode map, const std::vector<std::string>& keys) {
  for (const auto& key : keys) map.erase(key);
  return map;
}

}  // namespace twosq
