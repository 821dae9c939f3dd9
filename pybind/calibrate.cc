// Calibration (calibrate.h) and its uncertainty (uncertainty.h).
#include "circlemetry/calib/calibrate.h"

#include "bindings.h"
#include "circlemetry/calib/calibration_report.h"
#include "circlemetry/calib/uncertainty.h"
#include "circlemetry/core/camera_io.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

ParamGroup ParamGroupFromString(const std::string& s) {
  if (s == "focal") return ParamGroup::kFocal;
  if (s == "principal_point") return ParamGroup::kPrincipalPoint;
  if (s == "distortion") return ParamGroup::kDistortion;
  ThrowValueError("fixed: unknown parameter group '" + s +
                  "' (known: focal, principal_point, distortion)");
}

template <typename Get>
py::array_t<double> Column2(const ViewResult& v, Get get) {
  std::vector<Eigen::Vector2d> pts;
  for (const CircleResidual& c : v.circles) pts.push_back(get(c));
  return FromPoints2(pts);
}

// camera.json contents for a calibration, as calib_circles writes them.
CameraFile ToCameraFile(const CalibrationResult& r) {
  CameraFile file = CameraFileFromCalibration(r);
  file.provenance = MakeProvenance("circlemetry-python");
  return file;
}

}  // namespace

