// Gear measurement (metrology/gear_measurement.h) and the laser-tracker link
// (metrology/tracker_link.h).
#include "circlemetry/metrology/gear_measurement.h"

#include "bindings.h"
#include "circlemetry/metrology/gear_report.h"
#include "circlemetry/metrology/tracker_link.h"
#include "helpers.h"

namespace circlemetry::python {
namespace {

py::array_t<double> Mat3(const Eigen::Matrix3d& M) {
  py::array_t<double> out({py::ssize_t{3}, py::ssize_t{3}});
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out.mutable_at(r, c) = M(r, c);
  return out;
}

}  // namespace

void BindGearMeasurement(py::module_& m) {
  py::class_<GearMeasurement> gm(m, "GearMeasurement", R"doc(
The C++ measurement of one frame (gear_measurement.h), every field: the chosen pose (center_mm,
normal with n_z > 0, center_px = image of the true centre in the distorted frame), its
covariance, both pose candidates, the fitted addendum ellipse (ideal pixels) and the naive
ellipse-centre estimate, the corners used and rejected, timings. measure_gear wraps it in a
GearResult whose to_dict() is measure_gear's JSON line. ``status`` is "ok" or why not ("no_gear",
"gear_outside_frame", "spec_mismatch", "too_few_corners", "ellipse_fit_failed", "pose_failed",
"refused" with ``refused_by`` naming the integrity check); ``message`` says it in words.
)doc");
  gm.def_property_readonly("status", [](const GearMeasurement& g) { return EnumName(g.status); })
      .def_readonly("message", &GearMeasurement::message)
      .def_property_readonly("ok", &GearMeasurement::ok)
      .def_property_readonly("center_mm",
                             [](const GearMeasurement& g) { return ToArray(g.center_mm); })
      .def_property_readonly("normal", [](const GearMeasurement& g) { return ToArray(g.normal); })
      .def_property_readonly("center_px",
                             [](const GearMeasurement& g) { return ToArray(g.center_px); })
      .def_readonly("covariance", &GearMeasurement::covariance)
      .def_readonly("sigma_px", &GearMeasurement::sigma_px)
      .def_readonly("pose", &GearMeasurement::pose)
      .def_readonly("chosen", &GearMeasurement::chosen)
      .def_readonly("ambiguous", &GearMeasurement::ambiguous)
      .def_readonly("disambiguation", &GearMeasurement::disambiguation)
      .def_readonly("conic_ideal", &GearMeasurement::conic_ideal)
      .def_readonly("ellipse_ideal", &GearMeasurement::ellipse_ideal)
      .def_property_readonly("ellipse_center_px",
                             [](const GearMeasurement& g) { return ToArray(g.ellipse_center_px); })
      .def_readonly("fit_rms_px", &GearMeasurement::fit_rms_px)
      .def_readonly("corners_detected", &GearMeasurement::corners_detected)
      .def_readonly("corners_used", &GearMeasurement::corners_used)
      .def_property_readonly(
          "used_corners_px",
          [](const GearMeasurement& g) { return FromPoints2(g.used_corners_px); })
      .def_property_readonly(
          "rejected_corners_px",
          [](const GearMeasurement& g) { return FromPoints2(g.rejected_corners_px); })
      .def_readonly("teeth_coherence", &GearMeasurement::teeth_coherence)
      .def_readonly("strongest_teeth", &GearMeasurement::strongest_teeth)
      .def_readonly("refused_by", &GearMeasurement::refused_by,
                    "Name of the integrity check that refused the frame ('' when none did).")
      .def_readonly("blur_px", &GearMeasurement::blur_px,
                    "Measured edge spread σ of the used corners (px).")
      .def_readonly("blur_major_px", &GearMeasurement::blur_major_px,
                    "Widest σ of the PSF the whole-tooth-tip model fitted (px; = blur_px when "
                    "isotropic).")
      .def_readonly("blur_minor_px", &GearMeasurement::blur_minor_px,
                    "Narrowest σ of that PSF (px).")
      .def_readonly("blur_direction_deg", &GearMeasurement::blur_direction_deg,
                    "Direction of the PSF's major axis (deg from +x towards +y, [0, 180)); a "
                    "motion smear's direction.")
      .def_readonly("blur_anisotropic", &GearMeasurement::blur_anisotropic,
                    "The frame's PSF was found anisotropic and the corners fitted with it.")
      .def_readonly("blur_motion_length_px", &GearMeasurement::blur_motion_length_px,
                    "Length of the linear smear the PSF was fitted as (px, along "
                    "blur_direction_deg); 0 unless it was fitted as a segment.")
      .def_readonly("noise_dn", &GearMeasurement::noise_dn,
                    "Grey-level noise σ of the frame (raw values).")
      .def_readonly("resampling", &GearMeasurement::resampling,
                    "How many times the gear's crop was resampled (fine teeth); pixel fields "
                    "are in the frame's pixels either way.")
      .def_property_readonly("total_ms",
                             [](const GearMeasurement& g) { return g.timings.total_ms; });
  SetFields(gm, {"status",
                 "message",
                 "center_mm",
                 "normal",
                 "center_px",
                 "covariance",
                 "sigma_px",
                 "pose",
                 "chosen",
                 "ambiguous",
                 "disambiguation",
                 "ellipse_ideal",
                 "ellipse_center_px",
                 "fit_rms_px",
                 "corners_detected",
                 "corners_used",
                 "teeth_coherence",
                 "strongest_teeth",
                 "refused_by",
                 "blur_px",
                 "blur_major_px",
                 "blur_minor_px",
                 "blur_direction_deg",
                 "blur_anisotropic",
                 "blur_motion_length_px",
                 "noise_dn",
                 "resampling"});

