// How messages and logs print numbers and counts, in one place for the SDK, core and every plugin.
#pragma once
#include <string>

#include "twosq/types.hpp"

namespace twosq {

/// `value` with `significant_digits` significant digits, printf's %g ("0.05", "1e-06", "3.142").
std::string format_number(double value, int significant_digits);
/// "1 restart" / "3 restarts": the count and the noun, with an "s" unless the count is 1.
std::string plural(Index count, const char* noun);

}  // namespace twosq
