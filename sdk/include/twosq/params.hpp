// Plugin parameters, type-erased: what a plugin type accepts (ParamSpecs: name, type, default, range or
// choices, doc) and one node's YAML validated against it (Params). Core and `twosq plugins` work on these;
// plugins declare them through an options struct (twosq/options.hpp), one declaration per parameter.
#pragma once
#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include "twosq/config_node.hpp"

namespace twosq {

enum class ParamType { boolean, integer, real, string, path, choice, real_list, path_list };
/// "bool", "int", "float", "string", "path", "choice", "float list", "path list".
std::string_view to_string(ParamType type);

/// path_list values are a std::vector<std::string> (each path resolved like a path's).
using ParamValue = std::variant<bool, std::int64_t, double, std::string, std::vector<double>, std::vector<std::string>>;
/// Value as it would be written in YAML (used by `twosq plugins` and resolved configs).
std::string format_value(const ParamValue& value);

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::real;
  std::optional<ParamValue> default_value;  ///< empty: the parameter is required
  std::optional<double> min, max;           ///< declared numeric bounds (also for each list element)
  bool min_exclusive = false, max_exclusive = false;
  /// integer: the values the option's C++ type holds (an int option rejects 4294967295 instead of wrapping).
  std::int64_t integer_min = INT64_MIN, integer_max = INT64_MAX;
  std::optional<std::size_t> list_size;  ///< real_list, path_list: the exact number of elements, when fixed
  std::vector<std::string> choices;      ///< for ParamType::choice
  std::string doc;
  /// Names it had before: still accepted for one release, with a warning naming this one.
  std::vector<std::string> renamed_from;

  bool required() const { return !default_value.has_value(); }
  /// Human-readable constraint, e.g. "k >= 1", "0 < w <= 1", "one of: none, area".
  std::string constraint() const;
};

/// The declared parameters of one plugin type, in declaration order.
class ParamSpecs {
 public:
  /// Appends a spec; throws Error if the name is declared already.
  void add(ParamSpec spec);
  const std::vector<ParamSpec>& specs() const { return specs_; }
  const ParamSpec* find(std::string_view name) const;
  /// The spec that `old_name` is a former name of (ParamSpec::renamed_from), or null.
  const ParamSpec* find_renamed(std::string_view old_name) const;
  ParamSpec& at(std::size_t index) { return specs_.at(index); }
  std::size_t size() const { return specs_.size(); }

 private:
  std::vector<ParamSpec> specs_;
};

/// One node's validated parameters. Construction checks everything (unknown keys with "did you mean",
/// types, ranges, choices, required keys) and throws ConfigError naming file:line:col and YAML path.
class Params {
 public:
  /// `node` may be null (no params given). `path` is the YAML path of the params map
  /// ("nodes.load.params"), `owner` the plugin type name used in messages.
  Params(const ParamSpecs& specs, const ConfigNode* node, std::string path, std::string owner);

  /// The value of a declared parameter (its default when the YAML did not give it). Throws Error for a
  /// name that was not declared.
  const ParamValue& value(std::string_view name) const;
  /// True if the YAML gave the parameter explicitly (false when the default applies).
  bool is_set(std::string_view name) const;
  /// A ConfigError located at the parameter (or at the params map when it was not given),
  /// for plugin-specific checks: `throw params.error("radius", "must be smaller than ...")`.
  ConfigError error(std::string_view name, const std::string& message) const;

  const std::string& path() const { return path_; }
  const std::string& owner() const { return owner_; }
  /// All values, resolved (defaults filled in), in declaration order.
  std::vector<std::pair<std::string, ParamValue>> values() const;
  /// What the YAML did that still works but should change ("file:line:col: path: 'index' is now called
  /// 'search' ..."): parameters given under a former name.
  const std::vector<std::string>& warnings() const { return warnings_; }

 private:
  struct Entry {
    ParamValue value;
    bool set;
    Mark mark;
  };

  std::vector<std::string> names_;  // declaration order
  std::map<std::string, Entry, std::less<>> entries_;
  std::string path_, owner_;
  Mark mark_;
  std::vector<std::string> warnings_;
};

}  // namespace twosq
