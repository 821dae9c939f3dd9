// circlemetry.Circle3d and the image-of-a-circle functions (circle_image.h).
#include "circlemetry/calib/circle_image.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

int CheckSamples(int n, int min_n, const char* name) {
  if (n < min_n) ThrowValueError(std::string(name) + ": must be >= " + std::to_string(min_n));
  return n;
}

}  // namespace

void BindCircleImage(py::module_& m) {
  py::class_<Circle3d> circle(m, "Circle3d", R"doc(
A circle in 3-D: centre (mm) and unit normal in the camera frame, radius (mm).

>>> c = Circle3d(center=[0.0, 0.0, 500.0], normal=[0.0, 0.0, 1.0], radius=2.5)
>>> c.center
array([  0.,   0., 500.])
)doc");
  DefKeywordInit(
      circle,
      [](const Circle3d& c) {
        if (!(c.radius > 0.0)) ThrowValueError("Circle3d: radius must be positive");
        if (c.normal.norm() < 1e-12) ThrowValueError("Circle3d: normal must be non-zero");
      },
      "Circle3d(center=, normal=, radius=)");
  DefVectorField(circle, "center", &Circle3d::center, "Centre (3,) mm, camera frame.");
  DefVectorField(circle, "normal", &Circle3d::normal, "Unit normal (3,).");
  circle.def_readwrite("radius", &Circle3d::radius);
  SetFields(circle, {"center", "normal", "radius"});

  m.def(
      "circle_on_plane",
      [](py::object R, py::object t, py::object center_in_plane, double radius) {
        return CircleOnPlane(ToRotation(R, "R"), ToVector3(t, "t"),
                             ToVector3(center_in_plane, "center_in_plane"), radius);
      },
      py::arg("R"), py::arg("t"), py::arg("center_in_plane"), py::arg("radius"),
      R"doc(The circle of radius r centred at center_in_plane (z = 0) of a plane with pose
camera_from_plane (R 3×3 or Rodrigues (3,), t mm).

>>> circle_on_plane(np.zeros(3), [0, 0, 500], [10, 0, 0], 2.5).center
array([ 10.,   0., 500.])
)doc");
  m.def(
      "sample_circle_image",
      [](const Camera& camera, const Circle3d& circle, int n) {
        CheckSamples(n, 1, "n");
        std::vector<Eigen::Vector2d> pts;
        {
          py::gil_scoped_release release;
          pts = SampleCircleImage(camera, circle, n);
        }
        return FromPoints2(pts);
      },
      py::arg("camera"), py::arg("circle"), py::arg("n"),
      R"doc(n points (n, 2) of the circle's distorted image boundary, uniform in the circle's angle.

>>> cam = preset_camera("paper_mild_quarter")
>>> sample_circle_image(cam, Circle3d(center=[0, 0, 500], normal=[0, 0, 1], radius=2.5), 16).shape
(16, 2)
)doc");
  m.def(
      "distorted_image_center",
      [](const Camera& camera, const Circle3d& circle, int n) {
        CheckSamples(n, 5, "n");
        return ToArray(DistortedImageCenter(camera, circle, n));
      },
      py::arg("camera"), py::arg("circle"), py::arg("n") = 256,
      R"doc(Centre of the circle's distorted image as a contour-fit estimator measures it (HyperLS on n
boundary samples) — the biased "ellipse centre".

>>> cam = preset_camera("paper_mild_quarter")
>>> distorted_image_center(cam, Circle3d(center=[50, 30, 500], normal=[0.2, 0, 1], radius=2.5)).shape
(2,)
)doc");
  m.def(
      "distorted_image_area_centroid",
      [](const Camera& camera, const Circle3d& circle, int n) {
        CheckSamples(n, 8, "n");
        return ToArray(DistortedImageAreaCentroid(camera, circle, n));
      },
      py::arg("camera"), py::arg("circle"), py::arg("n") = 4096,
      "Area centroid of the distorted image (the blob-moment estimator's answer).\n\n"
      ">>> cam = preset_camera('paper_mild_quarter')\n"
      ">>> distorted_image_area_centroid(cam, Circle3d(center=[0, 0, 500], "
      "radius=2.5)).shape\n(2,)");
  m.def(
      "projected_circle_center",
      [](const Camera& camera, const Circle3d& circle) {
        return ToArray(ProjectedCircleCenter(camera, circle));
      },
      py::arg("camera"), py::arg("circle"),
      "Distorted projection of the true circle centre (what calibration should use).\n\n"
      ">>> cam = preset_camera('paper_mild_quarter')\n"
      ">>> projected_circle_center(cam, Circle3d(center=[0, 0, 500], radius=2.5))\n"
      "array([1167.125,  880.125])");
}

}  // namespace circlemetry::python
