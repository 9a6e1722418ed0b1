// The Python module `srslam`: srslam::System over numpy images (apps/system/include/srslam/system.hpp).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <mutex>
#include <string>

#include "srslam/system.hpp"

namespace py = pybind11;

namespace {

// A System is used by one thread at a time (srslam/system.hpp). Its calls run without the GIL,
// so two Python threads could otherwise reach one System together: each call takes its lock.
struct PySystem {
  srslam::System system;
  std::mutex mutex;
};

// `f(system)` under the System's lock, without the GIL (taken back before Python objects are made).
template <typename F>
auto locked(PySystem& p, F&& f) -> decltype(f(p.system)) {
  py::gil_scoped_release release;
  std::lock_guard<std::mutex> lock(p.mutex);
  return f(p.system);
}

py::array_t<double> to_numpy(const srslam::Pose4d& T) {
  py::array_t<double> a({4, 4});
  auto m = a.mutable_unchecked<2>();
  for (py::ssize_t r = 0; r < 4; ++r)
    for (py::ssize_t c = 0; c < 4; ++c) m(r, c) = T(r, c);
  return a;
}

// A view of the caller's pixels (never written: System::track copies what it keeps). Any
// uint8 array of shape H×W or H×W×3 is taken, read-only and strided ones included; a
// non-contiguous one is copied first.
srslam::FrameResult track(PySystem& system, const py::array& image, double t_s) {
  if (!py::dtype::of<uint8_t>().equal(image.dtype()))
    throw py::value_error("track: the image must be a uint8 array (H×W grey or H×W×3 BGR), got dtype " +
                          py::str(image.dtype()).cast<std::string>());
  const auto pixels = py::array_t<uint8_t, py::array::c_style>::ensure(image);
  if (!pixels) throw py::value_error("track: the image could not be read as a uint8 array");
  const bool gray = pixels.ndim() == 2;
  if (!gray && !(pixels.ndim() == 3 && pixels.shape(2) == 3))
    throw py::value_error("track: the image must be H×W (grey) or H×W×3 (BGR), got " +
                          std::to_string(pixels.ndim()) + " dimensions");
  const cv::Mat view(static_cast<int>(pixels.shape(0)), static_cast<int>(pixels.shape(1)), gray ? CV_8UC1 : CV_8UC3,
                     const_cast<uint8_t*>(pixels.data()), static_cast<size_t>(pixels.strides(0)));
  // `pixels` outlives the call: the GIL may go while the frame is tracked.
  return locked(system, [&](srslam::System& s) { return s.track(view, t_s); });
}

}  // namespace

PYBIND11_MODULE(srslam, m) {
  m.doc() = "srslam: square-root UKF submap monocular SLAM. System(calib).track(image, t) per frame, "
            "then finish() and save(folder).";
  py::register_exception<srslam::Error>(m, "Error", PyExc_RuntimeError);

  py::class_<srslam::FrameResult>(m, "FrameResult")
      .def_readonly("tracked", &srslam::FrameResult::tracked)
      .def_readonly("submap", &srslam::FrameResult::submap)
      .def_property_readonly("T_world_camera", [](const srslam::FrameResult& r) { return to_numpy(r.T_world_camera); },
                             "4×4 camera-to-world pose (NaN when the frame's submap has no place in the world yet)")
      .def("__repr__", [](const srslam::FrameResult& r) {
        return "FrameResult(tracked=" + std::string(r.tracked ? "True" : "False") + ", submap=" +
               std::to_string(r.submap) + ")";
      });

  py::class_<PySystem>(m, "System")
      .def(py::init([](const std::string& calib, const std::string& config, const std::string& output_dir,
                       bool deterministic) {
             return new PySystem{srslam::System(calib, srslam::SystemOptions{config, output_dir, deterministic}), {}};
           }),
           py::arg("calib"), py::arg("config") = "", py::arg("output_dir") = "", py::arg("deterministic") = false)
      .def("track", &track, py::arg("image"), py::arg("t"),
           "One frame: a uint8 numpy array, H×W grey or H×W×3 BGR, and its time in seconds.")
      .def("finish", [](PySystem& p) { locked(p, [](srslam::System& s) { s.finish(); }); })
      .def("save", [](PySystem& p, const std::string& dir) { locked(p, [&](srslam::System& s) { s.save(dir); }); },
           py::arg("output_dir"))
      .def("trajectory",
           [](PySystem& p) {
             const auto poses = locked(p, [](srslam::System& s) { return s.trajectory(); });
             py::list out;
             for (const srslam::StampedCameraPose& p : poses)
               out.append(py::make_tuple(p.t_s, to_numpy(p.T_world_camera)));
             return out;
           },
           "Every frame so far as (t, 4×4 camera-to-world pose).")
      .def("map_points",
           [](PySystem& p) {
             const std::vector<srslam::Point3d> points = locked(p, [](srslam::System& s) { return s.map_points(); });
             py::array_t<double> a({static_cast<py::ssize_t>(points.size()), py::ssize_t{3}});
             auto m = a.mutable_unchecked<2>();
             for (size_t i = 0; i < points.size(); ++i)
               for (py::ssize_t k = 0; k < 3; ++k) m(static_cast<py::ssize_t>(i), k) = points[i](k);
             return a;
           },
           "The mapped points of the closed submaps, N×3, in the world.")
      .def("loops",
           [](PySystem& p) {
             const auto loops = locked(p, [](srslam::System& s) { return s.loops(); });
             py::list out;
             for (const srslam::LoopClosure& l : loops) out.append(py::make_tuple(l.old_submap, l.new_submap));
             return out;
           },
           "The accepted loops as (old submap, new submap).")
      .def_property_readonly("frames", [](PySystem& p) { return locked(p, [](srslam::System& s) { return s.frames(); }); });
}
