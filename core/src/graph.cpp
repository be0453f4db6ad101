#include "twosq/core/graph.hpp"

#include <algorithm>
#include <functional>
#include <thread>

#include "stage_kinds.hpp"
#include "twosq/error.hpp"
#include "twosq/format.hpp"
#include "twosq/options.hpp"
#include "twosq/resources.hpp"
#include "twosq/yaml.hpp"

namespace twosq::core {

const Node& Graph::node(std::string_view id) const {
  for (const auto& n : nodes)
    if (n.id == id) return n;
  throw Error("no node '" + std::string(id) + "'");
}

namespace {

std::string suggestion(const std::string& word, const std::vector<std::string>& candidates) {
  return did_you_mean(word, candidates);
}

// `noun` names the key ("top-level key", "key"), `where` the map it is in (" in node 'a'", or "").
// Where a key missing from `map` should be reported: at the map's own key when it has one.
const Mark& missing_key_mark(const ConfigNode& map) { return map.key_mark.known() ? map.key_mark : map.mark; }

const ConfigNode& require_scalar(const ConfigNode& map, const std::string& key, const std::string& what) {
  const ConfigNode* v = map.find(key);
  if (!v) throw ConfigError(missing_key_mark(map), join_path(map.path, key), "missing '" + key + "' (" + what + ")");
  if (!v->is_scalar() || v->scalar.empty())
    throw ConfigError(v->mark, v->path, "expected " + what + ", got " + v->describe());
  return *v;
}

const BoundOptions<RunSettings>& run_options() {
  static const BoundOptions<RunSettings> bound([](OptionSpecs<RunSettings>& s) {
    s.integer("seed", &RunSettings::seed, "seed for every random choice of every stage").at_least(0);
    s.integer("threads", &RunSettings::threads, "worker threads per stage (0: all cores)").at_least(0);
  });
  return bound;
}

// Raw node declarations before plugins are involved.
struct Declaration {
  std::string id;
  const ConfigNode* node;
  std::map<std::string, std::pair<std::string, const ConfigNode*>> inputs;  // port -> (id, value node)
};

/// 1. The structure of every node and its input references (to nodes that exist).
std::vector<Declaration> declarations(const ConfigNode& nodes) {
  std::vector<Declaration> decls;
  std::vector<std::string> ids;
  for (const auto& [id, node] : nodes.entries) ids.push_back(id);
  for (const auto& [id, node] : nodes.entries) {
    if (!valid_node_id(id)) throw ConfigError(node.key_mark, node.path, "node id '" + id + "' " + kNodeIdRule);
    if (!node.is_map()) throw ConfigError(node.mark, node.path, "expected a node (a map), got " + node.describe());
    check_keys(node, {"stage", "plugin", "params", "inputs"}, "key", " in node '" + id + "'");
    Declaration d{id, &node, {}};
    if (const ConfigNode* inputs = node.find("inputs")) {
      if (!inputs->is_null() && !inputs->is_map())
        throw ConfigError(inputs->mark, inputs->path,
                          "expected a map from input name to node id, got " + inputs->describe());
      for (const auto& [port, ref] : inputs->entries) {
        if (!ref.is_scalar() || ref.scalar.empty())
          throw ConfigError(ref.mark, ref.path, "expected a node id, got " + ref.describe());
        if (!nodes.find(ref.scalar)) {
          std::vector<std::string> others;
          for (const auto& other : ids)
            if (other != id) others.push_back(other);
          throw ConfigError(
              ref.mark, ref.path,
              "input '" + port + "' refers to unknown node '" + ref.scalar + "'" + suggestion(ref.scalar, others));
        }
        d.inputs[port] = {ref.scalar, &ref};
      }
    }
    decls.push_back(std::move(d));
  }
  return decls;
}

/// 2. Refuses a cycle (depth-first search, reporting the first one found as a chain of ids); `index`: id → position.
void refuse_cycles(const std::vector<Declaration>& decls, const std::map<std::string, std::size_t>& index) {
  std::vector<int> state(decls.size(), 0);  // 0 new, 1 on stack, 2 done
  std::vector<std::string> stack;
  std::function<void(std::size_t)> visit = [&](std::size_t i) {
    state[i] = 1;
    stack.push_back(decls[i].id);
    for (const auto& [port, ref] : decls[i].inputs) {
      const std::size_t j = index.at(ref.first);
      if (state[j] == 1) {
        auto start = std::find(stack.begin(), stack.end(), ref.first);
        std::string cycle;
        for (auto it = start; it != stack.end(); ++it) cycle += *it + " -> ";
        cycle += ref.first;
        throw ConfigError(ref.second->mark, ref.second->path, "the graph has a cycle: " + cycle);
      }
      if (state[j] == 0) visit(j);
    }
    stack.pop_back();
    state[i] = 2;
  };
  for (std::size_t i = 0; i < decls.size(); ++i)
    if (state[i] == 0) visit(i);
}

/// The execution order: repeatedly the first node in declaration order whose inputs are all placed.
std::vector<std::size_t> execution_order(const std::vector<Declaration>& decls,
                                         const std::map<std::string, std::size_t>& index) {
  std::vector<std::size_t> order;
  std::vector<bool> placed(decls.size(), false);
  while (order.size() < decls.size()) {
    for (std::size_t i = 0; i < decls.size(); ++i) {
      if (placed[i]) continue;
      const bool ready = std::all_of(decls[i].inputs.begin(), decls[i].inputs.end(),
                                     [&](const auto& in) { return placed[index.at(in.second.first)]; });
      if (ready) {
        placed[i] = true;
        order.push_back(i);
        break;
      }
    }
  }
  return order;
}

/// 3. The stage kind of every node.
std::vector<StageKind> stage_kinds(const std::vector<Declaration>& decls) {
  std::vector<std::string> kind_names;
  for (StageKind k : all_stage_kinds()) kind_names.emplace_back(to_string(k));
  std::vector<StageKind> kinds(decls.size());
  for (std::size_t i = 0; i < decls.size(); ++i) {
    const ConfigNode& stage = require_scalar(*decls[i].node, "stage", "a stage kind: " + join(kind_names));
    auto kind = enum_from_string<StageKind>(stage.scalar);
    if (!kind)
      throw ConfigError(stage.mark, stage.path,
                        "unknown stage '" + stage.scalar + "' (accepted: " + join(kind_names) + ")" +
                            suggestion(stage.scalar, kind_names));
    kinds[i] = *kind;
  }
  return kinds;
}

/// 4. Node i of the declarations, built: its plugin type, inputs (checked against its kind's ports), parameters and
/// configured stage, and the inputs the configured stage needs. Warnings of its parameters go into `warnings`.
Node build_node(std::size_t i, const std::vector<Declaration>& decls, const std::vector<StageKind>& kinds,
                const std::map<std::string, std::size_t>& index, const Registry& registry,
                std::vector<std::string>& warnings) {
  const Declaration& d = decls[i];
  const ConfigNode& cfg = *d.node;
  Node node;
  node.id = d.id;
  node.kind = kinds[i];
  node.mark = cfg.key_mark;
  const ConfigNode& plugin = require_scalar(cfg, "plugin", with_article(node.kind) + " plugin type");
  node.type = &registry.find(node.kind, plugin.scalar, plugin.mark, plugin.path);
  node.plugin = plugin.scalar;

  const std::vector<Port>& accepted = kinds::rules(node.kind).ports;
  std::vector<std::string> port_names;
  for (const auto& p : accepted) port_names.emplace_back(p.name);
  for (const auto& [port, ref] : d.inputs) {
    const std::string& name = port;  // (clang 14 cannot capture a structured binding)
    auto p = std::find_if(accepted.begin(), accepted.end(), [&](const Port& x) { return x.name == name; });
    if (p == accepted.end())
      throw ConfigError(
          ref.second->key_mark, ref.second->path,
          "unknown input '" + port + "' of " + with_article(node.kind) +
              (port_names.empty() ? std::string(" (it takes no inputs)") : " (accepted: " + join(port_names) + ")") +
              suggestion(port, port_names));
    const StageKind from = kinds[index.at(ref.first)];
    if (from != p->from)
      throw ConfigError(ref.second->mark, ref.second->path,
                        "input '" + port + "' must be " + with_article(p->from) + " node, but '" + ref.first + "' is " +
                            with_article(from));
    node.inputs[port] = ref.first;
  }

  node.stage = node.type->create();
  if (!node.stage || node.stage->kind() != node.kind)
    throw PluginError("plugin type '" + node.plugin + "' from " + node.type->library.string() +
                      " created no stage or one of the wrong kind");
  node.params.emplace(node.stage->parameters(), cfg.find("params"), join_path(cfg.path, "params"), node.plugin);
  warnings.insert(warnings.end(), node.params->warnings().begin(), node.params->warnings().end());
  node.stage->configure(*node.params);
  // Inputs the configured stage needs: the required ports and the optional ones its kind's rules ask for.
  const kinds::KindRules& rules = kinds::rules(node.kind);
  auto needs = [&](const Port& p) { return p.required || rules.needs(node, p); };
  for (const auto& p : accepted)
    if (needs(p) && !node.inputs.count(std::string(p.name))) {
      const ConfigNode* inputs = cfg.find("inputs");
      throw ConfigError(inputs ? missing_key_mark(*inputs) : missing_key_mark(cfg), join_path(cfg.path, "inputs"),
                        "missing input '" + std::string(p.name) + "' (" + with_article(p.from) +
                            " node: " + std::string(p.doc) + ") of " + node.plugin);
    }
  // A matcher's features must describe the meshes it matches.
  for (const char* side : {"source", "target"}) {
    auto f = node.inputs.find(std::string(side) + "_features");
    if (f == node.inputs.end()) continue;
    const Declaration& fd = decls[index.at(f->second)];
    const std::string described = fd.inputs.count("mesh") ? fd.inputs.at("mesh").first : "";
    if (described != node.inputs.at(side)) {
      const ConfigNode* ref = d.inputs.at(f->first).second;
      throw ConfigError(ref->mark, ref->path,
                        "'" + f->second + "' describes mesh '" + described + "', but the " + side + " mesh is '" +
                            node.inputs.at(side) + "'");
    }
  }
  return node;
}

}  // namespace

Graph build_graph(const ConfigNode& config, const Registry& registry) {
  Graph graph;
  graph.config = config;
  check_keys(config, {"nodes", "run"}, "top-level key", "");

  graph.settings = run_options().read(Params(run_options().specs(), config.find("run"), "run", "run settings"));
  if (graph.settings.threads == 0) graph.settings.threads = std::max(1u, std::thread::hardware_concurrency());
  if (graph.settings.threads > max_threads()) {
    graph.settings.requested_threads = graph.settings.threads;
    graph.settings.threads = max_threads();
  }

  const ConfigNode* nodes = config.find("nodes");
  if (!nodes) throw ConfigError(config.mark, "nodes", "missing 'nodes' (a map from node id to node)");
  if (!nodes->is_map() || nodes->entries.empty())
    throw ConfigError(nodes->mark, "nodes",
                      "expected a non-empty map from node id to node, got " +
                          (nodes->is_map() ? std::string("an empty map") : nodes->describe()));

  const std::vector<Declaration> decls = declarations(*nodes);
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < decls.size(); ++i) index[decls[i].id] = i;
  refuse_cycles(decls, index);
  const std::vector<StageKind> kinds = stage_kinds(decls);
  for (std::size_t i : execution_order(decls, index))
    graph.nodes.push_back(build_node(i, decls, kinds, index, registry, graph.warnings));
  return graph;
}

