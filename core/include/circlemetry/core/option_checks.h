// The checks an options struct's Validate() is made of. Each throws InputError
// "<what>: <field> must …" naming the field, so a CLI, a binding and a library caller all report a
// bad option in the same words before any work starts.
#pragma once

#include <string>

namespace circlemetry {

class OptionChecks {
 public:
  // `what` names the options struct in messages ("addendum detector options"); a literal.
  explicit OptionChecks(const char* what) : what_(what) {}

  void Positive(double value, const char* field) const;                      // finite and > 0
  void NonNegative(double value, const char* field) const;                   // finite and ≥ 0
  void Within(double value, double lo, double hi, const char* field) const;  // lo ≤ value ≤ hi
  void AtLeast(long long value, long long lo, const char* field) const;
  void IntWithin(long long value, long long lo, long long hi, const char* field) const;
  // `condition` must hold; `requirement` completes "<what>: " (e.g. "sigma_low must not exceed
  // sigma_high").
  void Require(bool condition, const char* requirement) const;

 private:
  // Each check tests first and formats only when it fails: Validate() also runs at the entry of
  // per-corner functions, thousands of times per frame.
  [[noreturn]] void Fail(const std::string& requirement) const;

  const char* what_;
};

}  // namespace circlemetry
