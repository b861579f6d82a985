// Declarations of the per-part binding functions that make up the kagami_native module.
#pragma once

#include <pybind11/pybind11.h>

namespace kagami::python {
void bind_body(pybind11::module_& m);       // bind_body.cpp: body, poses, kinematics, dynamics
void bind_solver(pybind11::module_& m);     // bind_solver.cpp: shots, solving, motion files
void bind_landmarks(pybind11::module_& m);  // bind_landmarks.cpp: the landmark pass and file
void bind_autopose(pybind11::module_& m);   // bind_autopose.cpp: the rig fitted to landmarks
void bind_calibrate(pybind11::module_& m);  // bind_calibrate.cpp: camera from the person
void bind_footage(pybind11::module_& m);    // bind_footage.cpp: footage timing, constant-rate copy
}  // namespace kagami::python
