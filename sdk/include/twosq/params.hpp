// Plugin parameters: each plugin declares its parameters (name, type, default, range or choices, doc);
// Params validates one node's YAML against them before anything runs and is then a read-only view.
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

enum class ParamType { boolean, integer, real, string, path, choice, real_list };
std::string_view to_string(ParamType type);

using ParamValue = std::variant<bool, std::int64_t, double, std::string, std::vector<double>>;
/// Value as it would be written in YAML (used by `twosq plugins` and resolved configs).
std::string format_value(const ParamValue& value);

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::real;
  std::optional<ParamValue> default_value;  ///< empty: the parameter is required
  std::optional<double> min, max;           ///< numeric bounds (also for each list element)
  bool min_exclusive = false, max_exclusive = false;
  std::vector<std::string> choices;  ///< for ParamType::choice
  std::string doc;

  bool required() const { return !default_value.has_value(); }
  /// Human-readable constraint, e.g. "k >= 1", "0 < w <= 1", "one of: none, area".
  std::string constraint() const;
};

/// The declared parameters of one plugin type, in declaration order. Builder style:
///   specs.real("radius", 5.0, "radius in mean edge lengths").greater_than(0);
class ParamSpecs {
 public:
  class Builder {
   public:
    explicit Builder(ParamSpec& spec) : spec_(spec) {}
    Builder& at_least(double v);
    Builder& greater_than(double v);
    Builder& at_most(double v);
    Builder& less_than(double v);
    /// No default: the YAML must give the parameter.
    Builder& required();

   private:
    ParamSpec& spec_;
  };

  Builder boolean(std::string name, bool default_value, std::string doc);
  Builder integer(std::string name, std::int64_t default_value, std::string doc);
  Builder real(std::string name, double default_value, std::string doc);
  Builder string(std::string name, std::string default_value, std::string doc);
  Builder choice(std::string name, std::string default_value, std::vector<std::string> choices, std::string doc);
  Builder real_list(std::string name, std::vector<double> default_value, std::string doc);
  /// A filesystem path; relative values are resolved against the directory of the file they were written in.
  Builder path(std::string name, std::string doc);  ///< required
  Builder path(std::string name, std::string default_value, std::string doc);

  const std::vector<ParamSpec>& specs() const { return specs_; }
  const ParamSpec* find(std::string_view name) const;

 private:
  Builder add(ParamSpec spec);
  std::vector<ParamSpec> specs_;
};

/// One node's validated parameters. Construction checks everything (unknown keys with "did you mean",
/// types, ranges, choices, required keys) and throws ConfigError naming file:line:col and YAML path.
class Params {
 public:
  /// `node` may be null (no params given). `path` is the YAML path of the params map
  /// ("nodes.load.params"), `owner` the plugin type name used in messages.
  Params(const ParamSpecs& specs, const ConfigNode* node, std::string path, std::string owner);

  bool get_bool(std::string_view name) const;
  std::int64_t get_int(std::string_view name) const;
  double get_real(std::string_view name) const;
  const std::string& get_string(std::string_view name) const;  ///< string and choice
  std::filesystem::path get_path(std::string_view name) const;
  const std::vector<double>& get_real_list(std::string_view name) const;

  /// True if the YAML gave the parameter explicitly (false when the default applies).
  bool is_set(std::string_view name) const;
  /// A ConfigError located at the parameter (or at the params map when it was not given),
  /// for plugin-specific checks: `throw params.error("radius", "must be smaller than ...")`.
  ConfigError error(std::string_view name, const std::string& message) const;

  const std::string& path() const { return path_; }
  const std::string& owner() const { return owner_; }
  /// All values, resolved (defaults filled in), in declaration order.
  std::vector<std::pair<std::string, ParamValue>> values() const;

 private:
  struct Entry {
    ParamSpec spec;
    ParamValue value;
    bool set;
    Mark mark;
  };
  const Entry& entry(std::string_view name, ParamType expected) const;

  std::vector<ParamSpec> specs_;
  std::map<std::string, Entry, std::less<>> entries_;
  std::string path_, owner_;
  Mark mark_;
};

}  // namespace twosq
