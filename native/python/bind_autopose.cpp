// Python binding of Auto Pose: the rig fitted to one frame of a kagami-landmarks/1 file.
#include <pybind11/pybind11.h>

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "bindings.hpp"
#include "json_convert.hpp"
#include "kagami/autopose.hpp"
#include "kagami/body.hpp"
#include "kagami/camera.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/pose.hpp"

namespace py = pybind11;

namespace kagami::python {

namespace {

// PoseFitOptions from a dict of its fields (unknown names refused, so a typo is not ignored).
PoseFitOptions fit_options(const py::object& given) {
  PoseFitOptions o;
  if (given.is_none()) return o;
  const std::vector<std::pair<const char*, double*>> fields = {
      {"min_visibility", &o.min_visibility}, {"pixel_sigma", &o.pixel_sigma},
      {"world_sigma", &o.world_sigma},       {"prior_weight", &o.prior_weight},
      {"prior_position_sigma", &o.prior_position_sigma},
      {"rest_weight", &o.rest_weight},       {"floor_sigma", &o.floor_sigma},
      {"floor_z", &o.floor_z}};
  for (const auto& item : given.cast<py::dict>()) {
    const std::string name = py::str(item.first);
    if (name == "max_iterations") {
      o.max_iterations = item.second.cast<int>();
      continue;
    }
    auto it = std::find_if(fields.begin(), fields.end(), [&](const auto& f) { return name == f.first; });
    if (it == fields.end()) throw py::value_error("options: no Auto Pose option '" + name + "'");
    *it->second = item.second.cast<double>();
  }
  return o;
}

py::dict pose_from_landmarks(const std::string& landmarks_path, int frame, const py::dict& body,
                             const py::dict& camera, const py::object& prior,
                             const py::object& options) {
  Model model;
  Camera cam;
  Pose prior_pose;
  const PoseFitOptions fit_opts = fit_options(options);
  try {
    model = body_from_json(to_json(body));
    cam = camera_from_json(to_json(camera), "camera");
    if (!prior.is_none()) prior_pose = pose_from_json(model, to_json(prior), "prior");
  } catch (const std::runtime_error& e) {
    throw py::value_error(e.what());
  }
  const Landmarks lm = read_landmarks(landmarks_path);
  const LandmarkFrame* f = lm.find(frame);
  if (!f)
    throw py::value_error(landmarks_path + ": frame " + std::to_string(frame) +
                          " is outside the landmarks' range " + std::to_string(lm.frame_begin) +
                          "-" + std::to_string(lm.frame_end));
  PoseFitResult r;
  try {
    r = fit_pose_to_landmarks(model, cam, landmark_observation(*f), prior.is_none() ? nullptr : &prior_pose,
                              fit_opts);
  } catch (const PoseFitError& e) {
    throw py::value_error("frame " + std::to_string(frame) + ": " + e.what());
  }
  py::dict out;
  out["pose"] = from_json(pose_to_json(model, r.pose));
  out["landmarks_used"] = r.landmarks_used;
  out["rms_px"] = r.rms_px;
  out["swapped"] = r.swapped;
  py::list notes;
  for (const std::string& n : r.notes) notes.append(n);
  out["notes"] = notes;
  return out;
}

}  // namespace

void bind_autopose(py::module_& m) {
  m.def("pose_from_landmarks", &pose_from_landmarks, py::arg("landmarks_path"), py::arg("frame"),
        py::arg("body"), py::arg("camera"), py::arg("prior") = py::none(), py::arg("options") = py::none(),
        "Fits the body (a kagami body dict) seen by camera (the shot's camera dict) to frame's\n"
        "landmarks in a kagami-landmarks/1 file. prior: the pose the neighbouring keys give at\n"
        "that frame (contract pose dict) or None; it decides which way the person faces.\n"
        "options: a dict of PoseFitOptions fields (pixel_sigma, world_sigma, prior_weight, ...)\n"
        "to override the defaults.\n"
        "Returns {'pose', 'landmarks_used', 'rms_px', 'swapped', 'notes'}. ValueError with one\n"
        "line when the frame has no person, too few landmarks, or the inputs are invalid.");
}

}  // namespace kagami::python
