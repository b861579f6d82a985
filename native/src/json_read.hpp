// Reading numbers and vectors from the contract's JSON with messages "where: field: what"; shared
// by the body and pose readers, each throwing its own error type.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace kagami::json_read {

// A number as error messages print it (6 significant digits).
inline std::string fmt(double x) {
  std::ostringstream s;
  s.precision(6);
  s << x;
  return s.str();
}

// Throws Error("where: field: what"); an empty where drops its prefix.
template <class Error>
[[noreturn]] void fail(const std::string& where, const std::string& field,
                       const std::string& what) {
  throw Error((where.empty() ? "" : where + ": ") + field + ": " + what);
}

template <class Error>
double read_number(const nlohmann::json& j, const std::string& where, const std::string& field) {
  if (!j.is_number()) fail<Error>(where, field, "must be a number, got " + j.dump());
  const double x = j.get<double>();
  if (!std::isfinite(x)) fail<Error>(where, field, "must be finite, got " + fmt(x));
  return x;
}

template <class Error>
Eigen::Vector3d read_vec3(const nlohmann::json& j, const std::string& where,
                          const std::string& field) {
  if (!j.is_array() || j.size() != 3)
    fail<Error>(where, field, "must be an array of 3 numbers, got " + j.dump());
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k)
    v(k) = read_number<Error>(j[k], where, field + "[" + std::to_string(k) + "]");
  return v;
}

}  // namespace kagami::json_read
