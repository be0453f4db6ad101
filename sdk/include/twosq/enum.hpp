// Enums whose values appear in YAML, declared once with their names:
//
//   TWOSQ_ENUM(Metric, cosine, l2);
//
// declares `enum class Metric { cosine, l2 };` and lets twosq::to_string(Metric::l2) == "l2",
// twosq::enum_from_string<Metric>("l2") == Metric::l2 and twosq::enum_names<Metric>() == {"cosine", "l2"}.
// The enumerators are the YAML names (snake_case), numbered from 0 in declaration order; one trailing
// underscore is dropped, for names that are C++ keywords (`auto_` is "auto"). Use the macro at namespace
// scope (its name table is found by argument-dependent lookup).
#pragma once
#include <concepts>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace twosq {

namespace detail {
/// "a, b_c,  d" → {"a", "b_c", "d"} (the stringified enumerator list of TWOSQ_ENUM).
std::vector<std::string> split_enumerators(const char* text);
}  // namespace detail

/// An enum declared with TWOSQ_ENUM.
template <class E>
concept NamedEnum = std::is_enum_v<E> && requires(E e) {
  { twosq_enum_names(e) } -> std::same_as<const std::vector<std::string>&>;
};

/// The names of E's values, in declaration order.
template <NamedEnum E>
const std::vector<std::string>& enum_names() {
  return twosq_enum_names(E{});
}

template <NamedEnum E>
const std::string& to_string(E value) {
  return enum_names<E>().at(static_cast<std::size_t>(value));
}

/// The value named `text`, or nullopt.
template <NamedEnum E>
std::optional<E> enum_from_string(std::string_view text) {
  const auto& names = enum_names<E>();
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == text) return static_cast<E>(i);
  return std::nullopt;
}

}  // namespace twosq

#define TWOSQ_ENUM(NAME, ...)                                                                       \
  enum class NAME { __VA_ARGS__ };                                                                  \
  [[maybe_unused]] inline const std::vector<std::string>& twosq_enum_names(NAME) {                  \
    static const std::vector<std::string> names = ::twosq::detail::split_enumerators(#__VA_ARGS__); \
    return names;                                                                                   \
  }
