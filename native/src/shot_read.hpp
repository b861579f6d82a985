// Reading the shot file's numbers with one-line errors (ShotError "where: what is wrong"); shared
// by the shot reader and the settings table.
#pragma once

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "kagami/settings.hpp"

namespace kagami::shot_read {

// A value as messages quote it, cut to 40 characters.
inline std::string describe(const nlohmann::json& value) {
  std::string s = value.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

inline double finite_number(const nlohmann::json& value, const std::string& where) {
  if (value.is_string() && (value == "NaN" || value == "Infinity" || value == "-Infinity")) {
    throw ShotError(where + ": " + value.get<std::string>() + " is not a finite number");
  }
  if (!value.is_number()) throw ShotError(where + ": must be a number, got " + describe(value));
  const double x = value.get<double>();
  if (!std::isfinite(x)) throw ShotError(where + ": must be a finite number");
  return x;
}

inline int whole_number(const nlohmann::json& value, const std::string& where) {
  const double x = finite_number(value, where);
  if (x != std::floor(x) || std::abs(x) > 1e9) {
    throw ShotError(where + ": must be a whole number, got " + describe(value));
  }
  return static_cast<int>(x);
}

}  // namespace kagami::shot_read
