// Python binding of camera from the person: the footage's camera from a walking person of known
// height (blocking, the GIL released, a progress callback that can cancel it).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <memory>
#include <string>

#include "bindings.hpp"
#include "landmark_progress.hpp"
#include "json_convert.hpp"
#include "kagami/atomic_file.hpp"
#include "kagami/calibrate.hpp"
#include "kagami/footage.hpp"
#include "kagami/motion.hpp"

namespace py = pybind11;

namespace kagami::python {

namespace {

py::object camera_from_person(const std::string& footage, double height, int first_frame,
                              const py::object& frames, const py::object& landmarks_path,
                              bool remake_stale, const py::object& focal_px,
                              const std::string& model, const py::object& models_dir,
                              const py::object& progress, int threads, const py::object& out_path) {
  CameraFromFootageOptions o;
  o.footage = footage;
  o.first_frame = first_frame;
  if (!frames.is_none()) {
    const auto range = frames.cast<std::pair<int, int>>();
    if (range.second < range.first) {
      throw py::value_error("frames: the last frame comes before the first");
    }
    o.frame_begin = range.first;
    o.frame_end = range.second;
  }
  if (!landmarks_path.is_none()) o.landmarks = landmarks_path.cast<std::string>();
  o.remake_stale = remake_stale;
  o.camera.height_m = height;
  if (!focal_px.is_none()) o.camera.focal_px = focal_px.cast<double>();
  o.landmark_options.variant = model;
  if (!models_dir.is_none()) o.landmark_options.models_dir = models_dir.cast<std::string>();
  o.landmark_options.threads = threads;
  LandmarkPassFromPython pass(progress, o.landmark_options);
  nlohmann::json doc;
  pass.run([&] {
    const CameraFromFootage run = camera_from_footage(o);
    doc = camera_from_person_to_json(run, o.camera);
    if (!out_path.is_none()) write_json_atomically(out_path.cast<std::string>(), doc);
  });
  return from_json(doc);
}

}  // namespace

void bind_calibrate(py::module_& m) {
  static py::exception<CalibrationError> calibration_error(m, "CalibrationError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const CalibrationError& e) {
#if PYBIND11_VERSION_HEX >= 0x020C0000
      py::set_error(calibration_error, e.what());
#else
      calibration_error(e.what());
#endif
    }
  });

  m.def("camera_from_person", &camera_from_person, py::arg("footage"), py::arg("height"),
        py::arg("first_frame") = 1, py::arg("frames") = py::none(),
        py::arg("landmarks_path") = py::none(), py::arg("remake_stale") = false,
        py::arg("focal_px") = py::none(), py::arg("model") = "full",
        py::arg("models_dir") = py::none(), py::arg("progress") = py::none(),
        py::arg("threads") = 0, py::arg("out_path") = py::none(),
        "The footage's camera from the person walking in it (standing height `height`, metres)\n"
        "on a flat floor (blocking, the GIL released). frames: (first, last) or None for the\n"
        "whole footage, whose first image is frame first_frame. landmarks_path: a\n"
        "kagami-landmarks/1 file of this footage covering the frames to use, else the pass\n"
        "runs and writes it there (remake_stale=True: a file that does not fit is made again\n"
        "instead of refused). focal_px: the focal length when known (held fixed).\n"
        "progress(dict) as for landmarks(); returning False or raising cancels (SolveCancelled,\n"
        "or the callback's exception), nothing written. Returns the kagami-camera/1 document\n"
        "(its 'camera' is a shot's camera dict); writes it to out_path atomically when given.\n"
        "Raises CalibrationError (a ValueError) naming what the footage lacks, LandmarksError,\n"
        "RuntimeError (footage unreadable).");

  m.def(
      "standing_height",
      [](const py::dict& body) {
        Model model;
        try {
          model = body_from_json(to_json(body));
        } catch (const BodyError& e) {
          throw py::value_error(e.what());
        }
        return standing_height(model);
      },
      py::arg("body"),
      "The standing height (floor to crown, metres) of the person a body dict stands for: its\n"
      "rest pose's extent over 0.984 (the default body's toe clearance); default_body(h) gives h.");
}

}  // namespace kagami::python
