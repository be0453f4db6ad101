// YAML documents as ConfigNode trees: configs, grids, datasets and model cards are all read here, so every
// document has the same marks ("<file>:<line>:<col>"), the same paths and the same limits.
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "twosq/config_node.hpp"

namespace twosq {

/// Parses YAML text; `file` names the source in marks and messages. ConfigError for malformed YAML (its line and
/// column), a key that is not a plain scalar, a duplicate key, and a document that expands (through aliases)
/// beyond 10^6 values, 64 MiB of text or 256 levels.
ConfigNode parse_yaml(const std::string& text, const std::string& file);

/// Reads a YAML file whose top level is a map; `what` names it in messages ("config file", "model card").
/// ConfigError when it is missing, not a regular file, larger than `max_bytes`, empty or not a map, or as
/// parse_yaml.
ConfigNode read_yaml_map(const std::filesystem::path& path, const std::string& what, std::uintmax_t max_bytes);

/// ConfigError at the first key of `map` that is not in `accepted`: "unknown <noun> '<key>'<where> (accepted:
/// …); did you mean '…'?".
void check_keys(const ConfigNode& map, const std::vector<std::string>& accepted, const std::string& noun,
                const std::string& where = "");

/// The map under `key` of `map`. ConfigError at `map` when it is missing ("missing (a map of <keys> is
/// required)"), at the value when it is not a map.
const ConfigNode& require_map(const ConfigNode& map, const std::string& key, const std::vector<std::string>& keys);

/// `map` without the entries `keys` (the sections a reader reads apart from a map's options).
ConfigNode without_keys(ConfigNode map, const std::vector<std::string>& keys);

}  // namespace twosq
