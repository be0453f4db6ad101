#include "twosq/params.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "twosq/format.hpp"
#include "twosq/options.hpp"
#include "twosq/resources.hpp"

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
    case ParamType::path_list:
      return "path list";
  }
  return "?";
}

namespace {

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
    case ParamType::path_list:
      return "a list of paths";
  }
  return "?";
}

std::optional<bool> parse_bool(const std::string& s) {
  if (s == "true" || s == "True" || s == "TRUE") return true;
  if (s == "false" || s == "False" || s == "FALSE") return false;
  return std::nullopt;
}

struct ParsedInt {
  bool valid = false;     // the text is an integer
  bool overflow = false;  // … beyond 64 bits
  std::int64_t value = 0;
};
ParsedInt parse_int(const std::string& s) {
  ParsedInt out;
  const char* end = s.data() + s.size();
  auto [ptr, ec] = std::from_chars(s.data(), end, out.value);
  out.valid = !s.empty() && ptr == end && (ec == std::errc() || ec == std::errc::result_out_of_range);
  out.overflow = ec == std::errc::result_out_of_range;
  return out;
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
    std::string operator()(const std::vector<std::string>& l) const {
      std::string out = "[";
      out.append(join(l, ", ")).append("]");
      return out;
    }
  };
  return std::visit(Visitor{}, value);
}

std::string ParamSpec::constraint() const {
  if (type == ParamType::choice) return "one of: " + join(choices, ", ");
  std::string bounds;
  if (min && !max) {
    bounds = name + (min_exclusive ? " > " : " >= ") + format_number(*min, 12);
  } else if (min || max) {
    if (min) bounds = format_number(*min, 12) + (min_exclusive ? " < " : " <= ");
    bounds += name;
    if (max) bounds += std::string(max_exclusive ? " < " : " <= ") + format_number(*max, 12);
  }
  if (!list_size) return bounds;
  const std::string count = std::to_string(*list_size) + (*list_size == 1 ? " value" : " values");
  return bounds.empty() ? count : count + ", " + bounds;
}

void ParamSpecs::add(ParamSpec spec) {
  if (find(spec.name)) throw Error("parameter '" + spec.name + "' declared twice");
  if (find_renamed(spec.name)) throw Error("parameter '" + spec.name + "' is the former name of another");
  specs_.push_back(std::move(spec));
}

const ParamSpec* ParamSpecs::find(std::string_view name) const {
  for (const auto& s : specs_)
    if (s.name == name) return &s;
  return nullptr;
}

const ParamSpec* ParamSpecs::find_renamed(std::string_view old_name) const {
  for (const auto& s : specs_)
    if (std::find(s.renamed_from.begin(), s.renamed_from.end(), old_name) != s.renamed_from.end()) return &s;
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
  // Relative paths are relative to the file the value was written in (not to the working directory), so a
  // config runs the same from anywhere; command-line values ("<...>") are relative to the working directory.
  // Stored absolute, so a resolved config.yaml runs from anywhere too.
  auto resolve = [](const std::string& text, const Mark& mark) {
    std::filesystem::path p(text);
    if (p.is_relative() && !mark.file.empty() && mark.file.front() != '<')
      p = std::filesystem::path(mark.file).parent_path() / p;
    return std::filesystem::absolute(p).lexically_normal().string();
  };
  if (spec.type == ParamType::path_list) {
    if (!node.is_sequence()) throw bad(node.describe());
    if (spec.list_size && node.items.size() != *spec.list_size)
      throw ConfigError(
          node.mark, path,
          "expected a list of " + std::to_string(*spec.list_size) + " paths, got " + std::to_string(node.items.size()));
    std::vector<std::string> values;
    for (const auto& item : node.items) {
      const std::string item_path = path + "[" + std::to_string(values.size()) + "]";
      if (!item.is_scalar() || item.scalar.empty())
        throw ConfigError(item.mark, item_path, "expected a path, got " + (item.is_scalar() ? "''" : item.describe()));
      values.push_back(resolve(item.scalar, item.mark));
    }
    return values;
  }
  if (spec.type == ParamType::real_list) {
    if (!node.is_sequence()) throw bad(node.describe());
    if (spec.list_size && node.items.size() != *spec.list_size)
      throw ConfigError(node.mark, path,
                        "expected a list of " + std::to_string(*spec.list_size) + " numbers, got " +
                            std::to_string(node.items.size()));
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
      const ParsedInt v = parse_int(text);
      if (!v.valid) throw bad("'" + text + "'");
      // Beyond what the option's C++ type holds (or beyond 64 bits): never wrapped or truncated.
      if (v.overflow || v.value < spec.integer_min || v.value > spec.integer_max)
        throw ConfigError(node.mark, path,
                          spec.name + " = " + text + " is outside the range of its integer type (" +
                              std::to_string(spec.integer_min) + " to " + std::to_string(spec.integer_max) + ")");
      check_range(static_cast<double>(v.value), text);
      return v.value;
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
      msg += did_you_mean(text, spec.choices);
      throw ConfigError(node.mark, path, msg);
    }
    case ParamType::path:
      if (text.empty()) return text;  // "no file" (plugins with an optional path check for empty)
      return resolve(text, node.mark);
    case ParamType::real_list:
    case ParamType::path_list:
      break;
  }
  throw bad(node.describe());
}

}  // namespace

