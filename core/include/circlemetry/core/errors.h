// Error conventions (docs/conventions.md): invalid input throws InputError (a std::invalid_argument
// whose message names the input); expected numerical failure is a status/optional with a reason.
#pragma once

#include <stdexcept>
#include <string>

namespace circlemetry {

// Raised for bad user input: a missing or corrupt file, a malformed field, a spec that does not
// match the data. The message always names the input (file, field or argument).
class InputError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace circlemetry
