// circlemetry.circle_pose and friends (metrology/circle_pose.h).
#include "circlemetry/metrology/circle_pose.h"

#include "bindings.h"
#include "circlemetry/core/camera.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

// K from a Camera or a 3×3 array.
Eigen::Matrix3d ToK(py::object obj, const char* name) {
  if (py::isinstance<Camera>(obj)) return obj.cast<const Camera&>().K();
  return ToMatrix3(obj, name);
}

}  // namespace

void BindCirclePose(py::module_& m) {
  py::class_<CirclePose> pose(m, "CirclePose",
                              "One solution of a circle's pose (camera frame, mm): centre, unit "
                              "normal (n·centre > 0) and center_px, the image of the true centre "
                              "(ideal pixels).");
  pose.def_property_readonly("center_mm", [](const CirclePose& p) { return ToArray(p.center_mm); })
      .def_property_readonly("normal", [](const CirclePose& p) { return ToArray(p.normal); })
      .def_property_readonly("center_px", [](const CirclePose& p) { return ToArray(p.center_px); });
  SetFields(pose, {"center_mm", "normal", "center_px"});

  py::class_<CirclePoseResult> result(m, "CirclePoseResult", R"doc(
Both solutions of a circle's pose from its conic. ``status`` is "ok", "non_finite",
"not_an_ellipse" or "bad_cone" (``message`` says why). ``candidates`` are the two poses that
reproduce the conic exactly; ``fronto_parallel`` when they coincide.
)doc");
  result
      .def_property_readonly("status", [](const CirclePoseResult& r) { return ToString(r.status); })
      .def_readonly("message", &CirclePoseResult::message)
      .def_property_readonly("candidates",
                             [](const CirclePoseResult& r) {
                               return py::make_tuple(r.candidates[0], r.candidates[1]);
                             })
      .def_readonly("plane_distance_mm", &CirclePoseResult::plane_distance_mm)
      .def_readonly("normal_separation_deg", &CirclePoseResult::normal_separation_deg)
      .def_readonly("fronto_parallel", &CirclePoseResult::fronto_parallel)
      .def_property_readonly("ok", &CirclePoseResult::ok);
  SetFields(result, {"status", "message", "candidates", "plane_distance_mm",
                     "normal_separation_deg", "fronto_parallel"});

  m.def(
      "circle_pose",
      [](py::object conic, py::object camera, double radius, double merged_separation_deg) {
        const Eigen::Matrix3d Q = ToMatrix3(conic, "conic");
        const Eigen::Matrix3d K = ToK(camera, "camera");
        CirclePoseOptions options;
        options.merged_separation_deg = ToFinite(merged_separation_deg, "merged_separation_deg");
        return CirclePoseFromConic(Q, K, radius, options);
      },
      py::arg("conic"), py::arg("camera"), py::arg("radius"),
      py::arg("merged_separation_deg") = 1e-3,
      R"doc(Pose of a circle of known radius (mm) from its image conic in *ideal* (undistorted)
pixels. ``camera`` is a Camera (its K is used) or a 3×3 K. Returns both candidate poses.

>>> K = np.array([[1000.0, 0, 500], [0, 1000, 400], [0, 0, 1]])
>>> Q = image_of_circle3d(K, [10, 20, 600], [0.1, 0, 1], 50.0)
>>> r = circle_pose(Q, K, 50.0)
>>> r.ok, any(np.allclose(c.center_mm, [10, 20, 600]) for c in r.candidates)
(True, True)
)doc");
  m.def(
      "estimate_circle_pose",
      [](py::object points, py::object camera, double radius, double sigma_px) {
        const auto pts = ToPoints2(points, "points");
        const Eigen::Matrix3d K = ToK(camera, "camera");
        py::gil_scoped_release release;
        return EstimateCirclePose(pts, K, radius, sigma_px);
      },
      py::arg("points"), py::arg("camera"), py::arg("radius"), py::arg("sigma_px") = -1.0,
      R"doc(Pose and its covariance from undistorted points (N ≥ 6, ideal pixels) on a circle's
image: HyperLS conic, both pose candidates, first-order covariance per candidate. sigma_px ≤ 0
estimates the point noise from the fit residuals.

>>> K = np.array([[1000.0, 0, 500], [0, 1000, 400], [0, 0, 1]])
>>> pts = sample_circle3d_image(K, [10, 20, 600], [0.1, 0, 1], 50.0, 64)
>>> estimate_circle_pose(pts, K, 50.0, sigma_px=0.1).ok
True
)doc");

  py::class_<CirclePoseCovariance> cov(m, "CirclePoseCovariance",
                                       "First-order covariance of one candidate: centre (mm²), "
                                       "normal (rad², rank 2) and centre pixel (px²).");
  cov.def_readonly("center_cov_mm2", &CirclePoseCovariance::center_cov_mm2)
      .def_readonly("normal_cov", &CirclePoseCovariance::normal_cov)
      .def_readonly("center_px_cov", &CirclePoseCovariance::center_px_cov);
  SetFields(cov, {"center_cov_mm2", "normal_cov", "center_px_cov"});

  py::class_<CirclePoseEstimate> est(m, "CirclePoseEstimate",
                                     "estimate_circle_pose's result: the pose, covariance per "
                                     "candidate, σ used and the fit residual.");
  est.def_readonly("pose", &CirclePoseEstimate::pose)
      .def_property_readonly("covariance",
                             [](const CirclePoseEstimate& e) {
                               return py::make_tuple(e.covariance[0], e.covariance[1]);
                             })
      .def_readonly("sigma_px", &CirclePoseEstimate::sigma_px)
      .def_readonly("sigma_estimated", &CirclePoseEstimate::sigma_estimated)
      .def_readonly("fit_rms_px", &CirclePoseEstimate::fit_rms_px)
      .def_readonly("num_points", &CirclePoseEstimate::num_points)
      .def_property_readonly("ok", &CirclePoseEstimate::ok);
  SetFields(est, {"pose", "covariance", "sigma_px", "sigma_estimated", "fit_rms_px", "num_points"});

  m.def(
      "image_of_circle3d",
      [](py::object camera, py::object center, py::object normal, double radius) {
        const Eigen::Vector3d n = ToVector3(normal, "normal");
        if (n.norm() < 1e-12) ThrowValueError("normal: must be non-zero");
        if (!(radius > 0.0)) ThrowValueError("radius: must be positive");
        return ImageOfCircle3d(ToK(camera, "camera"), ToVector3(center, "center"), n.normalized(),
                               radius);
      },
      py::arg("camera"), py::arg("center"), py::arg("normal"), py::arg("radius"),
      "Image conic (ideal pixels) of a 3-D circle; the inverse of circle_pose.\n\n"
      ">>> image_of_circle3d(np.eye(3), [0, 0, 10], [0, 0, 1], 1.0).shape\n(3, 3)");
  m.def(
      "sample_circle3d_image",
      [](py::object camera, py::object center, py::object normal, double radius, int n) {
        const Eigen::Vector3d nv = ToVector3(normal, "normal");
        if (nv.norm() < 1e-12) ThrowValueError("normal: must be non-zero");
        if (!(radius > 0.0)) ThrowValueError("radius: must be positive");
        if (n < 1) ThrowValueError("n: must be >= 1");
        return FromPoints2(SampleCircle3dImage(ToK(camera, "camera"), ToVector3(center, "center"),
                                               nv.normalized(), radius, n));
      },
      py::arg("camera"), py::arg("center"), py::arg("normal"), py::arg("radius"), py::arg("n"),
      "n points (n, 2) of a 3-D circle's image (ideal pixels).\n\n"
      ">>> sample_circle3d_image(np.eye(3), [0, 0, 10], [0, 0, 1], 1.0, 4).shape\n(4, 2)");
}

}  // namespace circlemetry::python
