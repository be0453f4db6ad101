// Config files: YAML parsed once (yaml-cpp) into twosq::ConfigNode with marks, `base:` inheritance and
// `--set a.b.c=value` overrides.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "twosq/config_node.hpp"
#include "twosq/yaml.hpp"

namespace twosq::core {

/// Parses YAML text (twosq/yaml.hpp).
using twosq::parse_yaml;
/// Parses a config file (no inheritance): read_yaml_map of at most 16 MiB. Errors: missing/unreadable file,
/// malformed YAML (line/column), duplicate keys, not a map.
ConfigNode parse_yaml_file(const std::filesystem::path& path);

/// Loads a config file, resolving `base: other.yaml` (relative to the file; maps merge key by key, the
/// child wins; lists and scalars are replaced) recursively, with cycle detection.
ConfigNode load_config(const std::filesystem::path& path);

/// Applies one `a.b.c=value` override (value parsed as YAML, so `[1, 2]` is a list). Missing maps on the
/// way are created. Throws ConfigError for a malformed override.
void apply_override(ConfigNode& root, const std::string& assignment);

/// Sets the value at a dotted key path (`nodes.deform.params.w`), creating missing maps on the way; the value
/// keeps its marks (so a relative path stays relative to the file it was written in). ConfigError (at the
/// value's mark) when a key on the way is not a map or a key is empty.
void set_value(ConfigNode& root, const std::string& key_path, ConfigNode value);

/// Emits a tree as YAML text.
std::string to_yaml(const ConfigNode& node);

}  // namespace twosq::core
