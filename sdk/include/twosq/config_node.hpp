// The parsed configuration tree. Core parses YAML once into this tree (yaml-cpp never crosses into a
// plugin); each node keeps the file position it came from and its dotted path for error messages.
#pragma once
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "twosq/error.hpp"

namespace twosq {

struct ConfigEntry;

struct ConfigNode {
  enum class Kind { null, scalar, sequence, map };

  Kind kind = Kind::null;
  std::string scalar;                ///< raw text of a scalar
  std::vector<ConfigNode> items;     ///< sequence elements
  std::vector<ConfigEntry> entries;  ///< map entries, in file order
  Mark mark;                         ///< where the value starts
  Mark key_mark;                     ///< for a map entry: where its key starts
  std::string path;                  ///< e.g. "nodes.match.params.k"

  bool is_null() const { return kind == Kind::null; }
  bool is_scalar() const { return kind == Kind::scalar; }
  bool is_sequence() const { return kind == Kind::sequence; }
  bool is_map() const { return kind == Kind::map; }

  const ConfigNode* find(std::string_view key) const;
  ConfigNode* find(std::string_view key);
  /// Inserts (or replaces) a map entry; the node must be a map or null (becomes a map).
  ConfigNode& set(const std::string& key, ConfigNode value);
  /// Removes a map entry if present.
  void erase(std::string_view key);

  /// Short description for messages: the scalar text, "a map", "a list" or "null".
  std::string describe() const;
};

/// One map entry: its key and value (`first`, `second`, as a pair would name them; a std::pair of a type that
/// is still incomplete is not portable).
struct ConfigEntry {
  std::string first;
  ConfigNode second;
  ConfigEntry(std::string key, ConfigNode value) : first(std::move(key)), second(std::move(value)) {}
};

/// "kind" names as used in messages ("a map", "a list", "a scalar", "null").
std::string_view kind_name(ConfigNode::Kind kind);

/// Joins a YAML path and a key: join_path("nodes", "a") == "nodes.a", join_path("", "a") == "a".
std::string join_path(std::string_view path, std::string_view key);

/// Closest candidate by edit distance (for "did you mean"), or "" if none is close enough.
std::string closest_match(std::string_view word, const std::vector<std::string>& candidates);
/// "; did you mean '<closest_match>'?", or "" when no candidate is close: the tail of every "unknown …" message.
std::string did_you_mean(std::string_view word, const std::vector<std::string>& candidates);

}  // namespace twosq
