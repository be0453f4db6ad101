#include "twosq/core/describe.hpp"

#include <nlohmann/json.hpp>

#include "twosq/config_node.hpp"
#include "twosq/format.hpp"

namespace twosq::core {

std::string describe_json(const RegisteredType& t) {
  nlohmann::json params = nlohmann::json::array();
  for (const auto& spec : t.params.specs()) {
    nlohmann::json p = {
        {"name", spec.name}, {"type", to_string(spec.type)}, {"doc", spec.doc}, {"required", spec.required()}};
    if (spec.default_value) p["default"] = format_value(*spec.default_value);
    if (!spec.constraint().empty()) p["constraint"] = spec.constraint();
    if (!spec.choices.empty()) p["choices"] = spec.choices;
    if (!spec.renamed_from.empty()) p["renamed_from"] = spec.renamed_from;
    params.push_back(p);
  }
  const nlohmann::json type = {{"name", t.name},     {"kind", to_string(t.kind)},   {"doc", t.doc},
                               {"plugin", t.plugin}, {"version", t.plugin_version}, {"library", t.library.string()},
                               {"params", params}};
  return type.dump();
}

}  // namespace twosq::core
