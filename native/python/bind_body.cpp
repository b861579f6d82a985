// Python bindings of the body model, poses and forward kinematics (dicts in the file formats).
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "json_convert.hpp"
#include "kagami/body.hpp"
#include "kagami/kinematics.hpp"
#include "kagami/pose.hpp"

namespace py = pybind11;

namespace kagami::python {

namespace {

Model model_from_dict(const py::dict& body) {
  try {
    return body_from_json(to_json(body));
  } catch (const BodyError& e) {
    throw py::value_error(e.what());
  }
}

py::dict kinematics_dict(const py::dict& body, const py::dict& pose) {
  const Model model = model_from_dict(body);
  Pose p;
  try {
    p = pose_from_json(model, to_json(pose), "pose");
  } catch (const PoseError& e) {
    throw py::value_error(e.what());
  }
  Kinematics kin;
  forward_kinematics(model, p, kin);
  py::dict joints, tips;
  for (int i = 0; i < model.size(); ++i) {
    const auto& name = model.links[i].name;
    joints[py::str(name)] = py::make_tuple(kin.joint[i].x(), kin.joint[i].y(), kin.joint[i].z());
    tips[py::str(name)] = py::make_tuple(kin.tip[i].x(), kin.tip[i].y(), kin.tip[i].z());
  }
  py::dict out;
  out["joints"] = joints;
  out["tips"] = tips;
  return out;
}

}  // namespace

void bind_body(py::module_& m) {
  m.def(
      "default_body",
      [](double height, double mass) {
        if (!(height > 0.5 && height < 3.0)) {
          throw py::value_error("default_body: height must be between 0.5 and 3 m");
        }
        if (!(mass > 5.0 && mass < 500.0)) {
          throw py::value_error("default_body: mass must be between 5 and 500 kg");
        }
        return from_json(body_to_json(default_body(height, mass)));
      },
      py::arg("height") = 1.75, py::arg("mass") = 70.0,
      "The 17-link default body (the shot's \"body\" object) for a person of this height (m) and "
      "mass (kg): de Leva 1996 segment masses, cylinder inertias.");
  m.def(
      "validate_body",
      [](const py::dict& body) {
        const Model model = model_from_dict(body);
        return from_json(body_to_json(model));
      },
      py::arg("body"),
      "Validates a \"body\" object; returns it completed (masses filled in). Raises ValueError "
      "naming the link and field that is wrong.");
  m.def("forward_kinematics", &kinematics_dict, py::arg("body"), py::arg("pose"),
        "World joint positions and cylinder tips of every link for a contract pose: "
        "{\"joints\": {link: (x, y, z)}, \"tips\": {link: (x, y, z)}}.");
}

}  // namespace kagami::python