  m.def(
      "_measure_gear",
      [](py::object image, const Camera& camera, const GearSpec& gear, py::object prior_normal,
         bool compute_covariance, int threads, const std::string& corner_search) {
        const ImageView view = ImageAsMat(image, "image");
        GearMeasurementOptions options;
        options.compute_covariance = compute_covariance;
        options.detector.corner_search = EnumFromName<CornerSearch>(corner_search);
        options.detector.threads = ToThreads(threads);  // the tooth-tip model follows it
        if (!prior_normal.is_none()) options.prior_normal = ToVector3(prior_normal, "prior_normal");
        py::gil_scoped_release release;
        return MeasureGear(view.mat, camera, gear, options);
      },
      py::arg("image"), py::arg("camera"), py::arg("gear"), py::arg("prior_normal") = py::none(),
      py::arg("compute_covariance") = true, py::arg("threads") = 0,
      py::arg("corner_search") = "css",
      "MeasureGear on one frame (GIL released); use circlemetry.measure_gear.");
  m.def(
      "gear_measurement_json",
      [](const std::string& frame, const GearMeasurement& g, const TrackerLink* link) {
        return GearMeasurementJsonLine(frame, g, link);
      },
      py::arg("frame"), py::arg("measurement"), py::arg("link") = nullptr,
      "measure_gear's JSON line for one frame (gear_report.h), as the CLI writes it.\n\n"
      ">>> json.loads(gear_measurement_json('f0', result.measurement))['frame']  # doctest: +SKIP");
  m.def(
      "naive_ellipse_center_mm",
      [](const GearMeasurement& g, const Camera& camera) {
        return ToArray(NaiveEllipseCenterMm(g, camera));
      },
      py::arg("measurement"), py::arg("camera"),
      "The biased estimate: the ray through the ellipse centre met with the measured plane.\n\n"
      ">>> naive_ellipse_center_mm(result.measurement, camera)  # doctest: +SKIP");

  // Tracker link ---------------------------------------------------------------------------------
  py::class_<TrackerTarget> target(
      m, "TrackerTarget",
      "A sphere target with its centre measured by the tracker.\n\n"
      ">>> TrackerTarget(name='A', radius_mm=19.05, tracker_mm=[0, 0, 0]).name\n'A'");
  DefKeywordInit(
      target, [](const TrackerTarget&) {}, "TrackerTarget(name=, radius_mm=, tracker_mm=)");
  target.def_readwrite("name", &TrackerTarget::name)
      .def_readwrite("radius_mm", &TrackerTarget::radius_mm);
  DefVectorField(target, "tracker_mm", &TrackerTarget::tracker_mm,
                 "Centre in the tracker frame (mm).");
  SetFields(target, {"name", "radius_mm", "tracker_mm"});
  m.def("load_targets", &ReadTargetsJson, py::arg("path"),
        "Read targets.json (list of TrackerTarget).\n\n>>> load_targets('targets.json')  # "
        "doctest: +SKIP");

  py::class_<LinkedTarget> linked(m, "LinkedTarget", "A target seen by camera and tracker.");
  linked.def_readonly("name", &LinkedTarget::name)
      .def_readonly("radius_mm", &LinkedTarget::radius_mm)
      .def_property_readonly("tracker_mm",
                             [](const LinkedTarget& t) { return ToArray(t.tracker_mm); })
      .def_property_readonly("camera_mm",
                             [](const LinkedTarget& t) { return ToArray(t.camera_mm); })
      .def_property_readonly("center_px",
                             [](const LinkedTarget& t) { return ToArray(t.center_px); })
      .def_property_readonly("residual_mm",
                             [](const LinkedTarget& t) { return ToArray(t.residual_mm); });
  SetFields(linked, {"name", "radius_mm", "tracker_mm", "camera_mm", "center_px", "residual_mm"});

