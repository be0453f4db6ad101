#include "run_directory.hpp"

#include <algorithm>

#include "twosq/core/config.hpp"
#include "twosq/error.hpp"

namespace twosq::core::run_parts {

/// `path` lies inside `directory` (both made absolute and normal, symbolic links resolved where they exist).
bool inside(const fs::path& path, const fs::path& directory) {
  std::error_code ec;
  const fs::path p = fs::weakly_canonical(fs::absolute(path), ec),
                 d = fs::weakly_canonical(fs::absolute(directory), ec);
  auto pi = p.begin(), di = d.begin();
  for (; di != d.end(); ++di, ++pi)
    if (di->empty() && std::next(di) == d.end())
      break;  // a trailing separator
    else if (pi == p.end() || *pi != *di)
      return false;
  return true;
}

/// A run must not write where its inputs are: --overwrite would delete them, and its outputs would shadow them.
void refuse_inputs_inside(const Graph& graph, const fs::path& out) {
  for (const Node& node : graph.nodes)
    for (const ParamSpec& spec : node.type->params.specs()) {
      if (spec.type != ParamType::path) continue;
      const std::string& value = std::get<std::string>(node.params->value(spec.name));
      if (!value.empty() && inside(value, out))
        throw node.params->error(spec.name, "the input '" + value + "' lies inside the run directory '" + out.string() +
                                                "', which the run writes (and --overwrite clears); move the input or "
                                                "choose another --out");
    }
}

/// Removes the temporaries that a killed run left behind (they never become outputs). Returns their count.
int remove_temporaries(const fs::path& out) {
  int removed = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(out, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec))
    if (is_temporary(it->path()) && it->is_regular_file(ec)) removed += fs::remove(it->path(), ec) ? 1 : 0;
  return removed;
}

/// Where two resolved configs first differ: "<key path> (<then> then, <now> now)", "" when they do not.
std::string first_difference(const ConfigNode& then, const ConfigNode& now, const std::string& path) {
  auto shown = [](const ConfigNode* n) {
    if (!n) return std::string("absent");
    return n->is_scalar() ? "'" + n->scalar + "'" : n->describe();
  };
  auto at = [&](const std::string& key) { return path.empty() ? key : path + "." + key; };
  auto differs = [&](const ConfigNode* a, const ConfigNode* b, const std::string& where) {
    return where + " (" + shown(a) + " then, " + shown(b) + " now)";
  };
  if (then.kind != now.kind) return differs(&then, &now, path.empty() ? "the top level" : path);
  if (then.is_scalar()) return then.scalar == now.scalar ? "" : differs(&then, &now, path);
  if (then.kind == ConfigNode::Kind::sequence) {
    for (std::size_t i = 0; i < std::max(then.items.size(), now.items.size()); ++i) {
      const std::string where = path + "[" + std::to_string(i) + "]";
      if (i >= then.items.size() || i >= now.items.size())
        return differs(i < then.items.size() ? &then.items[i] : nullptr, i < now.items.size() ? &now.items[i] : nullptr,
                       where);
      if (std::string d = first_difference(then.items[i], now.items[i], where); !d.empty()) return d;
    }
    return "";
  }
  for (const ConfigEntry& e : then.entries) {
    const ConfigNode* other = now.find(e.first);
    if (!other) return differs(&e.second, nullptr, at(e.first));
    if (std::string d = first_difference(e.second, *other, at(e.first)); !d.empty()) return d;
  }
  for (const ConfigEntry& e : now.entries)
    if (!then.find(e.first)) return differs(nullptr, &e.second, at(e.first));
  return "";
}

/// Refuses, resumes or starts over a run directory, then writes config.yaml and overrides.yaml. A directory
/// that is not empty must hold a twosq run; --overwrite deletes only the files that run listed in its manifest.
/// Returns whether the run resumes, and fills `manifest` with what stays.
bool prepare_run_directory(const Graph& graph, const RunOptions& options, const std::string& config_text,
                           Manifest& manifest, std::vector<std::string>& notes) {
  const fs::path& out = options.out;
  const Mark at{out.string()};
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_directory(out, ec))
    throw ConfigError(at, "", "the run directory is " + file_kind(out) + ", not a directory");
  refuse_inputs_inside(graph, out);
  const fs::path previous_config = out / "config.yaml";
  const bool exists = fs::exists(previous_config, ec);
  if (!exists && fs::is_directory(out, ec) && !fs::is_empty(out, ec))
    throw ConfigError(at, "",
                      "the run directory is not empty and holds no twosq run (no config.yaml); nothing in it is "
                      "touched: choose a new or empty directory");
  if (exists && options.existing == ExistingRun::refuse)
    throw ConfigError(
        at, "", "the run directory already holds a run; pass --resume to continue it or --overwrite to replace it");
  const bool resume = exists && options.existing == ExistingRun::resume;
  // No output of a run is written through a link, nor deleted through one by --overwrite.
  for (const Node& node : graph.nodes)
    if (fs::is_symlink(fs::symlink_status(out / node.id, ec)))
      throw ConfigError(Mark{(out / node.id).string()}, "",
                        "node '" + node.id +
                            "''s folder is a symbolic link; a run writes nothing through a link "
                            "(remove the link, or choose another --out)");
  const std::optional<std::vector<std::string>> previous = Manifest::read(out);
  if (resume) {
    const std::string previous_text = read_whole_file(previous_config, "config", std::size_t(1) << 26);
    if (previous_text != config_text) {
      std::string where;
      try {
        where = first_difference(parse_yaml(previous_text, previous_config.string()),
                                 parse_yaml(config_text, "the resolved config"), "");
      } catch (const Error&) {  // a config.yaml edited into something else: no key to name
      }
      throw ConfigError(Mark{previous_config.string()}, "",
                        "cannot resume: the resolved config differs from the one this run was started with" +
                            (where.empty() ? std::string() : " at " + where) +
                            " (run into a new directory, or pass --overwrite)");
    }
    if (previous) manifest.keep(*previous);
  }
  if (exists && !resume) {  // --overwrite: delete what the previous run wrote, nothing else
    if (!previous)
      throw ConfigError(at, "",
                        "cannot overwrite: the run directory has no manifest of the files its run wrote (a run of an "
                        "older twosq); remove it yourself or choose another --out");
    for (const std::string& file : *previous) {
      const fs::path p = out / file;
      if (inside(p, out) && fs::is_regular_file(fs::symlink_status(p, ec))) fs::remove(p, ec);
    }
    for (const Node& node : graph.nodes)  // node folders the deletion emptied
      if (fs::is_directory(out / node.id, ec) && fs::is_empty(out / node.id, ec)) fs::remove(out / node.id, ec);
    fs::remove(out / kManifest, ec);
  }
  if (exists)
    if (const int n = remove_temporaries(out); n > 0)
      notes.push_back("removed " + plural(n, "temporary file") + " an interrupted run left");
  fs::create_directories(out);
  write_file_atomically(previous_config, config_text);
  ConfigNode overrides;
  overrides.kind = ConfigNode::Kind::sequence;
  for (const auto& o : options.overrides) {
    ConfigNode item;
    item.kind = ConfigNode::Kind::scalar;
    item.scalar = o;
    overrides.items.push_back(std::move(item));
  }
  write_file_atomically(out / "overrides.yaml", to_yaml(overrides));
  return resume;
}

}  // namespace twosq::core::run_parts
