#include "twosq/core/grid.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <set>

#include "twosq/core/config.hpp"
#include "twosq/error.hpp"
#include "twosq/io.hpp"

namespace fs = std::filesystem;

namespace twosq::core {

namespace {

constexpr std::size_t kMaxCells = 100'000;  // cells × cases of one grid
constexpr std::size_t kMaxCases = 10'000;

bool is_number(const std::string& text) {
  double v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  return ec == std::errc() && ptr == end && !text.empty();
}

bool good_id(const std::string& id) {
  if (id.empty() || id.size() > 100 || id == "." || id == "..") return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' ||
           c == '.';
  });
}

/// Makes every text value of a case field an absolute path under `root` and checks that it names a regular
/// file; numbers stay as they are.
void resolve_paths(ConfigNode& value, const fs::path& root, const std::string& where) {
  if (value.is_sequence()) {
    for (auto& item : value.items) resolve_paths(item, root, where);
    return;
  }
  if (!value.is_scalar())
    throw ConfigError(value.mark, value.path,
                      where + ": expected a path, a number or a list of them, got " + value.describe());
  if (is_number(value.scalar)) return;
  fs::path p(value.scalar);
  if (p.is_relative()) p = root / p;
  p = fs::absolute(p).lexically_normal();
  if (const std::string problem = regular_file_problem(p, "file"); !problem.empty())
    throw ConfigError(value.mark, value.path, where + ": " + problem);
  value.scalar = p.string();
}

const ConfigNode& require(const ConfigNode& map, const std::string& key, const std::string& what) {
  const ConfigNode* v = map.find(key);
  if (!v) throw ConfigError(map.mark, join_path(map.path, key), "missing '" + key + "' (" + what + ")");
  return *v;
}

fs::path relative_to(const fs::path& file, const std::string& value) {
  fs::path p(value);
  if (p.is_relative()) p = file.parent_path() / p;
  return p.lexically_normal();
}

/// The node ids of the base graph.
std::vector<std::string> node_ids(const ConfigNode& base) {
  std::vector<std::string> ids;
  if (const ConfigNode* nodes = base.find("nodes"); nodes && nodes->is_map())
    for (const auto& [id, node] : nodes->entries) ids.push_back(id);
  return ids;
}

