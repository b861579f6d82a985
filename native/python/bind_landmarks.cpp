// Python bindings of the landmark pass and the kagami-landmarks/1 file: the blocking pass with a
// progress callback that can cancel it, the reader and the freshness check.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <memory>
#include <string>

#include "bindings.hpp"
#include "landmark_progress.hpp"
#include "json_convert.hpp"
#include "kagami/footage.hpp"
#include "kagami/landmarks.hpp"
#include "kagami/shot.hpp"

namespace py = pybind11;

namespace kagami::python {

namespace {

Shot shot_or_raise(const std::string& path) {
  try {
    return load_shot(path);
  } catch (const ShotError& e) {
    throw py::value_error(e.what());
  }
}

std::string str_or_empty(const py::object& o) {
  return o.is_none() ? std::string() : o.cast<std::string>();
}

// The pass, blocking with the GIL released; progress(dict) is called with it held, from the
// calling thread, and cancels the pass by returning False or raising (the exception is
// re-raised once the pass has stopped). Nothing is written when cancelled.
py::object landmarks(const std::string& shot_path, const py::object& out_path,
                     const std::string& model, const py::object& models_dir,
                     const py::object& progress, int threads, bool use_keys) {
  Shot shot = shot_or_raise(shot_path);
  if (!use_keys) shot.keyframes.clear();
  LandmarkOptions options;
  options.variant = model;
  options.models_dir = str_or_empty(models_dir);
  options.threads = threads;
  LandmarkPassFromPython pass(progress, options);
  Landmarks result;
  pass.run([&] {
    result = run_landmarks(shot, options);
    if (!out_path.is_none()) write_landmarks(out_path.cast<std::string>(), result);
  });
  return from_json(landmarks_to_json(result));
}

}  // namespace

void bind_landmarks(py::module_& m) {
  static py::exception<LandmarksError> landmarks_error(m, "LandmarksError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const LandmarksError& e) {
#if PYBIND11_VERSION_HEX >= 0x020C0000
      py::set_error(landmarks_error, e.what());  // 2.12 deprecates exception<T>::operator()
#else
      landmarks_error(e.what());  // Debian 12's pybind11 2.10 has no set_error
#endif
    }
  });

  m.def("landmarks", &landmarks, py::arg("shot_path"), py::arg("out_path") = py::none(),
        py::arg("model") = "full", py::arg("models_dir") = py::none(),
        py::arg("progress") = py::none(), py::arg("threads") = 0, py::arg("use_keys") = true,
        "Runs every frame of the shot's range through the body-landmark network (blocking, the\n"
        "GIL released). model: 'lite', 'full' or 'heavy'; models_dir: the folder of the .onnx\n"
        "files (None: default_models_dir()). progress(dict) with 'stage', 'done', 'total',\n"
        "'fraction', 'message'; returning False or raising cancels (SolveCancelled, or the\n"
        "callback's exception), nothing written. Writes out_path atomically when given.\n"
        "use_keys=False crops from the previous frame and the detector only (the shot's keys\n"
        "are not poses of this person yet, e.g. for Auto Keys on an unkeyed rig).\n"
        "Returns the kagami-landmarks/1 document as a dict. Raises ValueError (bad shot),\n"
        "LandmarksError (a ValueError: models missing, naming the build step), RuntimeError\n"
        "(footage unreadable).");

  m.def("default_models_dir", &default_models_dir,
        "The folder the landmark models are looked for in: $KAGAMI_MODELS, else the build's.");

  m.def(
      "read_landmarks",
      [](const std::string& path) { return from_json(landmarks_to_json(read_landmarks(path))); },
      py::arg("path"),
      "Reads and validates a kagami-landmarks/1 file; LandmarksError with one line naming the\n"
      "file, the field and what is wrong.");

  m.def(
      "landmarks_staleness",
      [](const std::string& path, const std::string& shot_path, const std::string& model,
         const py::object& models_dir) {
        const Shot shot = shot_or_raise(shot_path);
        const LandmarkModels models = find_landmark_models(str_or_empty(models_dir), model);
        return landmarks_staleness(read_landmarks(path), shot, models, path);
      },
      py::arg("path"), py::arg("shot_path"), py::arg("model") = "full",
      py::arg("models_dir") = py::none(),
      "Why the landmarks file does not fit the shot with these models: one line per problem\n"
      "(another footage, another range, another model); [] when it is fresh. LandmarksError\n"
      "when the file is not a valid kagami-landmarks/1 file.");
}

}  // namespace kagami::python