ConfigNode resolved_config(const Graph& graph) {
  auto scalar = [](std::string text) {
    ConfigNode n;
    n.kind = ConfigNode::Kind::scalar;
    n.scalar = std::move(text);
    return n;
  };
  ConfigNode root;
  ConfigNode& run = root.set("run", {});
  run.set("seed", scalar(std::to_string(graph.settings.seed)));
  run.set("threads", scalar(std::to_string(graph.settings.threads)));
  ConfigNode& nodes = root.set("nodes", {});
  for (const Node& n : graph.nodes) {
    ConfigNode& out = nodes.set(n.id, {});
    out.set("stage", scalar(std::string(to_string(n.kind))));
    out.set("plugin", scalar(n.plugin));
    if (!n.inputs.empty()) {
      ConfigNode& inputs = out.set("inputs", {});
      for (const auto& [port, id] : n.inputs) inputs.set(port, scalar(id));
    }
    ConfigNode& params = out.set("params", {});
    params.kind = ConfigNode::Kind::map;
    for (const auto& [name, value] : n.params->values()) {
      if (const auto* list = std::get_if<std::vector<double>>(&value)) {
        ConfigNode seq;
        seq.kind = ConfigNode::Kind::sequence;
        for (double v : *list) seq.items.push_back(scalar(format_value(v)));
        params.set(name, std::move(seq));
      } else if (const auto* paths = std::get_if<std::vector<std::string>>(&value)) {
        ConfigNode seq;
        seq.kind = ConfigNode::Kind::sequence;
        for (const auto& p : *paths) seq.items.push_back(scalar(p));
        params.set(name, std::move(seq));
      } else if (const auto* s = std::get_if<std::string>(&value)) {
        params.set(name, scalar(*s));
      } else {
        params.set(name, scalar(format_value(value)));
      }
    }
  }
  return root;
}

bool valid_node_id(const std::string& id) {
  if (id.empty() || !(id[0] >= 'a' && id[0] <= 'z')) return false;
  return std::all_of(id.begin(), id.end(),
                     [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_'; });
}

}  // namespace twosq::core
