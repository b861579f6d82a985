// pybind11 module: converts types and forwards calls to the Kagami core; no logic lives here.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "kagami/version.hpp"

namespace py = pybind11;

PYBIND11_MODULE(kagami_native, m) {
  m.doc() = "Kagami native core: body model, inverse dynamics and the motion solver.";
  m.def("version", &kagami::version, "Version string of the native core.");
  kagami::python::bind_body(m);
  kagami::python::bind_solver(m);
  kagami::python::bind_landmarks(m);
  kagami::python::bind_autopose(m);
  kagami::python::bind_calibrate(m);
  kagami::python::bind_footage(m);
}
