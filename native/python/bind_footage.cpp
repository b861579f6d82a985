// Python bindings of footage timing: the probe, the constant-rate copy of variable-rate video and
// the solver's decoded images of a frame range. Blocking with the GIL released; a progress
// callback returning False cancels (SolveCancelled), as the landmark pass does.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <cstring>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <string>

#include "bindings.hpp"
#include "kagami/footage.hpp"
#include "kagami/footage_timing.hpp"

namespace py = pybind11;

namespace kagami::python {

namespace {

py::dict timing_dict(const FootageTiming& t) {
  py::dict d;
  d["image_sequence"] = t.image_sequence;
  d["width"] = t.width;
  d["height"] = t.height;
  d["decoded_count"] = t.decoded_count;
  d["container_count"] = t.container_count;
  d["nominal_fps"] = t.nominal_fps;
  d["mean_fps"] = t.mean_fps;
  d["timestamps"] = t.timestamps;
  d["untimed_tail"] = t.untimed_tail;
  d["min_step"] = t.min_step;
  d["max_step"] = t.max_step;
  d["median_step"] = t.median_step;
  d["variable_rate"] = t.variable_rate;
  d["variable_reason"] = t.variable_reason;
  return d;
}

FootageTiming timing_from_dict(const py::dict& d) {
  FootageTiming t;
  t.image_sequence = d["image_sequence"].cast<bool>();
  t.width = d["width"].cast<int>();
  t.height = d["height"].cast<int>();
  t.decoded_count = d["decoded_count"].cast<int>();
  t.container_count = d["container_count"].cast<int>();
  t.nominal_fps = d["nominal_fps"].cast<double>();
  t.mean_fps = d["mean_fps"].cast<double>();
  t.timestamps = d["timestamps"].cast<std::vector<double>>();
  if (static_cast<int>(t.timestamps.size()) != t.decoded_count && !t.image_sequence) {
    throw py::value_error("timing: 'timestamps' must hold one time per decoded image");
  }
  return t;
}

// Runs `work(cancel, progress)` with the GIL released; progress(fraction) reaches the Python
// callback (GIL held) as {"stage", "fraction", "message"}, whose False or exception cancels.
template <class Work>
void run_with_progress(const py::object& progress, const std::string& stage, Work work) {
  std::atomic<bool> cancelled{false};
  std::unique_ptr<py::error_already_set> callback_error;
  std::function<void(double)> report;
  if (!progress.is_none()) {
    report = [&](double fraction) {
      py::gil_scoped_acquire acquire;
      try {
        py::dict d;
        d["stage"] = stage;
        d["fraction"] = fraction;
        d["message"] = stage + " " + std::to_string(static_cast<int>(100 * fraction)) + "%";
        const py::object answer = progress(d);
        if (!answer.is_none() && !py::bool_(answer)) cancelled = true;
      } catch (py::error_already_set& e) {
        callback_error = std::make_unique<py::error_already_set>(std::move(e));
        cancelled = true;
      }
    };
  }
  {
    py::gil_scoped_release release;
    try {
      work(&cancelled, report);
    } catch (const Cancelled&) {
      if (!callback_error) throw;
    } catch (const FootageError& e) {
      if (!callback_error) throw py::value_error(e.what());
    }
  }
  if (callback_error) throw std::move(*callback_error);
}

py::dict footage_timing(const std::string& path, int first_frame, const py::object& progress) {
  FootageTiming timing;
  run_with_progress(progress, "reading the footage's frames",
                    [&](const std::atomic<bool>* cancel, const std::function<void(double)>& p) {
                      timing = probe_footage_timing(path, first_frame, cancel, p);
                    });
  return timing_dict(timing);
}

py::dict conform(const std::string& path, const std::string& folder, const py::object& timing,
                 double rate, const std::string& image_format, int first_number,
                 const py::object& progress) {
  FootageTiming t;
  if (timing.is_none()) {
    run_with_progress(progress, "reading the footage's frames",
                      [&](const std::atomic<bool>* cancel, const std::function<void(double)>& p) {
                        t = probe_footage_timing(path, 1, cancel, p);
                      });
  } else {
    t = timing_from_dict(timing.cast<py::dict>());
  }
  ConformOptions options;
  options.rate = rate;
  options.image_format = image_format;
  options.first_number = first_number;
  ConformedFootage out;
  run_with_progress(progress, "writing the constant-rate copy",
                    [&](const std::atomic<bool>* cancel, const std::function<void(double)>& p) {
                      out = conform_footage(path, t, folder, options, cancel, p);
                    });
  py::dict d;
  d["folder"] = out.folder;
  d["pattern"] = out.pattern;
  d["rate"] = out.rate;
  d["frames"] = out.frames;
  d["source_images"] = out.source_images;
  return d;
}

// An 8-bit (or 16-bit, or float) image as numpy: H x W x 3 RGB (4: RGBA), or H x W for grey.
py::array image_array(const cv::Mat& image) {
  cv::Mat rgb;
  if (image.channels() == 3) {
    cv::cvtColor(image, rgb, cv::COLOR_BGR2RGB);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, rgb, cv::COLOR_BGRA2RGBA);
  } else {
    rgb = image.clone();
  }
  std::vector<py::ssize_t> shape = {rgb.rows, rgb.cols};
  if (rgb.channels() > 1) shape.push_back(rgb.channels());
  auto make = [&](auto tag) {
    using T = decltype(tag);
    py::array_t<T> a(shape);
    const size_t row = static_cast<size_t>(rgb.cols) * rgb.channels() * sizeof(T);
    for (int y = 0; y < rgb.rows; ++y) {
      std::memcpy(reinterpret_cast<char*>(a.mutable_data()) + y * row, rgb.ptr(y), row);
    }
    return py::array(a);
  };
  if (rgb.depth() == CV_8U) return make(uint8_t{});
  if (rgb.depth() == CV_16U) return make(uint16_t{});
  cv::Mat f;
  rgb.convertTo(f, CV_32F);
  rgb = f;
  return make(float{});
}

py::list footage_images(const std::string& path, int first_frame, int frame_begin, int frame_end) {
  std::vector<cv::Mat> images;
  {
    py::gil_scoped_release release;
    try {
      for_each_footage_image(path, first_frame, frame_begin, frame_end, nullptr,
                             [&](int, const cv::Mat& image) { images.push_back(image.clone()); });
    } catch (const FootageError& e) {
      throw py::value_error(e.what());
    }
  }
  py::list out;
  for (const cv::Mat& image : images) out.append(image_array(image));
  return out;
}

}  // namespace

