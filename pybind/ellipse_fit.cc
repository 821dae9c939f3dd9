// circlemetry.fit_ellipse and friends (ellipse_fit.h).
#include "circlemetry/core/ellipse_fit.h"

#include "bindings.h"
#include "helpers.h"

namespace circlemetry::python {

void BindEllipseFit(py::module_& m) {
  py::class_<EllipseFitResult> fit(m, "EllipseFit", R"doc(
Result of fit_ellipse. ``status`` is "ok", "too_few_points", "non_finite", "degenerate",
"not_an_ellipse" or "not_converged"; ``message`` says why when not ok. ``conic`` (3, 3) is in pixel
coordinates with ‖Q‖_F = 1; ``ellipse`` is valid when ok.
)doc");
  fit.def_property_readonly("status", [](const EllipseFitResult& r) { return ToString(r.status); })
      .def_readonly("message", &EllipseFitResult::message)
      .def_readonly("conic", &EllipseFitResult::conic)
      .def_readonly("ellipse", &EllipseFitResult::ellipse)
      .def_readonly("rms_residual_px", &EllipseFitResult::rms_residual_px,
                    "RMS first-order (Sampson) distance of the points to the conic.")
      .def_readonly("num_points", &EllipseFitResult::num_points)
      .def_property_readonly("ok", &EllipseFitResult::ok);
  SetFields(fit, {"status", "message", "conic", "ellipse", "rms_residual_px", "num_points"});

  m.def(
      "fit_ellipse",
      [](py::object points, const std::string& method, int max_iterations, double convergence_tol) {
        const auto pts = ToPoints2(points, "points");
        EllipseFitOptions options;
        options.method = EllipseFitMethodFromString(method);
        if (max_iterations < 1) ThrowValueError("max_iterations: must be >= 1");
        options.max_iterations = max_iterations;
        options.convergence_tol = ToFinite(convergence_tol, "convergence_tol");
        py::gil_scoped_release release;
        return FitEllipse(pts, options);
      },
      py::arg("points"), py::arg("method") = "hyper", py::arg("max_iterations") = 20,
      py::arg("convergence_tol") = 1e-12,
      R"doc(Fit an ellipse to edge points (N, 2) px.

method: "hyper" (hyper least squares, Kanatani & Rangarajan 2011; unbiased to second order),
"hyper_renorm", "taubin", "fitzgibbon" or "ls" (algebraic least squares). A fit that fails returns
a status and message rather than raising; malformed input raises ValueError.

>>> t = np.linspace(0, 2 * np.pi, 50, endpoint=False)
>>> fit = fit_ellipse(np.c_[100 + 30 * np.cos(t), 50 + 20 * np.sin(t)], method="hyper")
>>> fit.ok, round(fit.ellipse.a, 9), round(fit.ellipse.cx, 9)
(True, 30.0, 100.0)
)doc");
  m.def(
      "sampson_distance",
      [](py::object Q, py::object points) {
        const Eigen::Matrix3d C = ToMatrix3(Q, "conic");
        const auto pts = ToPoints2(points, "points");
        py::array_t<double> out(static_cast<py::ssize_t>(pts.size()));
        for (size_t i = 0; i < pts.size(); ++i) out.mutable_data()[i] = SampsonDistance(C, pts[i]);
        return out;
      },
      py::arg("conic"), py::arg("points"),
      "First-order geometric distances (N,) px of points (N, 2) to a conic.\n\n"
      ">>> sampson_distance(np.diag([1.0, 1.0, -1.0]), [[2.0, 0.0]])\narray([0.75])");

  py::class_<KcrBound> kcr(m, "KcrBound",
                           "KCR lower bound for unbiased ellipse estimators (see kcr_bound).");
  kcr.def_readonly("theta_rms", &KcrBound::theta_rms)
      .def_readonly("center_cov", &KcrBound::center_cov)
      .def_readonly("center_rms_px", &KcrBound::center_rms_px);
  SetFields(kcr, {"theta_rms", "center_cov", "center_rms_px"});
  m.def(
      "kcr_bound",
      [](const EllipseParams& truth, py::object points, double sigma_px, double f0) {
        const auto pts = ToPoints2(points, "true_points");
        if (!(sigma_px > 0.0)) ThrowValueError("sigma_px: must be positive");
        if (!(f0 > 0.0)) ThrowValueError("f0: must be positive");
        return ComputeKcrBound(truth, pts, sigma_px, f0);
      },
      py::arg("truth"), py::arg("true_points"), py::arg("sigma_px"), py::arg("f0") = 600.0,
      R"doc(The KCR bound for an ellipse from points with iid isotropic noise σ.

>>> e = EllipseParams(cx=0, cy=0, a=30, b=20, angle_rad=0)
>>> t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
>>> round(kcr_bound(e, np.c_[30 * np.cos(t), 20 * np.sin(t)], 0.1).center_rms_px, 4)
0.0204
)doc");
}

}  // namespace circlemetry::python
