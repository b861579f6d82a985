// Reading numbers and vectors from the contract's JSON with messages "where: field: what"; shared
// by the body and pose readers, each throwing its own error type.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace kagami::json_read {

// Deepest nesting a Kagami file may have. The contract's files nest a few levels (a motion's
// report a few more); nlohmann-json copies, compares and prints documents recursively, so a
// 200,000-deep array would overflow the stack long after it was parsed.
constexpr int kMaxJsonDepth = 100;

// Parses `text`, throwing Error("<where>: nested deeper than 100 levels") for a deeper document,
// Error("<where>: is not valid JSON (number overflow ...)") for a number beyond a double, and
// nlohmann::json::parse_error for other text that is not JSON.
template <class Error>
nlohmann::json parse_bounded(const std::string& text, const std::string& where) {
  const nlohmann::json::parser_callback_t limit =
      [&where](int depth, nlohmann::json::parse_event_t event, nlohmann::json&) {
        if (depth >= kMaxJsonDepth && (event == nlohmann::json::parse_event_t::object_start ||
                                       event == nlohmann::json::parse_event_t::array_start)) {
          throw Error(where + ": nested deeper than " + std::to_string(kMaxJsonDepth) +
                      " levels of arrays and objects (not a Kagami file?)");
        }
        return true;
      };
  try {
    return nlohmann::json::parse(text, limit);
  } catch (const nlohmann::json::out_of_range& e) {
    // A number beyond a double ("1e400") is reported this way, not as a parse error.
    const std::string what = e.what();
    const size_t bracket = what.find("] ");
    throw Error(where + ": is not valid JSON (" +
                (bracket == std::string::npos ? what : what.substr(bracket + 2)) + ")");
  }
}

// A JSON value as messages quote it: at most 40 characters.
inline std::string describe(const nlohmann::json& value) {
  std::string s = value.dump();
  if (s.size() > 40) s = s.substr(0, 37) + "...";
  return s;
}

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
  if (!j.is_number()) fail<Error>(where, field, "must be a number, got " + describe(j));
  const double x = j.get<double>();
  if (!std::isfinite(x)) fail<Error>(where, field, "must be finite, got " + fmt(x));
  return x;
}

template <class Error>
Eigen::Vector3d read_vec3(const nlohmann::json& j, const std::string& where,
                          const std::string& field) {
  if (!j.is_array() || j.size() != 3)
    fail<Error>(where, field, "must be an array of 3 numbers, got " + describe(j));
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k)
    v(k) = read_number<Error>(j[k], where, field + "[" + std::to_string(k) + "]");
  return v;
}

}  // namespace kagami::json_read
