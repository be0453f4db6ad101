// A registered stage type as data: what `twosq plugins --json` prints and twosquared.plugins() returns.
#pragma once
#include <string>

#include "twosq/core/registry.hpp"

namespace twosq::core {

/// The type as a JSON object (text): {name, kind, doc, plugin, version, library, params: [{name, type, doc, required,
/// default?, constraint?, choices?, renamed_from?}]}, parameters in declaration order, defaults as format_value writes
/// them.
std::string describe_json(const RegisteredType& type);

}  // namespace twosq::core
