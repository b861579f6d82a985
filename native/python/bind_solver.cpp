// Python bindings of the solver: load_shot, the threaded SolveJob (poll / cancel / result) and
// the blocking solve with a progress callback. The solve runs with the GIL released.
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "bindings.hpp"
#include "json_convert.hpp"
#include "kagami/footage.hpp"
#include "kagami/motion.hpp"
#include "kagami/shot.hpp"
#include "kagami/solver.hpp"

namespace py = pybind11;

namespace kagami::python {

namespace {

std::string stage_message(const SolveProgress& p) {
  if (p.stage == "solve" && p.level < 0)
    return "joint refinement, iteration " + std::to_string(p.iteration);
  if (p.stage == "solve") {
    return "pyramid " + std::to_string(p.pyramid) + ", sweep " + std::to_string(p.sweep + 1) +
           ", level " + std::to_string(p.level) + ", iteration " + std::to_string(p.iteration);
  }
  if (p.stage == "footage") return "reading footage";
  if (p.stage == "tracks") return "tracking points (optical flow)";
  return p.stage;
}

std::string progress_message(const SolveProgress& p) {
  if (p.windows <= 1) return stage_message(p);
  return "window " + std::to_string(p.window + 1) + " of " + std::to_string(p.windows) +
         " (frames " + std::to_string(p.window_begin) + "-" + std::to_string(p.window_end) +
         "): " + stage_message(p);
}

py::dict progress_dict(const SolveProgress& p) {
  py::dict d;
  d["stage"] = p.stage;
  d["pyramid"] = p.pyramid;
  d["sweep"] = p.sweep;
  d["level"] = p.level;
  d["iteration"] = p.iteration;
  d["cost"] = p.cost;
  d["fraction"] = p.fraction;
  d["window"] = p.window;
  d["windows"] = p.windows;
  d["message"] = progress_message(p);
  return d;
}

Shot load_or_raise(const std::string& path) {
  try {
    return load_shot(path);
  } catch (const ShotError& e) {
    throw py::value_error(e.what());
  }
}

SolverSettings settings_or_raise(const Shot& shot, const std::string& mode,
                                 const nlohmann::json& settings) {
  try {
    return resolve_settings(shot, mode, settings);
  } catch (const ShotError& e) {
    throw py::value_error(e.what());
  }
}

// Solves in its own std::thread; the Python side polls. Cancel sets a flag the solver checks
// between iterations and waits for the thread, so nothing runs (or gets written) afterwards.
class SolveJob {
 public:
  SolveJob(const std::string& shot_path, bool interpolate_only, const std::string& mode,
           const nlohmann::json& settings, const std::string& motion_path,
           const std::string& landmarks_path, const std::string& models_dir)
      : shot_(load_or_raise(shot_path)),
        settings_(settings_or_raise(shot_, mode, settings)),
        interpolate_only_(interpolate_only),
        motion_path_(motion_path),
        landmarks_path_(landmarks_path),
        models_dir_(models_dir) {}

  ~SolveJob() {
    cancel_ = true;
    if (thread_.joinable()) thread_.join();
  }

  void start() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (state_ != "idle") throw py::value_error("SolveJob.start: the job was already started");
    state_ = "running";
    message_ = "starting";
    thread_ = std::thread([this] { run(); });
  }

  py::dict poll() {
    std::lock_guard<std::mutex> lock(mutex_);
    py::dict d;
    d["state"] = state_ == "idle" ? std::string("idle") : state_;
    d["fraction"] = fraction_;
    d["message"] = message_;
    d["level"] = level_;
    d["iteration"] = iteration_;
    d["cost"] = cost_;
    return d;
  }

  void cancel() {
    cancel_ = true;
    py::gil_scoped_release release;
    if (thread_.joinable()) thread_.join();
    std::lock_guard<std::mutex> lock(mutex_);
    if (state_ == "idle") state_ = "cancelled";
  }

