// calibench._calibench: the Python binding (a thin adapter, like cli/). Datasets and frames
// as numpy arrays (points and image without a copy, kept alive by their frame), the camera
// model, the decalibration sampler, pose errors and point projection.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "calibench/core/camera.hpp"
#include "calibench/core/dataset.hpp"
#include "calibench/core/decalibration.hpp"
#include "calibench/core/error.hpp"
#include "calibench/core/kitti.hpp"
#include "calibench/core/projection.hpp"
#include "calibench/core/version.hpp"
#include "calibench/validate/metrics.hpp"

namespace py = pybind11;
using namespace calibench;

namespace {

using Matrix4 = Eigen::Matrix4d;

// A frame and whether it carries ground truth (frames built from a worker's files do not).
struct PyFrame {
  Frame frame;
  bool has_T_gt = true;
};

SE3 to_se3(const Matrix4& M, const char* what) {
  if (!M.allFinite()) throw py::value_error(std::string(what) + " holds NaN or infinite values");
  SE3 T = SE3::Identity();
  T.matrix() = M;
  return T;
}

// A numpy view of `data` whose base is `owner`, so the frame lives as long as the array.
template <typename T>
py::array view(py::handle owner, const T* data, std::vector<py::ssize_t> shape,
               std::vector<py::ssize_t> strides) {
  return py::array(py::dtype::of<T>(), std::move(shape), std::move(strides), data, owner);
}

py::object mat_view(py::handle owner, const cv::Mat& m) {
  if (m.empty()) return py::none();
  const auto rows = static_cast<py::ssize_t>(m.rows), cols = static_cast<py::ssize_t>(m.cols);
  const auto step = static_cast<py::ssize_t>(m.step[0]);
  const auto ch = static_cast<py::ssize_t>(m.channels());
  const auto es = static_cast<py::ssize_t>(m.elemSize1());
  std::vector<py::ssize_t> shape{rows, cols}, strides{step, ch * es};
  if (ch > 1) {
    shape.push_back(ch);
    strides.push_back(es);
  }
  switch (m.depth()) {
    case CV_8U:
      return view(owner, m.ptr<std::uint8_t>(), shape, strides);
    case CV_16U:
      return view(owner, m.ptr<std::uint16_t>(), shape, strides);
    case CV_32F:
      return view(owner, m.ptr<float>(), shape, strides);
    default:
      throw py::type_error("unsupported image depth");
  }
}

template <typename T>
py::object channel_view(py::handle owner, const std::vector<T>& v) {
  if (v.empty()) return py::none();
  return view(owner, v.data(), {static_cast<py::ssize_t>(v.size())},
              {static_cast<py::ssize_t>(sizeof(T))});
}

CameraModel camera_from_dict(const py::dict& d) {
  CameraModel c;
  c.width = d["width"].cast<int>();
  c.height = d["height"].cast<int>();
  const auto K = d["K"].cast<Eigen::Matrix3d>();
  c.fx = K(0, 0);
  c.fy = K(1, 1);
  c.cx = K(0, 2);
  c.cy = K(1, 2);
  if (d.contains("distortion")) c.distortion = d["distortion"].cast<std::array<double, 5>>();
  if (d.contains("offset")) c.offset = d["offset"].cast<Eigen::Vector3d>();
  c.validate();
  return c;
}

// Points given as N x 3 or N x 4 (x, y, z[, reflectance]) float arrays.
PointCloud cloud_from_array(
    const py::array_t<float, py::array::c_style | py::array::forcecast>& a) {
  if (a.ndim() != 2 || (a.shape(1) != 3 && a.shape(1) != 4))
    throw py::value_error("points must be an N x 3 or N x 4 array");
  PointCloud cloud;
  const auto n = static_cast<std::size_t>(a.shape(0));
  const auto cols = a.shape(1);
  cloud.points.resize(n);
  const float* p = a.data();
  for (std::size_t i = 0; i < n; ++i) {
    const float* r = p + i * static_cast<std::size_t>(cols);
    cloud.points[i] = {r[0], r[1], r[2], cols == 4 ? r[3] : 0.0f};
  }
  return cloud;
}

py::dict errors_dict(const validate::PoseErrors& e) {
  py::dict d;
  d["rotation_deg"] = e.rotation_deg;
  d["translation_cm"] = e.translation_cm;
  d["translation_diff_cm"] = e.translation_diff_cm;
  d["x_cm"] = e.axis.x_cm;
  d["y_cm"] = e.axis.y_cm;
  d["z_cm"] = e.axis.z_cm;
  d["roll_deg"] = e.axis.roll_deg;
  d["pitch_deg"] = e.axis.pitch_deg;
  d["yaw_deg"] = e.axis.yaw_deg;
  return d;
}

}  // namespace

