// What core does with each stage kind, as one table (rules(kind)): its input ports (the SDK's), which optional
// inputs a configured stage needs, how it is called on its inputs, the file its output is kept in, and how a
// resumed run and the node cache treat it. build_graph and the runner ask the table instead of switching on the
// kind; a new stage kind is its interface in the SDK and a row here. Internal to core.
#pragma once
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <variant>
#include <vector>

#include "twosq/core/graph.hpp"
#include "twosq/core/runner.hpp"
#include "twosq/stage.hpp"
#include "twosq/types.hpp"

namespace twosq::core::kinds {

/// What a node hands to the nodes after it.
using Output =
    std::variant<std::monostate, Mesh, Features, Correspondences, std::shared_ptr<const Deformation>, Evaluation>;
using Outputs = std::map<std::string, Output>;

/// What a resumed run does with a node a previous run completed from the same inputs.
enum class Resume {
  recompute,  ///< runs it again (deterministic under the same seed)
  read_back,  ///< reads its output back from its file
  skip,       ///< nothing to hand on (its files are in its folder)
};

struct KindRules {
  StageKind kind;
  const std::vector<Port>& ports;  ///< input_ports(kind)
  /// The file store() writes a node's output to, in its folder and in a node cache entry ("" for none).
  const char* file;
  Resume resume;
  bool cacheable;  ///< the node cache keeps it (an output with a file form that costs more than reading it)
  /// Its output is part of its own key and every key downstream (a generator's mesh): it always runs.
  bool keyed_by_output;
  /// Whether the configured stage of `node` needs the optional input `port` connected.
  bool (*needs)(const Node& node, const Port& port);
  /// Calls the node's stage on its inputs.
  Output (*run)(Node& node, const Graph& graph, const Outputs& outputs, Context& context, NodeReport& report);
  /// Writes an output to `file` (kinds with a file).
  void (*write)(const std::filesystem::path& file, const Output& output);
  /// Reads an output back from `file` (read_back kinds); `descriptor` names a descriptor's features.
  Output (*read)(const std::filesystem::path& file, std::string descriptor);
};

const KindRules& rules(StageKind kind);

}  // namespace twosq::core::kinds
