// What the twosq commands share.
#pragma once
#include <string>
#include <string_view>
#include <vector>

#include "twosq/core/registry.hpp"
#include "twosq/error.hpp"

namespace twosq::cli {

/// A bad command line: printed as it is, exit code 2.
struct UsageError : Error {
  using Error::Error;
};

/// The plugin registry (warnings to stderr).
core::Registry load_registry();

/// `twosq grid`: runs an ablation grid (see grid_command.cpp).
int cmd_grid(const std::vector<std::string>& args);

/// `twosq view`: writes a run's viewer page and serves it (see view_command.cpp).
int cmd_view(const std::vector<std::string>& args);

/// The viewer page: HTML with three.js inlined (bundled at build time); empty in a build without the viewer.
std::string_view viewer_page();

}  // namespace twosq::cli
