#include "circlemetry/core/option_checks.h"

#include <cmath>
#include <cstdio>

#include "circlemetry/core/errors.h"

namespace circlemetry {
namespace {

std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

void OptionChecks::Positive(double value, const char* field) const {
  if (!(value > 0.0 && std::isfinite(value)))
    Fail(std::string(field) + " must be a positive number, got " + Number(value));
}

void OptionChecks::NonNegative(double value, const char* field) const {
  if (!(value >= 0.0 && std::isfinite(value)))
    Fail(std::string(field) + " must be a number ≥ 0, got " + Number(value));
}

void OptionChecks::Within(double value, double lo, double hi, const char* field) const {
  if (!(value >= lo && value <= hi)) {
    Fail(std::string(field) + " must be in [" + Number(lo) + ", " + Number(hi) + "], got " +
         Number(value));
  }
}

void OptionChecks::AtLeast(long long value, long long lo, const char* field) const {
  if (value < lo) {
    Fail(std::string(field) + " must be at least " + std::to_string(lo) + ", got " +
         std::to_string(value));
  }
}

void OptionChecks::IntWithin(long long value, long long lo, long long hi, const char* field) const {
  if (value < lo || value > hi) {
    Fail(std::string(field) + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
         "], got " + std::to_string(value));
  }
}

void OptionChecks::Require(bool condition, const char* requirement) const {
  if (!condition) Fail(requirement);
}

void OptionChecks::Fail(const std::string& requirement) const {
  throw InputError(std::string(what_) + ": " + requirement);
}

}  // namespace circlemetry