  // Waits up to `timeout` seconds (< 0: forever) for the job to end; returns true when it has.
  bool wait(double timeout) {
    py::gil_scoped_release release;
    const auto until = std::chrono::steady_clock::now() +
                       std::chrono::duration<double>(timeout < 0 ? 1e9 : timeout);
    while (std::chrono::steady_clock::now() < until) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (state_ != "running") break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::lock_guard<std::mutex> lock(mutex_);
    return state_ != "running";
  }

  py::object result() {
    std::string state, message;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      state = state_;
      message = message_;
    }
    if (state == "done") {
      if (thread_.joinable()) {
        py::gil_scoped_release release;
        thread_.join();
      }
      return from_json(result_);
    }
    if (state == "failed") throw std::runtime_error(message);
    if (state == "cancelled") throw Cancelled();
    throw std::runtime_error("SolveJob.result: the job is " + state + ", not done");
  }

 private:
  void run() {
    try {
      SolveOptions options;
      options.interpolate_only = interpolate_only_;
      options.cancel = &cancel_;
      options.landmarks_path = landmarks_path_;
      options.models_dir = models_dir_;
      options.progress = [this](const SolveProgress& p) {
        std::lock_guard<std::mutex> lock(mutex_);
        fraction_ = p.fraction;
        message_ = progress_message(p);
        level_ = p.level;
        iteration_ = p.iteration;
        cost_ = p.cost;
      };
      const Motion motion = solve_motion(shot_, settings_, options);
      if (cancel_) throw Cancelled();
      nlohmann::json j = motion_to_json(shot_.body, motion);
      if (!motion_path_.empty()) write_motion(motion_path_, shot_.body, motion);
      std::lock_guard<std::mutex> lock(mutex_);
      result_ = std::move(j);
      fraction_ = 1.0;
      message_ = "done";
      state_ = "done";
    } catch (const Cancelled&) {
      std::lock_guard<std::mutex> lock(mutex_);
      message_ = "cancelled";
      state_ = "cancelled";
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(mutex_);
      message_ = e.what();
      state_ = "failed";
    }
  }

  const Shot shot_;
  const SolverSettings settings_;
  const bool interpolate_only_;
  const std::string motion_path_, landmarks_path_, models_dir_;
  std::atomic<bool> cancel_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::string state_ = "idle", message_ = "not started";
  double fraction_ = 0, cost_ = 0;
  int level_ = -1, iteration_ = -1;
  nlohmann::json result_;
};

std::string mode_arg(const py::object& mode) {
  return mode.is_none() ? std::string() : mode.cast<std::string>();
}

nlohmann::json settings_arg(const py::object& settings) {
  return settings.is_none() ? nlohmann::json::object() : to_json(settings);
}

// Blocking solve; progress(dict) and cancel() -> bool are called with the GIL held, between
// solver iterations.
py::object solve(const std::string& shot_path, const py::object& motion_path, bool interpolate_only,
                 const py::object& mode, const py::object& progress, const py::object& cancel,
                 const py::object& settings) {
  const Shot shot = load_or_raise(shot_path);
  const SolverSettings s = settings_or_raise(shot, mode_arg(mode), settings_arg(settings));
  std::atomic<bool> cancelled{false};
  std::unique_ptr<py::error_already_set> callback_error;
  SolveOptions options;
  options.interpolate_only = interpolate_only;
  options.cancel = &cancelled;
  if (!progress.is_none() || !cancel.is_none()) {
    options.progress = [&](const SolveProgress& p) {
      py::gil_scoped_acquire acquire;
      try {
        if (!progress.is_none()) progress(progress_dict(p));
        if (!cancel.is_none() && py::bool_(cancel())) cancelled = true;
      } catch (py::error_already_set& e) {
        callback_error = std::make_unique<py::error_already_set>(std::move(e));
        cancelled = true;
      }
    };
  }
  Motion motion;
  {
    py::gil_scoped_release release;
    try {
      motion = solve_motion(shot, s, options);
      if (!motion_path.is_none()) {
        write_motion(motion_path.cast<std::string>(), shot.body, motion);
      }
    } catch (const Cancelled&) {
      if (!callback_error) throw;
    }
  }
  if (callback_error) throw std::move(*callback_error);
  return from_json(motion_to_json(shot.body, motion));
}

}  // namespace

