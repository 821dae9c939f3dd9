// circlemetry.EllipseParams and the conic functions of conic.h (Q as a 3×3 float64 array).
#include "circlemetry/core/conic.h"

#include <cmath>

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

py::array_t<double> Vec(const Eigen::Vector2d& v) {
  return py::array_t<double>(py::ssize_t{2}, v.data());
}
py::array_t<double> Vec(const Eigen::Vector3d& v) {
  return py::array_t<double>(py::ssize_t{3}, v.data());
}

}  // namespace

void BindConic(py::module_& m) {
  py::class_<EllipseParams> ellipse(m, "EllipseParams", R"doc(
An ellipse: centre (cx, cy) px, semi-axes a ≥ b > 0 px, angle_rad of the major axis from +x towards
+y (image y down), in (−π/2, π/2].

>>> e = EllipseParams(cx=100.0, cy=50.0, a=30.0, b=20.0, angle_rad=0.3)
>>> e.center
array([100.,  50.])
)doc");
  DefKeywordInit(
      ellipse, [](const EllipseParams&) {}, "EllipseParams(cx=, cy=, a=, b=, angle_rad=)");
  ellipse.def_readwrite("cx", &EllipseParams::cx)
      .def_readwrite("cy", &EllipseParams::cy)
      .def_readwrite("a", &EllipseParams::a)
      .def_readwrite("b", &EllipseParams::b)
      .def_readwrite("angle_rad", &EllipseParams::angle_rad);
  ellipse.def_property(
      "angle_deg", [](const EllipseParams& e) { return e.angle_rad * 180.0 / M_PI; },
      [](EllipseParams& e, double deg) { e.angle_rad = deg * M_PI / 180.0; },
      "angle_rad in degrees (as in measure_gear's JSON).");
  ellipse.def_property_readonly("center", [](const EllipseParams& e) { return Vec(e.center()); });
  SetFields(ellipse, {"cx", "cy", "a", "b", "angle_rad"});

  m.def(
      "conic_from_ellipse", [](const EllipseParams& e) { return ConicFromEllipse(e); },
      py::arg("ellipse"),
      R"doc(The conic Q (3, 3) of an ellipse, ‖Q‖_F = 1, xᵀQx < 0 inside.

>>> Q = conic_from_ellipse(EllipseParams(cx=10, cy=20, a=5, b=3, angle_rad=0))
>>> conic_center(Q)
array([10., 20.])
)doc");
  m.def(
      "ellipse_from_conic",
      [](py::object Q) {
        const EllipseFromConicResult r = EllipseFromConic(ToMatrix3(Q, "conic"));
        if (!r.ok()) ThrowValueError("conic: not a real non-degenerate ellipse: " + r.message);
        return *r.ellipse;
      },
      py::arg("conic"),
      R"doc(Ellipse parameters of a conic; ValueError with the reason when it is no real ellipse.

>>> ellipse_from_conic(np.diag([1.0, 1.0, -4.0])).a
2.0
)doc");
  m.def(
      "normalize_conic", [](py::object Q) { return NormalizeConic(ToMatrix3(Q, "conic")); },
      py::arg("conic"),
      "Q scaled to ‖Q‖_F = 1 with Q[0,0] + Q[1,1] ≥ 0.\n\n"
      ">>> normalize_conic(-np.diag([1.0, 1.0, -1.0]))[0, 0] > 0\nTrue");
  m.def(
      "is_ellipse", [](py::object Q) { return IsEllipse(ToMatrix3(Q, "conic")); }, py::arg("conic"),
      "True when Q is a real non-degenerate ellipse.\n\n"
      ">>> is_ellipse(np.diag([1.0, -1.0, -1.0]))\nFalse");
  m.def(
      "conic_center", [](py::object Q) { return Vec(ConicCenter(ToMatrix3(Q, "conic"))); },
      py::arg("conic"),
      "Centre of the conic: the pole of the line at infinity, Q⁻¹(0,0,1)ᵀ.\n\n"
      ">>> conic_center(np.diag([1.0, 1.0, -1.0]))\narray([0., 0.])");
  m.def(
      "pole",
      [](py::object Q, py::object line) {
        return Vec(Pole(ToMatrix3(Q, "conic"), ToVector3(line, "line")));
      },
      py::arg("conic"), py::arg("line"),
      "Pole Q⁻¹l (homogeneous 3-vector) of a line.\n\n"
      ">>> pole(np.diag([1.0, 1.0, -1.0]), [0, 0, 1])[:2] + 0.0\narray([0., 0.])");
  m.def(
      "polar",
      [](py::object Q, py::object point) {
        return Vec(Polar(ToMatrix3(Q, "conic"), ToVector3(point, "point")));
      },
      py::arg("conic"), py::arg("point"),
      "Polar line Qx of a homogeneous point.\n\n"
      ">>> polar(np.diag([1.0, 1.0, -1.0]), [1, 0, 1])\narray([ 1.,  0., -1.])");
  m.def(
      "conic_value",
      [](py::object Q, py::object points) {
        const Eigen::Matrix3d C = ToMatrix3(Q, "conic");
        const auto pts = ToPoints2(points, "points");
        py::array_t<double> out(static_cast<py::ssize_t>(pts.size()));
        for (size_t i = 0; i < pts.size(); ++i) out.mutable_data()[i] = ConicValue(C, pts[i]);
        return out;
      },
      py::arg("conic"), py::arg("points"),
      "Algebraic values xᵀQx (N,) at pixels (N, 2).\n\n"
      ">>> conic_value(np.diag([1.0, 1.0, -1.0]), [[0.0, 0.0], [2.0, 0.0]])\narray([-1.,  3.])");
  m.def(
      "transform_conic",
      [](py::object Q, py::object H) {
        return TransformConic(ToMatrix3(Q, "conic"), ToMatrix3(H, "H"));
      },
      py::arg("conic"), py::arg("H"),
      "Q' = H⁻ᵀ Q H⁻¹ under the point homography x' = Hx, ‖Q'‖_F = 1.\n\n"
      ">>> Q2 = transform_conic(np.diag([1.0, 1.0, -1.0]), np.diag([2.0, 2.0, 1.0]))\n"
      ">>> round(ellipse_from_conic(Q2).a, 9)\n2.0");
  m.def(
      "conic_angle",
      [](py::object Q1, py::object Q2) {
        return ConicAngle(ToMatrix3(Q1, "conic1"), ToMatrix3(Q2, "conic2"));
      },
      py::arg("conic1"), py::arg("conic2"),
      "Scale- and sign-free distance between conics: the angle (rad) between them as 9-vectors.\n\n"
      ">>> conic_angle(np.eye(3), -2 * np.eye(3))\n0.0");
  m.def(
      "image_of_circle",
      [](py::object H, double radius) {
        if (!(radius > 0.0) || !std::isfinite(radius)) ThrowValueError("radius: must be positive");
        return ImageOfCircle(ToMatrix3(H, "H"), radius);
      },
      py::arg("H"), py::arg("radius"),
      R"doc(Image conic H⁻ᵀ diag(1, 1, −r²) H⁻¹ of a circle of radius r at the origin of a plane with
plane→image homography H.

>>> Q = image_of_circle(np.diag([10.0, 10.0, 1.0]), 2.0)
>>> round(ellipse_from_conic(Q).a, 9)
20.0
)doc");
  m.def(
      "image_of_circle_center",
      [](py::object H) { return Vec(ImageOfCircleCenter(ToMatrix3(H, "H"))); }, py::arg("H"),
      "Image H(0,0,1)ᵀ of the circle's centre — not the centre of its image ellipse.\n\n"
      ">>> image_of_circle_center(np.eye(3))\narray([0., 0.])");
  m.def(
      "image_of_circle_ellipse_center",
      [](py::object H, double radius) {
        return Vec(ImageOfCircleEllipseCenter(ToMatrix3(H, "H"), ToFinite(radius, "radius")));
      },
      py::arg("H"), py::arg("radius"),
      "Centre of the image ellipse in closed form\n"
      "(docs/algorithms.md#ellipse-centre-versus-image-of-the-centre).\n\n"
      ">>> np.allclose(image_of_circle_ellipse_center(np.eye(3), 1.0), 0.0)\nTrue");
  m.def(
      "plane_homography",
      [](py::object K, py::object R, py::object t) {
        return PlaneHomography(ToMatrix3(K, "K"), ToRotation(R, "R"), ToVector3(t, "t"));
      },
      py::arg("K"), py::arg("R"), py::arg("t"),
      R"doc(Plane→image homography K [r1 r2 t] of the plane z = 0 of a frame with pose
camera_from_plane (R as 3×3 or Rodrigues (3,), t in mm).

>>> H = plane_homography(np.eye(3), np.zeros(3), [0, 0, 1])
>>> H
array([[1., 0., 0.],
       [0., 1., 0.],
       [0., 0., 1.]])
)doc");
}

}  // namespace circlemetry::python
