#include "twosq/params.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "twosq/format.hpp"

namespace twosq {

std::string_view to_string(ParamType type) {
  switch (type) {
    case ParamType::boolean:
      return "bool";
    case ParamType::integer:
      return "int";
    case ParamType::real:
      return "float";
    case ParamType::string:
      return "string";
    case ParamType::path:
      return "path";
    case ParamType::choice:
      return "choice";
    case ParamType::real_list:
      return "float list";
  }
  return "?";
}

namespace {

std::string join(const std::vector<std::string>& items, std::string_view sep) {
  std::string out;
  for (const auto& s : items) {
    if (!out.empty()) out.append(sep);
    out.append(s);
  }
  return out;
}

std::string expected_text(const ParamSpec& spec) {
  switch (spec.type) {
    case ParamType::boolean:
      return "a boolean (true or false)";
    case ParamType::integer:
      return "an integer";
    case ParamType::real:
      return "a number";
    case ParamType::string:
      return "a string";
    case ParamType::path:
      return "a path";
    case ParamType::choice:
      return "one of: " + join(spec.choices, ", ");
    case ParamType::real_list:
      return "a list of numbers";
  }
  return "?";
}

std::optional<bool> parse_bool(const std::string& s) {
  if (s == "true" || s == "True" || s == "TRUE") return true;
  if (s == "false" || s == "False" || s == "FALSE") return false;
  return std::nullopt;
}

std::optional<std::int64_t> parse_int(const std::string& s) {
  std::int64_t v = 0;
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, v);
  if (ec != std::errc() || ptr != end || s.empty()) return std::nullopt;
  return v;
}

std::optional<double> parse_real(const std::string& s) {
  if (s.empty()) return std::nullopt;
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace

std::string format_value(const ParamValue& value) {
  struct Visitor {
    std::string operator()(bool b) const { return b ? "true" : "false"; }
    std::string operator()(std::int64_t i) const { return std::to_string(i); }
    std::string operator()(double d) const { return format_number(d, 12); }
    std::string operator()(const std::string& s) const { return s.empty() ? "\"\"" : s; }
    std::string operator()(const std::vector<double>& l) const {
      std::vector<std::string> parts;
      for (double d : l) parts.push_back(format_number(d, 12));
      std::string out = "[";
      out.append(join(parts, ", ")).append("]");  // (not "[" + …: gcc 12 -Wrestrict false positive)
      return out;
    }
  };
  return std::visit(Visitor{}, value);
}

std::string ParamSpec::constraint() const {
  if (type == ParamType::choice) return "one of: " + join(choices, ", ");
  std::string lower, upper;
  if (min) lower = format_number(*min, 12) + (min_exclusive ? " < " : " <= ");
  if (max) upper = std::string(max_exclusive ? " < " : " <= ") + format_number(*max, 12);
  if (min && !max) return name + (min_exclusive ? " > " : " >= ") + format_number(*min, 12);
  if (!min && !max) return {};
  return lower + name + upper;
}

ParamSpecs::Builder& ParamSpecs::Builder::at_least(double v) {
  spec_.min = v, spec_.min_exclusive = false;
  return *this;
}
ParamSpecs::Builder& ParamSpecs::Builder::greater_than(double v) {
  spec_.min = v, spec_.min_exclusive = true;
  return *this;
}
ParamSpecs::Builder& ParamSpecs::Builder::at_most(double v) {
  spec_.max = v, spec_.max_exclusive = false;
  return *this;
}
ParamSpecs::Builder& ParamSpecs::Builder::less_than(double v) {
  spec_.max = v, spec_.max_exclusive = true;
  return *this;
}
ParamSpecs::Builder& ParamSpecs::Builder::required() {
  spec_.default_value.reset();
  return *this;
}

ParamSpecs::Builder ParamSpecs::add(ParamSpec spec) {
  if (find(spec.name)) throw Error("parameter '" + spec.name + "' declared twice");
  specs_.push_back(std::move(spec));
  return Builder(specs_.back());
}
namespace {
ParamSpec make_spec(std::string name, ParamType type, std::optional<ParamValue> d, std::string doc) {
  ParamSpec spec;
  spec.name = std::move(name);
  spec.type = type;
  spec.default_value = std::move(d);
  spec.doc = std::move(doc);
  return spec;
}
}  // namespace

ParamSpecs::Builder ParamSpecs::boolean(std::string name, bool d, std::string doc) {
  return add(make_spec(std::move(name), ParamType::boolean, d, std::move(doc)));
}
ParamSpecs::Builder ParamSpecs::integer(std::string name, std::int64_t d, std::string doc) {
  return add(make_spec(std::move(name), ParamType::integer, d, std::move(doc)));
}
ParamSpecs::Builder ParamSpecs::real(std::string name, double d, std::string doc) {
  return add(make_spec(std::move(name), ParamType::real, d, std::move(doc)));
}
ParamSpecs::Builder ParamSpecs::string(std::string name, std::string d, std::string doc) {
  return add(make_spec(std::move(name), ParamType::string, std::move(d), std::move(doc)));
}
ParamSpecs::Builder ParamSpecs::choice(std::string name, std::string d, std::vector<std::string> choices,
                                       std::string doc) {
  if (std::find(choices.begin(), choices.end(), d) == choices.end())
    throw Error("default '" + d + "' of parameter '" + name + "' is not one of its choices");
  ParamSpec spec = make_spec(std::move(name), ParamType::choice, std::move(d), std::move(doc));
  spec.choices = std::move(choices);
  return add(std::move(spec));
}
ParamSpecs::Builder ParamSpecs::real_list(std::string name, std::vector<double> d, std::string doc) {
  return add(make_spec(std::move(name), ParamType::real_list, std::move(d), std::move(doc)));
}
ParamSpecs::Builder ParamSpecs::path(std::string name, std::string doc) {
  return add(make_spec(std::move(name), ParamType::path, std::nullopt, std::move(doc)));
}
ParamSpecs::Builder ParamSpecs::path(std::string name, std::string d, std::string doc) {
  return add(make_spec(std::move(name), ParamType::path, std::move(d), std::move(doc)));
}

const ParamSpec* ParamSpecs::find(std::string_view name) const {
  for (const auto& s : specs_)
    if (s.name == name) return &s;
  return nullptr;
}

namespace {

bool in_range(const ParamSpec& spec, double v) {
  if (spec.min && (spec.min_exclusive ? !(v > *spec.min) : !(v >= *spec.min))) return false;
  if (spec.max && (spec.max_exclusive ? !(v < *spec.max) : !(v <= *spec.max))) return false;
  return true;
}

// Converts one YAML value to the declared type, or throws a ConfigError at the value.
// `path` is the YAML path of the value (the params map's path plus the key).
ParamValue convert(const ParamSpec& spec, const ConfigNode& node, const std::string& path) {
  auto bad = [&](const std::string& got) {
    return ConfigError(node.mark, path, "expected " + expected_text(spec) + ", got " + got);
  };
  auto check_range = [&](double v, const std::string& text) {
    if (!in_range(spec, v))
      throw ConfigError(node.mark, path, spec.name + " = " + text + " violates the constraint " + spec.constraint());
  };
  if (spec.type == ParamType::real_list) {
    if (!node.is_sequence()) throw bad(node.describe());
    std::vector<double> values;
    for (const auto& item : node.items) {
      const std::string item_path = path + "[" + std::to_string(values.size()) + "]";
      const auto v = item.is_scalar() ? parse_real(item.scalar) : std::nullopt;
      if (!v) throw ConfigError(item.mark, item_path, "expected a number, got " + item.describe());
      if (!in_range(spec, *v))
        throw ConfigError(item.mark, item_path,
                          spec.name + " element " + item.scalar + " violates the constraint " + spec.constraint());
      values.push_back(*v);
    }
    return values;
  }
  if (!node.is_scalar()) throw bad(node.describe());
  const std::string& text = node.scalar;
  switch (spec.type) {
    case ParamType::boolean: {
      if (auto v = parse_bool(text)) return *v;
      throw bad("'" + text + "'");
    }
    case ParamType::integer: {
      auto v = parse_int(text);
      if (!v) throw bad("'" + text + "'");
      check_range(static_cast<double>(*v), text);
      return *v;
    }
    case ParamType::real: {
      auto v = parse_real(text);
      if (!v) throw bad("'" + text + "'");
      check_range(*v, text);
      return *v;
    }
    case ParamType::string:
      return text;
    case ParamType::choice: {
      if (std::find(spec.choices.begin(), spec.choices.end(), text) != spec.choices.end()) return text;
      std::string msg = "'" + text + "' is not one of: " + join(spec.choices, ", ");
      if (auto guess = closest_match(text, spec.choices); !guess.empty()) msg += "; did you mean '" + guess + "'?";
      throw ConfigError(node.mark, path, msg);
    }
    case ParamType::path: {
      if (text.empty()) return text;  // "no file" (plugins with an optional path check for empty)
      std::filesystem::path p(text);
      // Relative paths are relative to the file the value was written in (not to the working directory),
      // so a config runs the same from anywhere; command-line values ("<...>") are relative to the
      // working directory. Stored absolute, so a resolved config.yaml runs from anywhere too.
      if (p.is_relative() && !node.mark.file.empty() && node.mark.file.front() != '<')
        p = std::filesystem::path(node.mark.file).parent_path() / p;
      return std::filesystem::absolute(p).lexically_normal().string();
    }
    case ParamType::real_list:
      break;
  }
  throw bad(node.describe());
}

}  // namespace

Params::Params(const ParamSpecs& specs, const ConfigNode* node, std::string path, std::string owner)
    : specs_(specs.specs()), path_(std::move(path)), owner_(std::move(owner)) {
  if (node) mark_ = node->mark;
  if (node && !node->is_null() && !node->is_map())
    throw ConfigError(node->mark, path_, "expected a map of parameters, got " + node->describe());
  std::vector<std::string> names;
  for (const auto& s : specs_) names.push_back(s.name);
  if (node) {
    for (const auto& [key, value] : node->entries) {
      const ParamSpec* spec = specs.find(key);
      if (!spec) {
        std::string msg = "unknown parameter '" + key + "' of " + owner_ +
                          (names.empty() ? " (it takes no parameters)" : " (accepted: " + join(names, ", ") + ")");
        if (auto guess = closest_match(key, names); !guess.empty()) msg += "; did you mean '" + guess + "'?";
        throw ConfigError(value.key_mark.known() ? value.key_mark : value.mark, join_path(path_, key), msg);
      }
    }
  }
  for (const auto& spec : specs_) {
    const ConfigNode* value = node ? node->find(spec.name) : nullptr;
    if (value) {
      entries_.emplace(spec.name, Entry{spec, convert(spec, *value, join_path(path_, spec.name)), true, value->mark});
    } else if (spec.default_value) {
      entries_.emplace(spec.name, Entry{spec, *spec.default_value, false, mark_});
    } else {
      throw ConfigError(mark_, path_,
                        "missing required parameter '" + spec.name + "' of " + owner_ + " (" +
                            std::string(to_string(spec.type)) + ": " + spec.doc + ")");
    }
  }
}

const Params::Entry& Params::entry(std::string_view name, ParamType expected) const {
  auto it = entries_.find(name);
  if (it == entries_.end())
    throw ConfigError(mark_, path_, owner_ + " read undeclared parameter '" + std::string(name) + "'");
  const ParamType actual = it->second.spec.type;
  const bool ok = actual == expected || (expected == ParamType::string && actual == ParamType::choice);
  if (!ok)
    throw ConfigError(mark_, path_,
                      owner_ + " read parameter '" + std::string(name) + "' as " + std::string(to_string(expected)) +
                          " but declared it as " + std::string(to_string(actual)));
  return it->second;
}

bool Params::get_bool(std::string_view name) const { return std::get<bool>(entry(name, ParamType::boolean).value); }
std::int64_t Params::get_int(std::string_view name) const {
  return std::get<std::int64_t>(entry(name, ParamType::integer).value);
}
double Params::get_real(std::string_view name) const { return std::get<double>(entry(name, ParamType::real).value); }
const std::string& Params::get_string(std::string_view name) const {
  return std::get<std::string>(entry(name, ParamType::string).value);
}
std::filesystem::path Params::get_path(std::string_view name) const {
  return std::get<std::string>(entry(name, ParamType::path).value);
}
const std::vector<double>& Params::get_real_list(std::string_view name) const {
  return std::get<std::vector<double>>(entry(name, ParamType::real_list).value);
}

bool Params::is_set(std::string_view name) const {
  auto it = entries_.find(name);
  return it != entries_.end() && it->second.set;
}

ConfigError Params::error(std::string_view name, const std::string& message) const {
  auto it = entries_.find(name);
  if (it == entries_.end() || !it->second.set) return ConfigError(mark_, path_, message);
  return ConfigError(it->second.mark, join_path(path_, name), message);
}

std::vector<std::pair<std::string, ParamValue>> Params::values() const {
  std::vector<std::pair<std::string, ParamValue>> out;
  for (const auto& spec : specs_) out.emplace_back(spec.name, entries_.at(spec.name).value);
  return out;
}

}  // namespace twosq
