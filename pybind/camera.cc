// circlemetry.LensModel (generated from the CIRCLEMETRY_LENS_MODELS registry) and
// circlemetry.Camera.
#include "circlemetry/core/camera.h"

#include <algorithm>
#include <cctype>

#include "bindings.h"
#include "circlemetry/core/camera_models.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

LensModelId ToLensModel(py::object obj, const char* name) {
  if (py::isinstance<py::str>(obj)) return LensModelFromName(obj.cast<std::string>());
  try {
    return obj.cast<LensModelId>();
  } catch (const py::cast_error&) {
    ThrowValueError(std::string(name) + ": expected a LensModel or its name ('opencv5', ...)");
  }
}

// Applies f(const double* in, double* out) row by row without the GIL; in/out shapes (N,k_in),
// (N,k_out), or single rows.
template <typename F>
py::array_t<double> MapRows(py::object input, int k_in, int k_out, const char* name, F f) {
  bool single = false;
  const DoubleArray in = PointArray(input, k_in, name, &single);
  const py::ssize_t n = single ? 1 : in.shape(0);
  py::array_t<double> out = single ? py::array_t<double>({py::ssize_t{k_out}})
                                   : py::array_t<double>({n, py::ssize_t{k_out}});
  const double* src = in.data();
  double* dst = out.mutable_data();
  py::ssize_t failed = -1;
  std::string reason;
  {
    py::gil_scoped_release release;
    for (py::ssize_t i = 0; i < n; ++i) {
      if (!f(src + i * k_in, dst + i * k_out, &reason)) {
        failed = i;
        break;
      }
    }
  }
  if (failed >= 0) {
    ThrowValueError(std::string(name) + (single ? "" : "[" + std::to_string(failed) + "]") + ": " +
                    reason);
  }
  return out;
}

py::array_t<double> ParamsView(const Camera& camera, py::object owner) {
  py::array_t<double> view({static_cast<py::ssize_t>(camera.params().size())},
                           {static_cast<py::ssize_t>(sizeof(double))}, camera.params().data(),
                           owner);
  py::detail::array_proxy(view.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return view;
}

}  // namespace