Params::Params(const ParamSpecs& specs, const ConfigNode* node, std::string path, std::string owner)
    : path_(std::move(path)), owner_(std::move(owner)) {
  if (node) mark_ = node->mark;
  if (node && !node->is_null() && !node->is_map())
    throw ConfigError(node->mark, path_, "expected a map of parameters, got " + node->describe());
  for (const auto& s : specs.specs()) names_.push_back(s.name);
  if (node) {
    for (const auto& [key, value] : node->entries) {
      const ParamSpec* spec = specs.find(key);
      if (const ParamSpec* renamed = spec ? nullptr : specs.find_renamed(key)) {
        const Mark& at = value.key_mark.known() ? value.key_mark : value.mark;
        if (node->find(renamed->name))
          throw ConfigError(at, join_path(path_, key),
                            "'" + key + "' is the former name of '" + renamed->name + "', which is given too: keep '" +
                                renamed->name + "' only");
        warnings_.push_back(
            ConfigError(at, join_path(path_, key),
                        "'" + key + "' is now called '" + renamed->name + "' (the old name works in this release only)")
                .what());
        continue;
      }
      if (!spec) {
        std::string msg = "unknown parameter '" + key + "' of " + owner_ +
                          (names_.empty() ? " (it takes no parameters)" : " (accepted: " + join(names_, ", ") + ")");
        msg += did_you_mean(key, names_);
        throw ConfigError(value.key_mark.known() ? value.key_mark : value.mark, join_path(path_, key), msg);
      }
    }
  }
  for (const auto& spec : specs.specs()) {
    const ConfigNode* value = node ? node->find(spec.name) : nullptr;
    for (std::size_t i = 0; node && !value && i < spec.renamed_from.size(); ++i)
      value = node->find(spec.renamed_from[i]);
    if (value) {
      entries_.emplace(spec.name, Entry{convert(spec, *value, join_path(path_, spec.name)), true, value->mark});
    } else if (spec.default_value) {
      entries_.emplace(spec.name, Entry{*spec.default_value, false, mark_});
    } else {
      throw ConfigError(mark_, path_,
                        "missing required parameter '" + spec.name + "' of " + owner_ + " (" +
                            std::string(to_string(spec.type)) + ": " + spec.doc + ")");
    }
  }
}

const ParamValue& Params::value(std::string_view name) const {
  auto it = entries_.find(name);
  if (it == entries_.end()) throw Error(owner_ + ": no parameter '" + std::string(name) + "' is declared");
  return it->second.value;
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
  for (const auto& name : names_) out.emplace_back(name, entries_.at(name).value);
  return out;
}

// ---- options (twosq/options.hpp) ------------------------------------------------------------------------

ParamBuilder& ParamBuilder::required() {
  spec().default_value.reset();
  return *this;
}

ParamBuilder& ParamBuilder::renamed_from(std::string old_name) {
  if (state_->specs.find(old_name) || state_->specs.find_renamed(old_name))
    throw Error("parameter '" + spec().name + "': its former name '" + old_name + "' is declared already");
  spec().renamed_from.push_back(std::move(old_name));
  return *this;
}

void ParamBuilder::check_default() const {
  const ParamSpec& s = spec();
  if (!s.default_value) return;
  auto check = [&](double v, const std::string& text) {
    if (!in_range(s, v))
      throw Error("the default " + text + " of parameter '" + s.name + "' violates its constraint " + s.constraint());
  };
  if (const auto* i = std::get_if<std::int64_t>(&*s.default_value)) check(double(*i), std::to_string(*i));
  if (const auto* d = std::get_if<double>(&*s.default_value)) check(*d, format_number(*d, 12));
  if (const auto* l = std::get_if<std::vector<double>>(&*s.default_value)) {
    for (double d : *l) check(d, format_number(d, 12));
    if (s.list_size && l->size() != *s.list_size)
      throw Error("the default of parameter '" + s.name + "' has " + std::to_string(l->size()) +
                  " values, its declared size is " + std::to_string(*s.list_size));
  }
  if (const auto* l = std::get_if<std::vector<std::string>>(&*s.default_value))
    if (s.list_size && l->size() != *s.list_size)
      throw Error("the default of parameter '" + s.name + "' has " + std::to_string(l->size()) +
                  " paths, its declared size is " + std::to_string(*s.list_size));
}

void ParamBuilder::bound(bool lower, double v, bool exclusive) {
  ParamSpec& s = spec();
  (lower ? s.min : s.max) = v;
  (lower ? s.min_exclusive : s.max_exclusive) = exclusive;
  check_default();
}

ListBuilder& ListBuilder::size(std::size_t n) {
  spec().list_size = n;
  check_default();
  return *this;
}

PathListBuilder& PathListBuilder::size(std::size_t n) {
  spec().list_size = n;
  check_default();
  return *this;
}

int resolve_threads(int requested, Context& context) {
  const int threads = requested > 0 ? requested : std::max(1, context.threads());
  if (threads <= max_threads()) return threads;
  context.log("threads = " + std::to_string(threads) + " clamped to " + std::to_string(max_threads()) +
              " (4 × the hardware threads)");
  return max_threads();
}

namespace detail {
std::vector<std::string> split_enumerators(const char* text) {
  std::vector<std::string> names;
  std::string current;
  for (const char* c = text;; ++c) {
    if (*c == ',' || *c == '\0') {
      if (!current.empty() && current.back() == '_') current.pop_back();  // auto_ → "auto"
      names.push_back(current);
      current.clear();
      if (*c == '\0') break;
    } else if (!std::isspace(static_cast<unsigned char>(*c))) {
      current.push_back(*c);
    }
  }
  return names;
}
}  // namespace detail

}  // namespace twosq