void bind_solver(py::module_& m) {
  static py::exception<Cancelled> cancelled_error(m, "SolveCancelled", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Cancelled& e) {
#if PYBIND11_VERSION_HEX >= 0x020C0000
      py::set_error(cancelled_error, e.what());  // 2.12 deprecates exception<T>::operator()
#else
      cancelled_error(e.what());  // Debian 12's pybind11 2.10 has no set_error
#endif
    } catch (const ShotError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  m.def(
      "load_shot",
      [](const std::string& path) {
        const Shot shot = load_or_raise(path);
        nlohmann::json j = shot_to_json(shot);
        j["solver_settings"] =
            settings_to_json(settings_or_raise(shot, "", nlohmann::json::object()));
        return from_json(j);
      },
      py::arg("path"),
      "Reads and validates a kagami-shot/1 file. Returns it as a dict (footage path resolved,\n"
      "keyframes sorted, plus 'solver_settings': every setting the solve would use).\n"
      "Raises ValueError with one line 'FILE: FIELD: what is wrong'.");

  m.def(
      "solver_settings",
      [](const std::string& mode) { return from_json(settings_to_json(settings_for_mode(mode))); },
      py::arg("mode") = "default",
      "The preset settings of a solver mode ('default' or 'paper'), as a dict.");

  py::class_<SolveJob>(m, "SolveJob",
                       "A solve running in a native thread: start(), poll(), cancel(), result().")
      .def(py::init([](const std::string& shot_path, bool interpolate_only, const py::object& mode,
                       const py::object& settings, const py::object& motion_path,
                       const py::object& landmarks_path, const py::object& models_dir) {
             auto str = [](const py::object& o) {
               return o.is_none() ? std::string() : o.cast<std::string>();
             };
             return std::make_unique<SolveJob>(shot_path, interpolate_only, mode_arg(mode),
                                               settings_arg(settings), str(motion_path),
                                               str(landmarks_path), str(models_dir));
           }),
           py::arg("shot_path"), py::arg("interpolate_only") = false, py::arg("mode") = py::none(),
           py::arg("settings") = py::none(), py::arg("motion_path") = py::none(),
           py::arg("landmarks_path") = py::none(), py::arg("models_dir") = py::none(),
           "Validates the shot (ValueError) and prepares a solve. mode: 'default', 'paper' or\n"
           "None (the shot's own); settings: solver keys overriding the shot's; motion_path:\n"
           "where to write the motion file when done (written atomically); landmarks_path: the\n"
           "kagami-landmarks/1 file the landmark term reads when fresh and else makes (None: made\n"
           "in memory); models_dir: the landmark networks' folder (None: the default).")
      .def("start", &SolveJob::start, "Starts the solve in its own thread.")
      .def("poll", &SolveJob::poll,
           "{'state': 'idle'|'running'|'done'|'failed'|'cancelled', 'fraction': 0-1,\n"
           "'message', 'level', 'iteration', 'cost'}")
      .def("cancel", &SolveJob::cancel,
           "Asks the solve to stop and waits for its thread (returns within about a second);\n"
           "no motion file is written.")
      .def("wait", &SolveJob::wait, py::arg("timeout") = -1.0,
           "Waits up to timeout seconds (< 0: forever); True when the job has ended.")
      .def("result", &SolveJob::result,
           "The motion (kagami-motion/1 dict) when done; RuntimeError with the solver's message\n"
           "when failed, SolveCancelled when cancelled.");

  m.def("solve", &solve, py::arg("shot_path"), py::arg("motion_path") = py::none(),
        py::arg("interpolate_only") = false, py::arg("mode") = py::none(),
        py::arg("progress") = py::none(), py::arg("cancel") = py::none(),
        py::arg("settings") = py::none(),
        "Solves a shot, blocking (the GIL is released while solving). progress(dict) is called\n"
        "between iterations; cancel() returning True stops the solve (SolveCancelled). Writes\n"
        "motion_path atomically when given. Returns the motion as a kagami-motion/1 dict.");
}

}  // namespace kagami::python