void BindCamera(py::module_& m) {
  py::enum_<LensModelId> lens(m, "LensModel",
                              "Lens models of the registry (camera_models.h). Parameters are "
                              "fx, fy, cx, cy, then OpenCV's distCoeffs order.");
  // The registry generates the enum: a model added in C++ appears here without touching Python.
#define CIRCLEMETRY_PY_LENS_VALUE(M)                                   \
  {                                                                    \
    static const std::string upper = [] {                              \
      std::string s = M::kName;                                        \
      std::transform(s.begin(), s.end(), s.begin(),                    \
                     [](unsigned char c) { return std::toupper(c); }); \
      return s;                                                        \
    }();                                                               \
    lens.value(upper.c_str(), M::kId, M::kParamsInfo);                 \
  }
  CIRCLEMETRY_LENS_MODELS(CIRCLEMETRY_PY_LENS_VALUE)
#undef CIRCLEMETRY_PY_LENS_VALUE
  lens.def_property_readonly(
      "model_name", [](LensModelId id) { return GetLensModelInfo(id).name; },
      "Our name, as in camera.json (\"opencv5\").");
  lens.def_property_readonly(
      "mrcal_name", [](LensModelId id) { return GetLensModelInfo(id).mrcal_name; },
      "mrcal's lensmodel string (\"LENSMODEL_OPENCV5\").");
  lens.def_property_readonly("num_params",
                             [](LensModelId id) { return GetLensModelInfo(id).num_params; });
  lens.def_property_readonly("param_names", [](LensModelId id) { return ParamNames(id); });
  lens.def_static(
      "from_name", [](const std::string& name) { return LensModelFromName(name); }, py::arg("name"),
      "Model from our name or mrcal's.\n\n"
      ">>> LensModel.from_name('LENSMODEL_OPENCV5')\n<LensModel.OPENCV5: 1>");

  py::class_<Camera> cam(m, "Camera", R"doc(
A calibrated camera: lens model, parameters (fx, fy, cx, cy, distortion...) and image size.

Pixels follow OpenCV (centre of the top-left pixel is (0, 0)); points are in the camera frame
(x right, y down, z forward, mm).

>>> cam = Camera("opencv5", 2304, 1750, [6972.5, 6972.5, 1167.4, 880.4, -0.09, 0.07, 0, 0, 0.045])
>>> cam.project([[10.0, -5.0, 600.0]]).shape
(1, 2)
)doc");
  cam.def(py::init([](py::object model, int width, int height, py::object params) {
            return Camera(ToLensModel(model, "model"), width, height,
                          ToDoubleVector(params, "params"));
          }),
          py::arg("model"), py::arg("width"), py::arg("height"), py::arg("params"),
          "Camera(model, width, height, params). ValueError if params has the wrong length for "
          "the model, a value is not finite, fx/fy ≤ 0 or the size is not positive.");
  cam.def_static(
      "from_opencv",
      [](py::object K, py::object dist, std::pair<int, int> image_size) {
        std::vector<double> d;
        if (!dist.is_none()) d = ToDoubleVector(dist, "dist");
        return Camera::FromKAndDistortion(image_size.first, image_size.second, ToMatrix3(K, "K"),
                                          d);
      },
      py::arg("K"), py::arg("dist"), py::arg("image_size"),
      R"doc(Camera from OpenCV's cameraMatrix, distCoeffs and image size (width, height).

0 coefficients → pinhole, 4 or 5 → opencv5, 8 → opencv8.

>>> cam = Camera.from_opencv(np.array([[800., 0, 320], [0, 800, 240], [0, 0, 1]]), np.zeros(5), (640, 480))
>>> cam.lens_model
'opencv5'
)doc");
  cam.def_property_readonly("model", &Camera::model, "The LensModel.");
  cam.def_property_readonly(
      "lens_model", [](const Camera& c) { return std::string(c.info().name); },
      "The lens model's name, as in camera.json (\"opencv5\").");
  cam.def_property_readonly("width", &Camera::width);
  cam.def_property_readonly("height", &Camera::height);
  cam.def_property_readonly(
      "image_size", [](const Camera& c) { return py::make_tuple(c.width(), c.height()); },
      "(width, height), as OpenCV's imageSize.");
  cam.def_property(
      "params", [](py::object self) { return ParamsView(self.cast<const Camera&>(), self); },
      [](Camera& c, py::object params) {
        // Validate on a copy, then write in place: views handed out earlier stay valid (the
        // length is the model's, so the vector never reallocates).
        const Camera checked(c.model(), c.width(), c.height(), ToDoubleVector(params, "params"));
        std::copy(checked.params().begin(), checked.params().end(), c.mutable_params().begin());
      },
      "Read-only float64 view of the parameters (fx, fy, cx, cy, distortion...); assign a new "
      "array of the same length to change them.");
  cam.def_property_readonly("K", &Camera::K, "3×3 camera matrix (a new array).");
  cam.def_property_readonly(
      "distortion",
      [](const Camera& c) {
        const auto d = c.distortion();
        return py::array_t<double>(static_cast<py::ssize_t>(d.size()), d.data());
      },
      "Distortion coefficients in OpenCV's order (k1, k2, p1, p2, k3[, k4, k5, k6]).");
  cam.def_property_readonly("fx", &Camera::fx);
  cam.def_property_readonly("fy", &Camera::fy);
  cam.def_property_readonly("cx", &Camera::cx);
  cam.def_property_readonly("cy", &Camera::cy);

  cam.def(
      "project",
      [](const Camera& c, py::object points) {
        return MapRows(points, 3, 2, "points",
                       [&c](const double* p, double* out, std::string* why) {
                         const auto px = c.Project(Eigen::Vector3d(p[0], p[1], p[2]));
                         if (!px) {
                           *why = "point (" + std::to_string(p[0]) + ", " + std::to_string(p[1]) +
                                  ", " + std::to_string(p[2]) + ") is behind the camera (z <= 0)";
                           return false;
                         }
                         out[0] = px->x();
                         out[1] = px->y();
                         return true;
                       });
      },
      py::arg("points"),
      R"doc(Pixels (N, 2) of camera-frame points (N, 3) (or one point (3,) → (2,)).

Same numbers as cv2.projectPoints with rvec = tvec = 0. ValueError for points with z <= 0.

>>> cam.project(np.array([[0.0, 0.0, 500.0]]))  # the principal point
array([[1167.4,  880.4]])
)doc");
  cam.def(
      "unproject",
      [](const Camera& c, py::object pixels, bool normalize) {
        return MapRows(pixels, 2, 3, "pixels",
                       [&c, normalize](const double* p, double* out, std::string* why) {
                         const UnprojectResult r = c.Unproject(Eigen::Vector2d(p[0], p[1]));
                         if (!r.ok()) {
                           *why = r.message;
                           return false;
                         }
                         Eigen::Vector3d v(r.normalized.x(), r.normalized.y(), 1.0);
                         if (normalize) v.normalize();
                         out[0] = v.x();
                         out[1] = v.y();
                         out[2] = v.z();
                         return true;
                       });
      },
      py::arg("pixels"), py::arg("normalize") = false,
      R"doc(Rays (N, 3) through pixels (N, 2): (x/z, y/z, 1), or unit vectors with normalize=True.

The inverse of project, by Newton iteration on the distortion (converged to 1e-11 px). ValueError
naming the pixel where the distortion cannot be inverted. Like mrcal.unproject.

>>> ray = cam.unproject([1167.4, 880.4])
>>> ray
array([0., 0., 1.])
)doc");
  cam.def(
      "undistort_points",
      [](const Camera& c, py::object pixels) {
        return MapRows(pixels, 2, 2, "pixels",
                       [&c](const double* p, double* out, std::string* why) {
                         const UnprojectResult r = c.Unproject(Eigen::Vector2d(p[0], p[1]));
                         if (!r.ok()) {
                           *why = r.message;
                           return false;
                         }
                         out[0] = c.fx() * r.normalized.x() + c.cx();
                         out[1] = c.fy() * r.normalized.y() + c.cy();
                         return true;
                       });
      },
      py::arg("pixels"),
      R"doc(Ideal (undistorted) pixels (N, 2) of distorted pixels (N, 2): K · unproject(pixel).

Equals cv2.undistortPoints(pixels, K, dist, P=K), but converged to 1e-11 px.

>>> cam.undistort_points(np.array([[100.0, 200.0]])).shape
(1, 2)
)doc");
  cam.def(
      "distort_points",
      [](const Camera& c, py::object ideal) {
        return MapRows(ideal, 2, 2, "ideal_pixels",
                       [&c](const double* p, double* out, std::string*) {
                         const Eigen::Vector2d d = c.DistortPixel(Eigen::Vector2d(p[0], p[1]));
                         out[0] = d.x();
                         out[1] = d.y();
                         return true;
                       });
      },
      py::arg("ideal_pixels"),
      R"doc(Distorted pixels (N, 2) of ideal pixels (N, 2); the inverse of undistort_points.

>>> px = np.array([[100.0, 200.0]])
>>> np.allclose(cam.distort_points(cam.undistort_points(px)), px)
True
)doc");
  cam.def("rescaled", &Camera::Rescaled, py::arg("scale"),
          R"doc(The same camera at another resolution: u_s = (u + 0.5)·s − 0.5.

>>> cam.rescaled(4.0).image_size
(9216, 7000)
)doc");
  cam.def("__repr__", [](const Camera& c) { return "Camera(" + c.ToString() + ")"; });
  cam.def("__eq__", [](const Camera& a, const Camera& b) {
    return a.model() == b.model() && a.width() == b.width() && a.height() == b.height() &&
           a.params() == b.params();
  });
  cam.def("__copy__", [](const Camera& c) { return Camera(c); });
  cam.def(
      "__deepcopy__", [](const Camera& c, py::dict) { return Camera(c); }, py::arg("memo"));
  cam.def(py::pickle(
      [](const Camera& c) {
        return py::make_tuple(c.info().name, c.width(), c.height(), c.params());
      },
      [](py::tuple t) {
        return Camera(LensModelFromName(t[0].cast<std::string>()), t[1].cast<int>(),
                      t[2].cast<int>(), t[3].cast<std::vector<double>>());
      }));
  cam.attr("__hash__") = py::none();
  SetFields(cam, {"lens_model", "image_size", "K", "distortion"});
}

}  // namespace circlemetry::python
