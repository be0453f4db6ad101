// How messages and logs print numbers and counts, in one place for the SDK, core and every plugin.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "twosq/types.hpp"

namespace twosq {

/// `value` with `significant_digits` significant digits, printf's %g ("0.05", "1e-06", "3.142").
std::string format_number(double value, int significant_digits);
/// "1 restart" / "3 restarts": the count and the noun, with an "s" unless the count is 1.
std::string plural(Index count, const char* noun);
/// The items with `separator` between them: join({"a", "b"}) == "a, b".
std::string join(const std::vector<std::string>& items, std::string_view separator = ", ");
/// A size in bytes with a decimal unit and 3 significant digits: "512 B", "3.89 MB", "1.9 TB".
std::string format_bytes(double bytes);

/// FNV-1a (64 bit) over `size` bytes, continuing from `state` (the standard offset basis starts a hash): the one
/// hash of file contents, cache keys and names.
inline constexpr std::uint64_t kFnv1aOffset = 14695981039346656037ull;
std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t state = kFnv1aOffset);

}  // namespace twosq
