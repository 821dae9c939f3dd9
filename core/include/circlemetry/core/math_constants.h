// Constants every module needs, defined once (C++17 has no std::numbers).
#pragma once

namespace circlemetry {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDegPerRad = 180.0 / kPi;

}  // namespace circlemetry
