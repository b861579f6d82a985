// A landmark pass driven from Python: the caller's progress(dict) callback (called with the GIL
// held; returning False or raising cancels the pass) wired into LandmarkOptions, and the pass run
// with the GIL released, re-raising the callback's exception once the pass has stopped.
#pragma once

#include <pybind11/pybind11.h>

#include <atomic>
#include <memory>
#include <string>
#include <utility>

#include "kagami/footage.hpp"
#include "kagami/landmarks.hpp"

namespace kagami::python {

// The progress report as the add-on reads it: stage, done, total, fraction, message.
inline pybind11::dict landmark_progress_dict(const LandmarkProgress& p) {
  pybind11::dict d;
  d["stage"] = p.stage;
  d["done"] = p.done;
  d["total"] = p.total;
  d["fraction"] = p.fraction;
  d["message"] = p.stage == "models" ? std::string("loading the landmark networks")
                                     : "landmarks: " + std::to_string(p.done) + " / " +
                                           std::to_string(p.total) + " frames";
  return d;
}

class LandmarkPassFromPython {
 public:
  // Sets options.cancel (and options.progress unless `progress` is None); both refer to this.
  LandmarkPassFromPython(const pybind11::object& progress, LandmarkOptions& options)
      : progress_(progress) {
    options.cancel = &cancelled_;
    if (progress_.is_none()) return;
    options.progress = [this](const LandmarkProgress& p) {
      pybind11::gil_scoped_acquire acquire;
      try {
        const pybind11::object answer = progress_(landmark_progress_dict(p));
        if (!answer.is_none() && !pybind11::bool_(answer)) cancelled_ = true;
      } catch (pybind11::error_already_set& e) {
        callback_error_ = std::make_unique<pybind11::error_already_set>(std::move(e));
        cancelled_ = true;
      }
    };
  }
  // Runs pass() with the GIL released. A cancel the callback asked for raises Cancelled; one
  // the callback's exception caused re-raises that exception.
  template <class Pass>
  void run(Pass&& pass) {
    {
      pybind11::gil_scoped_release release;
      try {
        pass();
      } catch (const Cancelled&) {
        if (!callback_error_) throw;
      }
    }
    if (callback_error_) throw std::move(*callback_error_);
  }

 private:
  pybind11::object progress_;
  std::atomic<bool> cancelled_{false};
  std::unique_ptr<pybind11::error_already_set> callback_error_;
};

}  // namespace kagami::python
