// One table of names per enum whose values appear outside C++ (files, CLI options, JSON lines,
// Python). ToString, the parser, a CLI option's choices and the Python enum all read the table,
// so a value cannot be spelled two ways and a new value needs one new line.
//
// An enum opts in with a specialisation next to its declaration:
//
//   template <>
//   struct EnumNameTable<SubpixelMethod> {
//     static constexpr std::string_view kWhat = "sub-pixel method";  // for error messages
//     static constexpr std::array<std::pair<SubpixelMethod, std::string_view>, 3> kNames = {{
//         {SubpixelMethod::kNone, "none"}, ...}};
//   };
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "circlemetry/core/errors.h"

namespace circlemetry {

template <typename Enum>
struct EnumNameTable;

// The value's name; "?" for a value outside the table (a cast from a bad integer).
template <typename Enum>
std::string EnumName(Enum value) {
  for (const auto& entry : EnumNameTable<Enum>::kNames)
    if (entry.first == value) return std::string(entry.second);
  return "?";
}

// Every name, in the table's order (a CLI option's choices, the Python enum's values).
template <typename Enum>
std::vector<std::string> EnumNames() {
  std::vector<std::string> names;
  for (const auto& entry : EnumNameTable<Enum>::kNames) names.emplace_back(entry.second);
  return names;
}

// The value named `name`; InputError "<what> '<name>': expected a, b or c" otherwise.
template <typename Enum>
Enum EnumFromName(const std::string& name) {
  for (const auto& entry : EnumNameTable<Enum>::kNames)
    if (entry.second == name) return entry.first;
  const auto& names = EnumNameTable<Enum>::kNames;
  std::string expected;
  for (size_t i = 0; i < names.size(); ++i) {
    if (i > 0) expected += i + 1 == names.size() ? " or " : ", ";
    expected += names[i].second;
  }
  throw InputError(std::string(EnumNameTable<Enum>::kWhat) + " '" + name + "': expected " +
                   expected);
}

}  // namespace circlemetry