void bind_footage(py::module_& m) {
  m.def("footage_timing", &footage_timing, py::arg("path"), py::arg("first_frame") = 1,
        py::arg("progress") = py::none(),
        "Decodes the footage once: {'decoded_count', 'container_count', 'nominal_fps',\n"
        "'mean_fps', 'timestamps' (s from the first image, one per decoded image; a video),\n"
        "'untimed_tail', 'min_step', 'max_step', 'median_step', 'variable_rate',\n"
        "'variable_reason', 'image_sequence', 'width', 'height'}. progress(dict) returning\n"
        "False cancels (SolveCancelled). ValueError when the footage cannot be read.");
  m.def("conform_rate", &conform_rate, py::arg("mean_fps"),
        "The rate a constant-rate copy gets: 24, 25, 30, 50 or 60 within 5 % of the mean rate,\n"
        "else the nearest whole rate.");
  m.def("conform_map", &conform_map, py::arg("timestamps"), py::arg("rate"),
        "Per frame of a constant-rate copy, the index of the image nearest its time.");
  m.def("conform_folder", &conform_folder_for, py::arg("footage"), py::arg("rate"),
        "Where a constant-rate copy goes: '<footage's folder>/<name>_kagami_<rate>fps'.");
  m.def("conform_footage", &conform, py::arg("path"), py::arg("folder"),
        py::arg("timing") = py::none(), py::arg("rate") = 0.0, py::arg("image_format") = "jpg",
        py::arg("first_number") = 1, py::arg("progress") = py::none(),
        "Writes a constant-rate copy of a video as folder/frame_%05d.jpg (or .png) numbered from\n"
        "first_number, plus folder/conformed.json; complete or not at all (a temporary folder\n"
        "renamed when done). timing: footage_timing()'s dict (None: probed here); rate 0: the\n"
        "conform_rate of its mean rate. Returns {'folder', 'pattern', 'rate', 'frames',\n"
        "'source_images'}. progress(dict) returning False cancels (SolveCancelled).");
  m.def("footage_images", &footage_images, py::arg("path"), py::arg("first_frame"),
        py::arg("frame_begin"), py::arg("frame_end"),
        "The images the solver decodes for frames [frame_begin, frame_end] (the footage's image\n"
        "0 is frame first_frame), as numpy arrays H x W x 3, RGB, 8-bit for most footage.");
}

}  // namespace kagami::python
