// Converts between Python objects (dict, list, str, numbers, bool, None) and nlohmann::json, so
// the bindings can take and give the file formats as plain Python dicts.
#pragma once

#include <pybind11/pybind11.h>

#include <nlohmann/json.hpp>
#include <string>

namespace kagami::python {

inline nlohmann::json to_json(const pybind11::handle& obj) {
  namespace py = pybind11;
  if (obj.is_none()) return nullptr;
  if (py::isinstance<py::bool_>(obj)) return obj.cast<bool>();
  if (py::isinstance<py::int_>(obj)) return obj.cast<long long>();
  if (py::isinstance<py::float_>(obj)) return obj.cast<double>();
  if (py::isinstance<py::str>(obj)) return obj.cast<std::string>();
  if (py::isinstance<py::dict>(obj)) {
    nlohmann::json out = nlohmann::json::object();
    for (const auto& item : obj.cast<py::dict>()) {
      out[py::str(item.first).cast<std::string>()] = to_json(item.second);
    }
    return out;
  }
  if (py::isinstance<py::list>(obj) || py::isinstance<py::tuple>(obj)) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& item : obj) out.push_back(to_json(item));
    return out;
  }
  // numpy scalars and other number-like objects
  if (py::hasattr(obj, "__float__")) return obj.cast<double>();
  throw py::type_error("cannot convert a Python " +
                       py::str(obj.get_type().attr("__name__")).cast<std::string>() +
                       " to JSON");
}

inline pybind11::object from_json(const nlohmann::json& j) {
  namespace py = pybind11;
  switch (j.type()) {
    case nlohmann::json::value_t::null:
      return py::none();
    case nlohmann::json::value_t::boolean:
      return py::bool_(j.get<bool>());
    case nlohmann::json::value_t::number_integer:
      return py::int_(j.get<long long>());
    case nlohmann::json::value_t::number_unsigned:
      return py::int_(j.get<unsigned long long>());
    case nlohmann::json::value_t::number_float:
      return py::float_(j.get<double>());
    case nlohmann::json::value_t::string:
      return py::str(j.get<std::string>());
    case nlohmann::json::value_t::array: {
      py::list out;
      for (const auto& item : j) out.append(from_json(item));
      return std::move(out);
    }
    case nlohmann::json::value_t::object: {
      py::dict out;
      for (const auto& item : j.items()) out[py::str(item.key())] = from_json(item.value());
      return std::move(out);
    }
    default:
      return py::none();
  }
}

}  // namespace kagami::python