PYBIND11_MODULE(_calibench, m) {
  m.doc() = "calibench: datasets, frames, decalibration and metrics for LiDAR-camera calibration";
  m.attr("__version__") = version();

  py::register_exception<DataError>(m, "DataError", PyExc_ValueError);
  py::register_exception<ConfigError>(m, "ConfigError", PyExc_ValueError);
  py::register_exception<Error>(m, "Error", PyExc_RuntimeError);

  py::class_<CameraModel>(m, "CameraModel",
                          "Pinhole camera with optional plumb-bob distortion and KITTI's "
                          "baseline offset (core/camera.hpp)")
      .def(py::init([](const Eigen::Matrix3d& K, int width, int height,
                       std::array<double, 5> distortion, const Eigen::Vector3d& offset) {
             CameraModel c;
             c.width = width;
             c.height = height;
             c.fx = K(0, 0);
             c.fy = K(1, 1);
             c.cx = K(0, 2);
             c.cy = K(1, 2);
             c.distortion = distortion;
             c.offset = offset;
             c.validate();
             return c;
           }),
           py::arg("K"), py::arg("width"), py::arg("height"),
           py::arg("distortion") = std::array<double, 5>{0, 0, 0, 0, 0},
           py::arg("offset") = Eigen::Vector3d::Zero())
      .def_static("from_dict", &camera_from_dict,
                  "From the protocol's camera object {width, height, K, distortion, offset}")
      .def_readwrite("width", &CameraModel::width)
      .def_readwrite("height", &CameraModel::height)
      .def_readwrite("fx", &CameraModel::fx)
      .def_readwrite("fy", &CameraModel::fy)
      .def_readwrite("cx", &CameraModel::cx)
      .def_readwrite("cy", &CameraModel::cy)
      .def_readwrite("distortion", &CameraModel::distortion)
      .def_readwrite("offset", &CameraModel::offset)
      .def_property_readonly("K", &CameraModel::K)
      .def_property_readonly("P", &CameraModel::P)
      .def(
          "project",
          [](const CameraModel& c,
             const py::array_t<double, py::array::c_style | py::array::forcecast>& pts) {
            if (pts.ndim() != 2 || pts.shape(1) < 3)
              throw py::value_error("points must be an N x 3 array in the camera frame");
            const auto n = pts.shape(0);
            py::array_t<double> uv({n, py::ssize_t(2)});
            py::array_t<bool> ok(n);
            auto U = uv.mutable_unchecked<2>();
            auto O = ok.mutable_unchecked<1>();
            const auto P = pts.unchecked<2>();
            for (py::ssize_t i = 0; i < n; ++i) {
              Eigen::Vector2d q(0.0, 0.0);
              O(i) = c.project(Eigen::Vector3d(P(i, 0), P(i, 1), P(i, 2)), q) &&
                     c.in_image(q.x(), q.y());
              U(i, 0) = q.x();
              U(i, 1) = q.y();
            }
            return py::make_tuple(uv, ok);
          },
          py::arg("points_cam"),
          "Camera-frame points (N x 3) to pixels: (uv N x 2, in_image N bool)")
      .def("__repr__", [](const CameraModel& c) {
        return "CameraModel(" + std::to_string(c.width) + "x" + std::to_string(c.height) +
               ", fx=" + std::to_string(c.fx) + ")";
      });
  m.def("camera_preset", &camera_preset, py::arg("name"),
        "A named camera ('kitti-p2', 'fixture', ...)");

  py::class_<PyFrame, std::shared_ptr<PyFrame>>(m, "Frame",
                                                "One sample: image, scan, camera, ground truth")
      .def_static(
          "from_files",
          [](const std::string& scan, const std::optional<std::string>& image,
             const CameraModel& camera) {
            auto f = std::make_shared<PyFrame>();
            f->has_T_gt = false;
            f->frame.cloud = kitti::read_velodyne_bin(scan);
            f->frame.camera = camera;
            if (image) {
              f->frame.image = cv::imread(*image, cv::IMREAD_COLOR);
              if (f->frame.image.empty()) throw DataError(*image, "not a readable image");
            }
            return f;
          },
          py::arg("scan"), py::arg("image") = py::none(), py::arg("camera"),
          "A frame from a KITTI .bin scan, an image file and a camera (no ground truth)")
      .def_property_readonly("dataset", [](const PyFrame& f) { return f.frame.dataset; })
      .def_property_readonly("id", [](const PyFrame& f) { return f.frame.id; })
      .def_property_readonly("index", [](const PyFrame& f) { return f.frame.index; })
      .def_property_readonly("timestamp", [](const PyFrame& f) { return f.frame.timestamp; })
      .def_property_readonly("camera", [](const PyFrame& f) { return f.frame.camera; })
      .def_property_readonly("K", [](const PyFrame& f) { return f.frame.camera.K(); })
      .def_property_readonly("width", [](const PyFrame& f) { return f.frame.camera.width; })
      .def_property_readonly("height", [](const PyFrame& f) { return f.frame.camera.height; })
      .def_property_readonly(
          "T_cam_lidar",
          [](const PyFrame& f) -> py::object {
            if (!f.has_T_gt) return py::none();
            return py::cast(Matrix4(f.frame.T_cam_lidar.matrix()));
          },
          "Ground truth T_cam_lidar (4 x 4), None when the frame has none")
      .def_property_readonly(
          "points",
          [](py::object self) {
            const auto& pts = self.cast<const PyFrame&>().frame.cloud.points;
            if (pts.empty()) return py::array(py::array_t<float>(std::vector<py::ssize_t>{0, 4}));
            return view(self, &pts[0].x, {static_cast<py::ssize_t>(pts.size()), 4}, {16, 4});
          },
          "N x 4 float32 (x, y, z, reflectance) in the LiDAR frame, without a copy")
      .def_property_readonly(
          "image",
          [](py::object self) { return mat_view(self, self.cast<const PyFrame&>().frame.image); },
          "H x W x 3 uint8, BGR (OpenCV's order), without a copy; None for LiDAR-only frames")
      .def_property_readonly(
          "depth",
          [](py::object self) { return mat_view(self, self.cast<const PyFrame&>().frame.depth); },
          "Simulator ground truth: H x W float32 metres along the optical axis (0 = none)")
      .def_property_readonly(
          "normals",
          [](py::object self) { return mat_view(self, self.cast<const PyFrame&>().frame.normals); },
          "Simulator ground truth: H x W x 3 float32 camera-frame normals")
      .def_property_readonly("instance_mask",
                             [](py::object self) {
                               return mat_view(self,
                                               self.cast<const PyFrame&>().frame.instance_mask);
                             })
      .def_property_readonly("semantic_mask",
                             [](py::object self) {
                               return mat_view(self,
                                               self.cast<const PyFrame&>().frame.semantic_mask);
                             })
      .def_property_readonly(
          "labels",
          [](py::object self) {
            return channel_view(self, self.cast<const PyFrame&>().frame.cloud.label);
          },
          "Per-point semantic class (uint16), None when absent")
      .def_property_readonly("instance",
                             [](py::object self) {
                               return channel_view(
                                   self, self.cast<const PyFrame&>().frame.cloud.instance);
                             })
      .def_property_readonly("range_true",
                             [](py::object self) {
                               return channel_view(
                                   self, self.cast<const PyFrame&>().frame.cloud.range_true);
                             })
      .def_property_readonly("time",
                             [](py::object self) {
                               return channel_view(self,
                                                   self.cast<const PyFrame&>().frame.cloud.time);
                             })
      .def("__repr__", [](const PyFrame& f) {
        return "Frame(" + f.frame.dataset + " " + f.frame.id + ", " +
               std::to_string(f.frame.cloud.size()) + " points)";
      });

  py::class_<Dataset, std::shared_ptr<Dataset>>(m, "Dataset",
                                                "A KITTI-layout dataset, frames read lazily")
      .def("__len__", &Dataset::size)
      .def(
          "__getitem__",
          [](const Dataset& d, long long i) {
            const auto n = static_cast<long long>(d.size());
            if (i < 0) i += n;
            if (i < 0 || i >= n) throw py::index_error("frame index out of range");
            auto f = std::make_shared<PyFrame>();
            {
              py::gil_scoped_release release;
              f->frame = d.load(static_cast<std::size_t>(i));
            }
            f->frame.dataset = d.label;
            return f;
          },
          py::arg("index"))
      .def(
          "load",
          [](const Dataset& d, std::size_t i, bool image, bool ground_truth) {
            if (i >= d.size()) throw py::index_error("frame index out of range");
            LoadOptions o;
            o.image = image;
            o.ground_truth_extras = ground_truth;
            auto f = std::make_shared<PyFrame>();
            {
              py::gil_scoped_release release;
              f->frame = d.load(i, o);
            }
            f->frame.dataset = d.label;
            return f;
          },
          py::arg("index"), py::arg("image") = true, py::arg("ground_truth") = true)
      .def("frame_id", &Dataset::frame_id)
      .def_property_readonly("layout", [](const Dataset& d) { return to_string(d.layout()); })
      .def_property_readonly("root", [](const Dataset& d) { return d.root().string(); })
      .def_property_readonly("has_images", &Dataset::has_images)
      .def_readwrite("label", &Dataset::label);
  m.def(
      "open_dataset",
      [](const std::string& path) {
        std::shared_ptr<Dataset> d = calibench::open_dataset(path);
        return d;
      },
      py::arg("path"),
      "Open a KITTI odometry, raw or object folder, or a sequence `calibench generate` wrote");

  py::class_<DecalibrationSampler>(
      m, "DecalibrationSampler",
      "Reproducible decalibrations: T_init = T_delta(index) * T_gt (core/decalibration.hpp)")
      .def(py::init([](const std::string& range, const std::string& protocol, std::uint64_t seed) {
             try {
               return DecalibrationSampler(DecalibRange::parse(range), parse_protocol(protocol),
                                           seed);
             } catch (const std::exception& e) {
               throw py::value_error(e.what());  // a bad range or protocol name
             }
           }),
           py::arg("range"), py::arg("protocol") = "uniform", py::arg("seed") = 0,
           "range: '20deg/1.5m' or '20,1.5'; protocol: uniform, magnitude or fixed")
      .def(
          "sample",
          [](const DecalibrationSampler& s, std::uint64_t index) {
            return Matrix4(s.sample(index).matrix());
          },
          py::arg("index"), "T_delta of sample `index` (4 x 4)")
      .def(
          "perturb",
          [](const DecalibrationSampler& s, const Matrix4& T_gt, std::uint64_t index) {
            return Matrix4(s.perturb(to_se3(T_gt, "T_gt"), index).matrix());
          },
          py::arg("T_gt"), py::arg("index"), "T_init = T_delta(index) * T_gt (4 x 4)")
      .def_property_readonly(
          "max_rotation_rad",
          [](const DecalibrationSampler& s) { return s.range().max_rotation_rad; })
      .def_property_readonly(
          "max_translation_m",
          [](const DecalibrationSampler& s) { return s.range().max_translation_m; })
      .def_property_readonly("protocol",
                             [](const DecalibrationSampler& s) { return to_string(s.protocol()); })
      .def_property_readonly("seed", &DecalibrationSampler::seed);
  m.attr("PROTOCOLS") = py::make_tuple("uniform", "magnitude", "fixed");

  m.def(
      "pose_errors",
      [](const Matrix4& T_est, const Matrix4& T_gt) {
        return errors_dict(validate::pose_errors(to_se3(T_est, "T_est"), to_se3(T_gt, "T_gt")));
      },
      py::arg("T_est"), py::arg("T_gt"),
      "Errors of T_est against T_gt, from E = T_est T_gt^-1: rotation_deg, translation_cm "
      "(|t(E)|), translation_diff_cm (|t_est - t_gt|), and signed per-axis errors");

  m.def(
      "project_points",
      [](const py::array_t<float, py::array::c_style | py::array::forcecast>& points,
         const CameraModel& camera, const Matrix4& T_cam_lidar, double min_depth_m) {
        const PointCloud cloud = cloud_from_array(points);
        ProjectionSettings settings;
        settings.min_depth_m = min_depth_m;
        Projection p;
        {
          py::gil_scoped_release release;
          p = project_points(cloud, camera, to_se3(T_cam_lidar, "T_cam_lidar"), settings);
        }
        const auto n = static_cast<py::ssize_t>(p.uv.size());
        py::array_t<float> uv({n, py::ssize_t(2)});
        py::array_t<float> depth(n);
        py::array_t<std::int64_t> index(n);
        auto U = uv.mutable_unchecked<2>();
        auto D = depth.mutable_unchecked<1>();
        auto I = index.mutable_unchecked<1>();
        for (py::ssize_t i = 0; i < n; ++i) {
          U(i, 0) = p.uv[i].x();
          U(i, 1) = p.uv[i].y();
          D(i) = p.depth[i];
          I(i) = static_cast<std::int64_t>(p.index[i]);
        }
        py::dict out;
        out["uv"] = uv;
        out["depth"] = depth;
        out["index"] = index;
        out["n_behind"] = p.n_behind;
        out["n_outside"] = p.n_outside;
        return out;
      },
      py::arg("points"), py::arg("camera"), py::arg("T_cam_lidar"), py::arg("min_depth_m") = 0.1,
      "LiDAR points (N x 3 or N x 4) through T_cam_lidar and the camera: the points that land "
      "in the image, as {uv (M x 2), depth (M), index (M, into points)}");

  m.def(
      "read_image",
      [](const std::string& path) {
        cv::Mat img = cv::imread(path, cv::IMREAD_COLOR);
        if (img.empty()) throw DataError(path, "not a readable image");
        auto* owner = new cv::Mat(img);
        py::capsule free_when_done(owner, [](void* p) { delete static_cast<cv::Mat*>(p); });
        return mat_view(free_when_done, *owner);
      },
      py::arg("path"), "An image file as H x W x 3 uint8 (BGR)");
}
