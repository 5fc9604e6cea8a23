#pragma once
// Mathematical constants shared by every module (defined once, here in core).

namespace blort {

inline constexpr double kPi = 3.14159265358979323846;

}  // namespace blort