void BindCalibrate(py::module_& m) {
  py::class_<ProjectionUncertainty> proj(m, "ProjectionUncertainty", R"doc(
Projection uncertainty (px) at one pixel, for the point at ``depth_mm`` on its ray.
``covariance``, ``worst_direction_stddev_px``, ``rms_stddev_px``: mrcal's rule (the point mapped
through every board frame and back, averaged; intrinsics and poses with their covariance), as
mrcal.projection_uncertainty. ``intrinsics_only_*``: the point fixed in the camera frame,
intrinsics alone. ``status`` is "ok", "no_ray" or "behind_camera" (``message`` says why; ``ok``
is False then).
)doc");
  proj.def_property_readonly("status",
                             [](const ProjectionUncertainty& p) { return EnumName(p.status); })
      .def_readonly("message", &ProjectionUncertainty::message)
      .def_property_readonly("ok", &ProjectionUncertainty::ok)
      .def_readonly("where", &ProjectionUncertainty::where)
      .def_property_readonly("pixel",
                             [](const ProjectionUncertainty& p) { return ToArray(p.pixel); })
      .def_readonly("depth_mm", &ProjectionUncertainty::depth_mm)
      .def_readonly("covariance", &ProjectionUncertainty::covariance)
      .def_readonly("worst_direction_stddev_px", &ProjectionUncertainty::worst_direction_stddev_px)
      .def_readonly("rms_stddev_px", &ProjectionUncertainty::rms_stddev_px)
      .def_readonly("intrinsics_only_covariance",
                    &ProjectionUncertainty::intrinsics_only_covariance)
      .def_readonly("intrinsics_only_worst_direction_stddev_px",
                    &ProjectionUncertainty::intrinsics_only_worst_direction_stddev_px)
      .def_readonly("intrinsics_only_rms_stddev_px",
                    &ProjectionUncertainty::intrinsics_only_rms_stddev_px);
  SetFields(proj, {"status", "message", "where", "pixel", "depth_mm", "covariance",
                   "worst_direction_stddev_px", "rms_stddev_px", "intrinsics_only_covariance",
                   "intrinsics_only_worst_direction_stddev_px", "intrinsics_only_rms_stddev_px"});

  py::class_<CalibrationUncertainty> unc(m, "CalibrationUncertainty", R"doc(
Uncertainty of a calibration: σ from the residuals, the intrinsics covariance (params order) and
its standard deviations, and the projection uncertainty at the centre and corners (both rules, see
ProjectionUncertainty). ``full_parameter_covariance``: σ² (JᵀJ)⁻¹ over the intrinsics and then
(rvec, tvec) of every used view, dense (empty when read back from camera.json).
``status`` is "ok", "not_computed", "no_redundancy", "jacobian_failed" or "not_determined"
(``message`` says why; ``ok`` is False then).
)doc");
  unc.def_property_readonly("status",
                            [](const CalibrationUncertainty& u) { return EnumName(u.status); })
      .def_readonly("message", &CalibrationUncertainty::message)
      .def_property_readonly("ok", &CalibrationUncertainty::ok)
      .def_readonly("sigma_px", &CalibrationUncertainty::sigma_px)
      .def_readonly("num_residuals", &CalibrationUncertainty::num_residuals)
      .def_readonly("num_free_parameters", &CalibrationUncertainty::num_free_parameters)
      .def_readonly("intrinsics_covariance", &CalibrationUncertainty::intrinsics_covariance)
      .def_property_readonly("intrinsics_stddev",
                             [](const CalibrationUncertainty& u) {
                               return py::array_t<double>(
                                   static_cast<py::ssize_t>(u.intrinsics_stddev.size()),
                                   u.intrinsics_stddev.data());
                             })
      .def_readonly("projection", &CalibrationUncertainty::projection)
      .def_property_readonly("full_parameter_covariance", [](const CalibrationUncertainty& u) {
        return u.views.empty() ? Eigen::MatrixXd(0, 0) : FullParameterCovariance(u);
      });
  SetFields(unc, {"status", "message", "sigma_px", "num_residuals", "num_free_parameters",
                  "intrinsics_covariance", "intrinsics_stddev", "projection"});

  py::class_<ViewResult> view(m, "CalibrationView", R"doc(
One input view of a calibration: whether it was used (else why not), its pose camera_from_board
(rvec Rodrigues, tvec mm), RMS, and per-circle arrays (N,) / (N, 2): indices, observed_px,
predicted_px, residual_px (observed − predicted) and eccentricity_px (what iterate/exact model).
)doc");
  view.def_readonly("source", &ViewResult::source)
      .def_readonly("used", &ViewResult::used)
      .def_readonly("rejection_reason", &ViewResult::rejection_reason)
      .def_property_readonly("rvec", [](const ViewResult& v) { return ToArray(v.rvec); })
      .def_property_readonly("tvec", [](const ViewResult& v) { return ToArray(v.tvec); })
      .def_readonly("rms_px", &ViewResult::rms_px)
      .def_property_readonly("indices",
                             [](const ViewResult& v) {
                               py::array_t<int64_t> out(static_cast<py::ssize_t>(v.circles.size()));
                               for (size_t i = 0; i < v.circles.size(); ++i)
                                 out.mutable_data()[i] = v.circles[i].index;
                               return out;
                             })
      .def_property_readonly("observed_px",
                             [](const ViewResult& v) {
                               return Column2(
                                   v, [](const CircleResidual& c) { return c.observed_px; });
                             })
      .def_property_readonly("predicted_px",
                             [](const ViewResult& v) {
                               return Column2(
                                   v, [](const CircleResidual& c) { return c.predicted_px; });
                             })
      .def_property_readonly("residual_px",
                             [](const ViewResult& v) {
                               return Column2(
                                   v, [](const CircleResidual& c) { return c.residual_px; });
                             })
      .def_property_readonly("eccentricity_px", [](const ViewResult& v) {
        return Column2(v, [](const CircleResidual& c) { return c.eccentricity_px; });
      });
  SetFields(view, {"source", "used", "rejection_reason", "rvec", "tvec", "rms_px"});

  py::class_<IterationRecord> iter(m, "CalibrationIteration",
                                   "One outer iteration of method 'iterate' (0 = the start).");
  iter.def_readonly("iteration", &IterationRecord::iteration)
      .def_property_readonly("params",
                             [](const IterationRecord& r) {
                               return py::array_t<double>(static_cast<py::ssize_t>(r.params.size()),
                                                          r.params.data());
                             })
      .def_readonly("rms_px", &IterationRecord::rms_px)
      .def_readonly("max_offset_change_px", &IterationRecord::max_offset_change_px)
      .def_readonly("mean_offset_px", &IterationRecord::mean_offset_px);
  SetFields(iter, {"iteration", "params", "rms_px", "max_offset_change_px", "mean_offset_px"});

  py::class_<UnseededOpenCvRun> unseeded(m, "UnseededOpenCvRun", R"doc(
What cv::calibrateCamera alone (its own start, its default 30 iterations) gives on the same
observations, against the minimum the zhang method reports (calibrate_views(check_unseeded_opencv=True)).
``run`` is False when it was not tried (``note`` says why).
)doc");
  unseeded.def_readonly("run", &UnseededOpenCvRun::run)
      .def_readonly("reached_minimum", &UnseededOpenCvRun::reached_minimum)
      .def_readonly("rms_px", &UnseededOpenCvRun::rms_px)
      .def_property_readonly("params",
                             [](const UnseededOpenCvRun& r) {
                               return py::array_t<double>(static_cast<py::ssize_t>(r.params.size()),
                                                          r.params.data());
                             })
      .def_readonly("time_s", &UnseededOpenCvRun::time_s)
      .def_readonly("note", &UnseededOpenCvRun::note);
  SetFields(unseeded, {"run", "reached_minimum", "rms_px", "params", "time_s", "note"});

  py::class_<CalibrationResult> res(m, "CalibrationResult", R"doc(
Result of one calibration method. ``status``: "ok", "not_converged" or "failed" (``message`` says
why); ``camera``; OpenCV's ``rms_px``; ``views`` (one CalibrationView per input view);
``history`` (method 'iterate'); ``uncertainty``. ``save(path)`` writes camera.json (or YAML /
.cameramodel by extension) with this metadata.
)doc");
  res.def_property_readonly("method", [](const CalibrationResult& r) { return ToString(r.method); })
      .def_property_readonly("status",
                             [](const CalibrationResult& r) { return ToString(r.status); })
      .def_readonly("message", &CalibrationResult::message)
      .def_readonly("camera", &CalibrationResult::camera)
      .def_readonly("views", &CalibrationResult::views)
      .def_readonly("rms_px", &CalibrationResult::rms_px)
      .def_readonly("num_observations", &CalibrationResult::num_observations)
      .def_readonly("solver_iterations", &CalibrationResult::solver_iterations)
      .def_readonly("history", &CalibrationResult::history)
      .def_readonly("uncertainty", &CalibrationResult::uncertainty)
      .def_readonly("solve_time_s", &CalibrationResult::solve_time_s)
      .def_readonly("board_warp_estimated", &CalibrationResult::board_warp_estimated,
                    "The board warp was fitted (calibrate_views(board_warp=True)).")
      .def_property_readonly(
          "board_warp_mm", [](const CalibrationResult& r) { return ToArray(r.board_warp_mm); },
          "mrcal's calobject_warp (k_x, k_y), mm along the board's z; zero when not fitted.")
      .def_property_readonly(
          "board_warp_stddev_mm",
          [](const CalibrationResult& r) { return ToArray(r.board_warp_stddev_mm); },
          "σ of board_warp_mm (mm).")
      .def_property_readonly("start_params",
                             [](const CalibrationResult& r) {
                               return py::array_t<double>(
                                   static_cast<py::ssize_t>(r.start_params.size()),
                                   r.start_params.data());
                             })
      .def_readonly("start_rms_px", &CalibrationResult::start_rms_px)
      .def_readonly("start_time_s", &CalibrationResult::start_time_s)
      .def_readonly("unseeded_opencv", &CalibrationResult::unseeded_opencv,
                    "zhang with check_unseeded_opencv: what OpenCV alone would have given.")
      .def_property_readonly("views_used", &CalibrationResult::views_used)
      .def_property_readonly("mean_board_distance_mm", &CalibrationResult::mean_board_distance_mm)
      .def_property_readonly("ok", &CalibrationResult::ok);
  res.def(
      "save",
      [](const CalibrationResult& r, const std::string& path) {
        WriteCameraAny(path, ToCameraFile(r));
      },
      py::arg("path"),
      "Write the calibrated camera with its metadata (format by extension).\n\n"
      ">>> result.save('camera.json')  # doctest: +SKIP");
  res.def(
      "projection_uncertainty",
      [](const CalibrationResult& r, py::handle pixels, py::object depth_mm) {
        const std::vector<Eigen::Vector2d> q = ToPoints2(pixels, "pixels");
        const double depth = depth_mm.is_none() ? r.mean_board_distance_mm()
                                                : ToFinite(depth_mm.cast<double>(), "depth_mm");
        py::gil_scoped_release release;
        return ProjectionUncertaintyAtPixels(r, q, depth);
      },
      py::arg("pixels"), py::arg("depth_mm") = py::none(),
      "Projection uncertainty (list of ProjectionUncertainty, one per pixel of ``pixels`` (N, 2))\n"
      "for the point at ``depth_mm`` (default: the mean board distance) on each pixel's ray.\n\n"
      ">>> result.projection_uncertainty([[100.0, 80.0]])[0].worst_direction_stddev_px"
      "  # doctest: +SKIP");
  res.def(
      "to_json", [](const CalibrationResult& r) { return CameraJsonString(ToCameraFile(r)); },
      "camera.json text of this calibration, as save() writes it.\n\n"
      ">>> Camera.from_json(result.to_json()) == result.camera  # doctest: +SKIP");
  SetFields(res,
            {"method", "status", "message", "camera", "rms_px", "num_observations", "views_used",
             "uncertainty", "views", "history", "solve_time_s", "unseeded_opencv"});

  m.def(
      "calibrate_views",
      [](const std::vector<ViewObservations>& views, const BoardSpec& board,
         std::pair<int, int> image_size, const std::string& method, const std::string& lens_model,
         const std::vector<std::string>& fixed, py::object initial_params, int max_iterations,
         double tolerance_px, int samples_per_circle, int min_circles_per_view, int min_views,
         bool compute_uncertainty, int threads, bool mrcal_outlier_rejection,
         py::object num_threads, bool board_warp, bool mrcal_regularization,
         bool check_unseeded_opencv) {
        CalibrationOptions o;
        o.method = CalibrationMethodFromString(method);
        o.lens_model = LensModelFromName(lens_model);
        for (const auto& g : fixed) o.fixed_groups.push_back(ParamGroupFromString(g));
        if (!initial_params.is_none())
          o.initial_params = ToDoubleVector(initial_params, "initial_params");
        if (max_iterations < 1) ThrowValueError("max_iterations: must be >= 1");
        if (!(tolerance_px > 0.0)) ThrowValueError("tolerance_px: must be positive");
        if (samples_per_circle < 8) ThrowValueError("samples_per_circle: must be >= 8");
        if (!num_threads.is_none()) {  // the keyword's name before threads= (0.1)
          if (PyErr_WarnEx(PyExc_DeprecationWarning,
                           "calibrate_views: num_threads= is deprecated, use threads=", 1) != 0) {
            throw py::error_already_set();
          }
          threads = ToThreads(num_threads.cast<int>(), "num_threads");
        }
        o.max_iterations = max_iterations;
        o.tolerance_px = tolerance_px;
        o.samples_per_circle = samples_per_circle;
        o.min_circles_per_view = min_circles_per_view;
        o.min_views = min_views;
        o.compute_uncertainty = compute_uncertainty;
        o.num_threads = ToThreads(threads);
        o.mrcal_outlier_rejection = mrcal_outlier_rejection;
        o.estimate_board_warp = board_warp;
        o.mrcal_regularization = mrcal_regularization;
        o.check_unseeded_opencv = check_unseeded_opencv;
        board.Validate("board");
        py::gil_scoped_release release;
        return Calibrate(o, board, views, Eigen::Vector2i(image_size.first, image_size.second));
      },
      py::arg("views"), py::arg("board"), py::arg("image_size"), py::arg("method") = "iterate",
      py::arg("lens_model") = "opencv5", py::arg("fixed") = std::vector<std::string>{},
      py::arg("initial_params") = py::none(), py::arg("max_iterations") = 20,
      py::arg("tolerance_px") = 1e-4, py::arg("samples_per_circle") = 64,
      py::arg("min_circles_per_view") = 8, py::arg("min_views") = 3,
      py::arg("compute_uncertainty") = true, py::arg("threads") = 0,
      py::arg("mrcal_outlier_rejection") = false, py::arg("num_threads") = py::none(),
      py::arg("board_warp") = false, py::arg("mrcal_regularization") = false,
      py::arg("check_unseeded_opencv") = false,
      R"doc(Calibrate from detections (list of ViewObservations) with one method:
"zhang" (OpenCV on the measured centres, biased), "iterate" (the paper's eccentricity
compensation), "exact" (conic-aware bundle adjustment) or "mrcal". ``fixed`` lists parameter
groups held fixed ("focal", "principal_point", "distortion"). ``threads`` bounds the threads of
the eccentricities and Jacobians (0 = get_threads(); see set_threads; Ceres solves on one).
``board_warp``
fits mrcal's two-parameter board deformation (iterate, exact, mrcal; result.board_warp_mm);
``mrcal_regularization`` adds mrcal's own regularisation terms (mrcal method);
``check_unseeded_opencv`` (zhang) also runs cv::calibrateCamera from its own start and says in
``result.unseeded_opencv`` whether it would have reached the same minimum. The views'
``weights`` scale their residuals (zhang ignores them). Bad input (too few
views, wrong sizes) raises ValueError naming the view; numerical failure is ``status``.

See circlemetry.calibrate for images in, several methods compared.

>>> result = calibrate_views(views, board, (2304, 1750), method="exact")  # doctest: +SKIP
)doc");
}

}  // namespace circlemetry::python