/// A swept or bound key must lead into the base graph: run.* or nodes.<existing id>.<stage|plugin|inputs|params>….
void check_key(const std::string& key, const Mark& mark, const std::string& path, const ConfigNode& base) {
  auto fail = [&](const std::string& why) { throw ConfigError(mark, path, "'" + key + "': " + why); };
  std::vector<std::string> parts;
  for (std::size_t start = 0;;) {
    const auto dot = key.find('.', start);
    parts.push_back(key.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (parts.back().empty()) fail("empty key in the key path");
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  if (parts[0] == "run") {
    if (parts.size() != 2 || (parts[1] != "seed" && parts[1] != "threads"))
      fail("the run settings are run.seed and run.threads");
    return;
  }
  if (parts[0] != "nodes") {
    fail("a key must start with 'nodes.<id>' or 'run.'" + did_you_mean(parts[0], {"nodes", "run"}));
  }
  if (parts.size() < 3) fail("expected nodes.<id>.<plugin|params|inputs|stage>[...]");
  const auto ids = node_ids(base);
  if (std::find(ids.begin(), ids.end(), parts[1]) == ids.end()) {
    fail("the base graph has no node '" + parts[1] + "'" + did_you_mean(parts[1], ids));
  }
  const std::vector<std::string> fields = {"stage", "plugin", "inputs", "params"};
  if (std::find(fields.begin(), fields.end(), parts[2]) == fields.end()) {
    fail("a node has stage, plugin, inputs and params, not '" + parts[2] + "'" + did_you_mean(parts[2], fields));
  }
  if ((parts[2] == "stage" || parts[2] == "plugin") && parts.size() != 3)
    fail("nodes.<id>." + parts[2] + " is a single value");
}

GridAxis axis(const std::string& key, const ConfigNode& values, const ConfigNode& base) {
  check_key(key, values.key_mark.known() ? values.key_mark : values.mark, values.path, base);
  if (!values.is_sequence())
    throw ConfigError(values.mark, values.path,
                      "expected a list of values to sweep, got " + values.describe() + " (write [" +
                          (values.is_scalar() ? values.scalar : std::string("…")) + "] for a single value)");
  if (values.items.empty()) throw ConfigError(values.mark, values.path, "the list of values is empty");
  return GridAxis{key, values.items, values.mark};
}

}  // namespace

std::string flow_text(const ConfigNode& value) {
  switch (value.kind) {
    case ConfigNode::Kind::null:
      return "null";
    case ConfigNode::Kind::scalar:
      return value.scalar;
    case ConfigNode::Kind::sequence: {
      std::string out = "[";
      for (std::size_t i = 0; i < value.items.size(); ++i) out.append(i ? ", " : "").append(flow_text(value.items[i]));
      return out.append("]");
    }
    case ConfigNode::Kind::map: {
      std::string out = "{";
      for (std::size_t i = 0; i < value.entries.size(); ++i)
        out.append(i ? ", " : "")
            .append(value.entries[i].first)
            .append(": ")
            .append(flow_text(value.entries[i].second));
      return out.append("}");
    }
  }
  return "";
}

/// A scalar with each ${NAME} (NAME: A-Z, 0-9, _) replaced by that environment variable; an unset or empty one is
/// an error naming it (a dataset's data lives where each machine says, not in the file).
std::string expand_environment(const ConfigNode& value, const std::string& key) {
  std::string out;
  const std::string& s = value.scalar;
  for (std::size_t at = 0; at < s.size();) {
    const std::size_t open = s.find("${", at);
    if (open == std::string::npos) {
      out.append(s, at, std::string::npos);
      break;
    }
    const std::size_t close = s.find('}', open);
    const std::string name = close == std::string::npos ? std::string() : s.substr(open + 2, close - open - 2);
    if (name.empty() || name.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_") != std::string::npos)
      throw ConfigError(value.mark, key,
                        "'" + s + "': ${...} must name an environment variable (A-Z, 0-9, _), e.g. ${TWOSQ_DATA}");
    const char* set = std::getenv(name.c_str());
    if (!set || !*set)
      throw ConfigError(value.mark, key,
                        "'" + s + "' needs the environment variable " + name +
                            ", which is not set: set it to the folder that holds the data (e.g. " + name +
                            "=/path/to/data)");
    out.append(s, at, open - at).append(set);
    at = close + 1;
  }
  return out;
}

Dataset load_dataset(const fs::path& path) {
  const ConfigNode root = parse_yaml_file(path);
  for (const auto& [key, value] : root.entries)
    if (key != "root" && key != "cases") {
      throw ConfigError(
          value.key_mark, key,
          "unknown key '" + key + "' in a dataset (accepted: root, cases)" + did_you_mean(key, {"root", "cases"}));
    }
  fs::path root_dir = path.parent_path();
  if (const ConfigNode* r = root.find("root")) {
    if (!r->is_scalar() || r->scalar.empty())
      throw ConfigError(r->mark, "root", "expected a directory path, got " + r->describe());
    root_dir = relative_to(path, expand_environment(*r, "root"));
    std::error_code ec;
    if (!fs::is_directory(root_dir, ec))
      throw ConfigError(r->mark, "root", "'" + root_dir.string() + "' is " + file_kind(root_dir) + ", not a directory");
  }
  const ConfigNode& cases = require(root, "cases", "the list of cases");
  if (!cases.is_sequence() || cases.items.empty())
    throw ConfigError(cases.mark, "cases", "expected a non-empty list of cases, got " + cases.describe());
  if (cases.items.size() > kMaxCases)
    throw ConfigError(cases.mark, "cases",
                      std::to_string(cases.items.size()) + " cases; the limit is " + std::to_string(kMaxCases));
  Dataset dataset{path, {}};
  std::set<std::string> seen;
  for (const ConfigNode& item : cases.items) {
    if (!item.is_map()) throw ConfigError(item.mark, item.path, "expected a case (a map), got " + item.describe());
    const ConfigNode& id = require(item, "id", "the case's name");
    if (!id.is_scalar() || !good_id(id.scalar))
      throw ConfigError(id.mark, id.path,
                        "bad case id '" + id.describe() +
                            "' (1 to 100 letters, digits, '-', '_' or '.'; it names the case's run directory)");
    if (!seen.insert(id.scalar).second) throw ConfigError(id.mark, id.path, "duplicate case id '" + id.scalar + "'");
    DatasetCase c{id.scalar, {}, item.mark, item.path};
    c.fields.kind = ConfigNode::Kind::map;
    for (const auto& [key, value] : item.entries) {
      if (key == "id") continue;
      ConfigNode v = value;
      resolve_paths(v, root_dir, "case '" + c.id + "', field '" + key + "'");
      c.fields.entries.emplace_back(key, std::move(v));
    }
    dataset.cases.push_back(std::move(c));
  }
  return dataset;
}

std::vector<std::string> Grid::columns() const {
  std::vector<std::string> out;
  int labelled = 0;
  for (const auto& g : groups) {
    if (!g.labels.empty()) {
      ++labelled;
      out.push_back(!g.name.empty() ? g.name : labelled == 1 ? "label" : "label_" + std::to_string(labelled));
      continue;
    }
    for (const auto& a : g.axes) out.push_back(a.key);
  }
  return out;
}

namespace {

/// One group of zip: (keys whose values advance together, optional label: and name:).
GridGroup zip_group(const ConfigNode& group, const ConfigNode& base) {
  if (!group.is_map() || group.entries.empty())
    throw ConfigError(group.mark, group.path,
                      "expected a group: a map of key → list of values that advance together, got " + group.describe());
  GridGroup gg;
  const ConfigNode* labels = group.find("label");
  if (const ConfigNode* name = group.find("name")) {
    if (!name->is_scalar() || name->scalar.empty())
      throw ConfigError(name->mark, name->path, "a group's name is a text (its column), got " + name->describe());
    if (!labels)
      throw ConfigError(name->key_mark, name->path, "name: is the column of a group's label:, and there is none");
    gg.name = name->scalar;
  }
  for (const auto& [key, values] : group.entries)
    if (key != "label" && key != "name") gg.axes.push_back(axis(key, values, base));
  if (gg.axes.empty()) throw ConfigError(group.mark, group.path, "the group has a label but no key to sweep");
  const GridAxis& first = gg.axes.front();
  for (const GridAxis& a : gg.axes)
    if (a.values.size() != first.values.size())
      throw ConfigError(a.mark, join_path(group.path, a.key),
                        "zip lengths differ: '" + a.key + "' has " + std::to_string(a.values.size()) + " values, '" +
                            first.key + "' has " + std::to_string(first.values.size()) +
                            " (the values of a group advance together)");
  if (labels) {
    if (!labels->is_sequence() || labels->items.size() != first.values.size())
      throw ConfigError(labels->mark, labels->path,
                        "expected " + std::to_string(first.values.size()) + " labels, one per value of '" + first.key +
                            "', got " +
                            (labels->is_sequence() ? std::to_string(labels->items.size()) : labels->describe()));
    for (const ConfigNode& l : labels->items) {
      if (!l.is_scalar()) throw ConfigError(l.mark, l.path, "a label is a text, got " + l.describe());
      gg.labels.push_back(l.scalar);
    }
  }
  return gg;
}

/// dataset:, bind: and cases: of a grid file at `path` (bind: and cases: need a dataset:); `swept`: the swept keys,
/// which no field may be bound to.
void read_dataset(const ConfigNode& root, const fs::path& path, const std::set<std::string>& swept, Grid& grid) {
  if (const ConfigNode* d = root.find("dataset")) {
    if (!d->is_scalar() || d->scalar.empty())
      throw ConfigError(d->mark, "dataset", "expected the path of a dataset file, got " + d->describe());
    const fs::path file = relative_to(path, d->scalar);
    if (!is_regular(file))
      throw ConfigError(d->mark, "dataset", "dataset file '" + file.string() + "' is " + file_kind(file));
    grid.dataset = load_dataset(file);
    const ConfigNode& bind = require(root, "bind", "which graph key each dataset field sets");
    if (!bind.is_map() || bind.entries.empty())
      throw ConfigError(bind.mark, "bind", "expected a map of dataset field → graph key, got " + bind.describe());
    std::set<std::string> fields;
    for (const auto& c : grid.dataset->cases)
      for (const auto& [f, v] : c.fields.entries) fields.insert(f);
    for (const auto& [field, keys] : bind.entries) {
      std::vector<const ConfigNode*> targets;
      if (keys.is_sequence())
        for (const ConfigNode& k : keys.items) targets.push_back(&k);
      else
        targets.push_back(&keys);
      if (targets.empty()) throw ConfigError(keys.mark, keys.path, "expected a graph key or a list of them, got []");
      if (!fields.count(field)) {
        throw ConfigError(keys.key_mark, keys.path,
                          "no case of " + file.string() + " has a field '" + field + "'" +
                              did_you_mean(field, std::vector<std::string>(fields.begin(), fields.end())));
      }
      for (const ConfigNode* key : targets) {
        if (!key->is_scalar()) throw ConfigError(key->mark, key->path, "expected a graph key, got " + key->describe());
        check_key(key->scalar, key->mark, key->path, grid.base);
        if (swept.count(key->scalar))
          throw ConfigError(key->mark, key->path, "'" + key->scalar + "' is both bound to a dataset field and swept");
        grid.bind.emplace_back(field, key->scalar);
      }
    }
    if (const ConfigNode* selected = root.find("cases")) {
      if (!selected->is_sequence() || selected->items.empty())
        throw ConfigError(selected->mark, "cases",
                          "expected a non-empty list of case ids of the dataset, got " + selected->describe());
      std::vector<DatasetCase> kept;
      std::vector<std::string> ids;
      for (const auto& c : grid.dataset->cases) ids.push_back(c.id);
      for (const ConfigNode& id : selected->items) {
        const auto it = std::find_if(grid.dataset->cases.begin(), grid.dataset->cases.end(),
                                     [&](const DatasetCase& c) { return id.is_scalar() && c.id == id.scalar; });
        if (it == grid.dataset->cases.end()) {
          throw ConfigError(id.mark, id.path,
                            "the dataset " + file.string() + " has no case '" + id.describe() + "'" +
                                (id.is_scalar() ? did_you_mean(id.scalar, ids) : std::string()));
        }
        if (std::any_of(kept.begin(), kept.end(), [&](const DatasetCase& c) { return c.id == it->id; }))
          throw ConfigError(id.mark, id.path, "case '" + it->id + "' is selected twice");
        kept.push_back(*it);
      }
      grid.dataset->cases = std::move(kept);
    }
  } else {
    for (const char* key : {"bind", "cases"})
      if (const ConfigNode* b = root.find(key))
        throw ConfigError(b->key_mark, key, std::string(key) + ": refers to a dataset, but the grid has no dataset:");
  }
}

/// report: the metric columns of the table, each <metric node>.<figure> of the base graph.
void read_report(const ConfigNode& root, Grid& grid) {
  if (const ConfigNode* r = root.find("report")) {
    if (!r->is_sequence() || r->items.empty())
      throw ConfigError(r->mark, "report",
                        "expected a list of metric columns (<metric node>.<figure>), got " + r->describe());
    for (const ConfigNode& c : r->items) {
      if (!c.is_scalar() || c.scalar.find('.') == std::string::npos)
        throw ConfigError(c.mark, c.path, "expected <metric node>.<figure>, got " + c.describe());
      std::vector<std::string> metrics;
      if (const ConfigNode* nodes = grid.base.find("nodes"); nodes && nodes->is_map())
        for (const auto& [id, node] : nodes->entries)
          if (const ConfigNode* stage = node.find("stage"); stage && stage->is_scalar() && stage->scalar == "metric")
            metrics.push_back(id);
      const std::string node = c.scalar.substr(0, c.scalar.find('.'));
      if (std::find(metrics.begin(), metrics.end(), node) == metrics.end()) {
        throw ConfigError(c.mark, c.path,
                          "the base graph has no metric node '" + node + "'" + did_you_mean(node, metrics));
      }
      grid.report.push_back(c.scalar);
    }
  }
}

}  // namespace

Grid load_grid(const fs::path& path) {
  const ConfigNode root = parse_yaml_file(path);
  const std::vector<std::string> sections = {"base", "dataset", "cases", "bind", "grid", "zip", "report"};
  for (const auto& [key, value] : root.entries)
    if (std::find(sections.begin(), sections.end(), key) == sections.end()) {
      throw ConfigError(value.key_mark, key,
                        "unknown key '" + key +
                            "' in a grid (accepted: base, dataset, cases, bind, grid, zip, report)" +
                            did_you_mean(key, sections));
    }
  Grid grid;
  grid.file = path;
  const ConfigNode& base = require(root, "base", "the graph every cell starts from");
  if (!base.is_scalar() || base.scalar.empty())
    throw ConfigError(base.mark, "base", "expected the path of a graph config, got " + base.describe());
  grid.base_file = relative_to(path, base.scalar);
  try {
    grid.base = load_config(grid.base_file);
  } catch (const ConfigError& e) {
    if (e.mark().file == grid.base_file.string() && !e.mark().known())  // the file itself: point at `base:`
      throw ConfigError(base.mark, "base", "'" + grid.base_file.string() + "': " + e.message());
    throw;
  }

  // Groups in the order the file gives them (grid: keys one group each, zip: groups): the first varies slowest.
  for (const auto& [section, node] : root.entries) {
    if (section == "grid") {
      const ConfigNode* g = &node;
      if (!g->is_map() && !g->is_null())
        throw ConfigError(g->mark, "grid", "expected a map of key → list of values, got " + g->describe());
      for (const auto& [key, values] : g->entries) {
        GridGroup one;
        one.axes.push_back(axis(key, values, grid.base));
        grid.groups.push_back(std::move(one));
      }
    } else if (section == "zip") {
      const ConfigNode* z = &node;
      if (!z->is_sequence())
        throw ConfigError(z->mark, "zip", "expected a list of groups (maps of key → list), got " + z->describe());
      for (const ConfigNode& group : z->items) grid.groups.push_back(zip_group(group, grid.base));
    }
  }
  if (grid.groups.empty())
    throw ConfigError(Mark{path.string()}, "", "nothing to sweep: give grid: (key → values) or zip: (groups)");
  std::set<std::string> swept;
  for (const auto& g : grid.groups)
    for (const auto& a : g.axes)
      if (!swept.insert(a.key).second)
        throw ConfigError(a.mark, a.key, "'" + a.key + "' is swept twice (in grid: and zip:, or in two groups)");

  read_dataset(root, path, swept, grid);
  read_report(root, grid);
  std::size_t cells = 1;
  for (const auto& g : grid.groups) {
    cells *= g.size();
    if (cells * (grid.dataset ? grid.dataset->cases.size() : 1) > kMaxCells)
      throw ConfigError(Mark{path.string()}, "",
                        "the grid has more than " + std::to_string(kMaxCells) + " runs (cells × cases)");
  }
  return grid;
}

std::vector<GridRun> grid_runs(const Grid& grid) {
  std::size_t cells = 1;
  for (const auto& g : grid.groups) cells *= g.size();
  const int width = cells > 1000 ? int(std::to_string(cells - 1).size()) : 3;
  std::vector<const DatasetCase*> cases;
  if (grid.dataset)
    for (const auto& c : grid.dataset->cases) cases.push_back(&c);
  else
    cases.push_back(nullptr);
  const std::string nodes_prefix = "nodes.";
  std::vector<GridRun> runs;
  for (std::size_t cell = 0; cell < cells; ++cell) {
    char id[32];
    std::snprintf(id, sizeof id, "c%0*zu", width, cell);
    // The index of each group's value: the first group varies slowest.
    std::vector<std::size_t> index(grid.groups.size());
    for (std::size_t g = grid.groups.size(), rest = cell; g-- > 0;) {
      index[g] = rest % grid.groups[g].size();
      rest /= grid.groups[g].size();
    }
    for (const DatasetCase* c : cases) {
      GridRun run;
      run.cell = id;
      run.case_id = c ? c->id : "";
      run.id = c ? run.cell + "/" + c->id : run.cell;
      run.dir = fs::path("cells") / run.cell;
      if (c) run.dir /= c->id;
      run.config = grid.base;
      for (std::size_t g = 0; g < grid.groups.size(); ++g) {
        const GridGroup& group = grid.groups[g];
        if (!group.labels.empty()) run.values.push_back(group.labels[index[g]]);
        for (const GridAxis& a : group.axes) {
          const ConfigNode& value = a.values[index[g]];
          if (group.labels.empty()) run.values.push_back(flow_text(value));
          run.overrides.push_back(std::string(a.key).append("=").append(flow_text(value)));
          set_value(run.config, a.key, value);
        }
      }
      if (c) {
        // A case without a bound field drops the metric node the field feeds (first, so that no other field
        // recreates part of it); any other node needs the field in every case.
        auto node_of = [&](const std::string& key) {
          if (key.rfind(nodes_prefix, 0) != 0) return std::string();
          return key.substr(nodes_prefix.size(), key.find('.', nodes_prefix.size()) - nodes_prefix.size());
        };
        ConfigNode* nodes = run.config.find("nodes");
        for (const auto& [field, key] : grid.bind) {
          if (c->fields.find(field)) continue;
          const std::string node = node_of(key);
          if (std::find(run.dropped.begin(), run.dropped.end(), node) != run.dropped.end()) continue;
          const ConfigNode* n = nodes && !node.empty() ? nodes->find(node) : nullptr;
          const ConfigNode* stage = n ? n->find("stage") : nullptr;
          if (!stage || !stage->is_scalar() || stage->scalar != "metric")
            throw ConfigError(c->mark, c->path,
                              "case '" + c->id + "' has no field '" + field + "', which bind: maps to '" + key +
                                  "' (not a metric node, so every case needs it)");
          if (std::find(run.dropped.begin(), run.dropped.end(), node) == run.dropped.end()) {
            run.dropped.push_back(node);
            nodes->erase(node);
          }
        }
        for (const auto& [field, key] : grid.bind) {
          const ConfigNode* v = c->fields.find(field);
          if (!v || std::find(run.dropped.begin(), run.dropped.end(), node_of(key)) != run.dropped.end()) continue;
          run.overrides.push_back(std::string(key).append("=").append(flow_text(*v)));
          set_value(run.config, key, *v);
        }
      }
      runs.push_back(std::move(run));
    }
  }
  return runs;
}

}  // namespace twosq::core