  py::class_<TrackerLink> link(m, "TrackerLink", R"doc(
The rigid transform tracker_from_camera (R, t mm) with its covariance and residuals (link.json).

>>> link = TrackerLink.load("link.json")  # doctest: +SKIP
>>> link.transform_point([0.0, 0.0, 800.0])  # doctest: +SKIP
)doc");
  link.def_readonly("method", &TrackerLink::method)
      .def_property_readonly("R",
                             [](const TrackerLink& l) { return Mat3(l.tracker_from_camera.R); })
      .def_property_readonly("t",
                             [](const TrackerLink& l) { return ToArray(l.tracker_from_camera.t); })
      .def_readonly("covariance", &TrackerLink::covariance)
      .def_readonly("covariance_ok", &TrackerLink::covariance_ok)
      .def_readonly("rms_mm", &TrackerLink::rms_mm)
      .def_readonly("rms_px", &TrackerLink::rms_px)
      .def_readonly("targets", &TrackerLink::targets);
  link.def_static("load", &ReadLinkJson, py::arg("path"),
                  "Read link.json (as link_tracker writes it).\n\n"
                  ">>> TrackerLink.load('link.json').rms_mm  # doctest: +SKIP");
  link.def_static(
      "from_json", [](const std::string& text) { return ParseLinkJson(text); }, py::arg("text"),
      "Parse link.json text.\n\n"
      ">>> TrackerLink.from_json(open('link.json').read())  # doctest: +SKIP");
  link.def("to_json", &LinkJsonString,
           "link.json text.\n\n>>> TrackerLink.from_json(link.to_json()).rms_mm == link.rms_mm  # "
           "doctest: +SKIP");
  link.def(
      "save", [](const TrackerLink& l, const std::string& path) { WriteLinkJson(path, l); },
      py::arg("path"),
      "Write link.json atomically.\n\n>>> link.save('link.json')  # doctest: +SKIP");
  link.def(
      "transform_pose",
      [](const TrackerLink& l, py::object center_mm, py::object normal) {
        CirclePose pose;
        pose.center_mm = ToVector3(center_mm, "center_mm");
        pose.normal = ToVector3(normal, "normal");
        const TrackerCirclePose t = TransformCirclePoseToTracker(l, pose);
        return py::make_tuple(ToArray(t.center_mm), ToArray(t.normal));
      },
      py::arg("center_mm"), py::arg("normal"),
      "(centre, normal) of a circle pose in the tracker frame.\n\n"
      ">>> center, normal = link.transform_pose([0.0, 0.0, 800.0], [0.0, 0.0, 1.0])  # doctest: "
      "+SKIP");
  SetFields(link,
            {"method", "R", "t", "covariance", "covariance_ok", "rms_mm", "rms_px", "targets"});

  py::class_<LinkTrackerResult> ltr(m, "LinkTrackerResult",
                                    "link_tracker's result: status (\"ok\", \"too_few_spheres\", "
                                    "\"too_many_spheres\", \"sphere_failed\" or "
                                    "\"ambiguous_match\"), message, ok, the link, and how many "
                                    "spheres were detected.");
  ltr.def_property_readonly("status", [](const LinkTrackerResult& r) { return EnumName(r.status); })
      .def_readonly("message", &LinkTrackerResult::message)
      .def_property_readonly("ok", &LinkTrackerResult::ok)
      .def_readonly("link", &LinkTrackerResult::link)
      .def_property_readonly("num_detections",
                             [](const LinkTrackerResult& r) { return r.detections.size(); });
  SetFields(ltr, {"status", "message", "link", "num_detections"});

  m.def(
      "link_tracker",
      [](py::object image, const Camera& camera, const std::vector<TrackerTarget>& targets) {
        const ImageView view = ImageAsMat(image, "image");
        if (targets.size() < 3) ThrowValueError("targets: at least 3 sphere targets are needed");
        py::gil_scoped_release release;
        return LinkTrackerFromImage(view.mat, camera, targets);
      },
      py::arg("image"), py::arg("camera"), py::arg("targets"),
      R"doc(Camera ↔ laser-tracker link from one image of ≥ 3 sphere targets whose centres the
tracker measured: detect the silhouettes, locate each sphere in the camera frame, match and fit
tracker_from_camera. Failure is ok = False with a message.

>>> res = link_tracker(image, camera, load_targets("targets.json"))  # doctest: +SKIP
>>> res.link.save("link.json")  # doctest: +SKIP
)doc");
}

}  // namespace circlemetry::python
