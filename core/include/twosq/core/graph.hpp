// The pipeline graph: nodes with an id, a stage kind, a plugin type, params and named inputs.
// build_graph() validates everything (structure, plugins, inputs, cycles, params) before any stage runs.
#pragma once
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "twosq/config_node.hpp"
#include "twosq/core/registry.hpp"
#include "twosq/params.hpp"
#include "twosq/stage.hpp"

namespace twosq::core {

struct Node {
  std::string id;
  StageKind kind;
  std::string plugin;
  const RegisteredType* type = nullptr;
  std::unique_ptr<Stage> stage;  ///< configured
  std::optional<Params> params;
  std::map<std::string, std::string> inputs;  ///< port -> node id
  Mark mark;
};

/// The `run:` settings of a graph.
struct RunSettings {
  std::uint64_t seed = 0;
  int threads = 0;            ///< 0 in the YAML means all cores; resolved to 1 … max_threads() by build_graph
  int requested_threads = 0;  ///< what the YAML asked for, when build_graph clamped it (else 0)
};

struct Graph {
  std::vector<Node> nodes;  ///< in execution (topological) order
  RunSettings settings;
  ConfigNode config;  ///< the merged config the graph was built from
  /// What the config does that still works but should change (parameters under a former name), one located line
  /// each: `twosq validate` prints them, a run logs them.
  std::vector<std::string> warnings;
  const Node& node(std::string_view id) const;
};

/// A node id: a lower-case letter, then lower-case letters, digits and _ (so also a plain folder name in a run).
bool valid_node_id(const std::string& id);
/// The rule valid_node_id checks, as the messages state it.
inline constexpr const char* kNodeIdRule = "must start with a lower-case letter and contain only a-z, 0-9 and _";

/// Validates a loaded config and builds its graph (stages constructed and configured). Throws ConfigError.
Graph build_graph(const ConfigNode& config, const Registry& registry);

/// The fully resolved config of a graph (every parameter with its value, defaults included) as a tree.
ConfigNode resolved_config(const Graph& graph);

}  // namespace twosq::core
