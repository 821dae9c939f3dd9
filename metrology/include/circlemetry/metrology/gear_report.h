// Presenting a gear measurement: the per-frame JSON line of measure_gear
// (docs/design.md#measurement-results) and an overlay image for checking it by eye.
//
// JSON (one object per frame, one line):
//   {"frame", "ok", "error" (null or message),
//    "center_mm" [x,y,z], "normal" [nx,ny,nz] (n_z > 0), "center_px" (image of the true centre,
//    distorted pixels of the frame), "ellipse" {cx, cy, a, b, angle_deg} (the fitted addendum
//    ellipse in ideal = undistorted pixels), "ellipse_center_px" (its centre in the frame: the
//    naive estimate, shown for comparison), "corners_detected", "corners_used",
//    "sigma" {"center_mm" [σx,σy,σz], "normal_deg", "corner_px"}, "center_cov_mm2" (3×3),
//    "ambiguous", "disambiguation", "normal_candidates" [[..],[..]] and "center_candidates_mm"
//    (both, always), "root_corners_used" (the root-circle cue's corners, 0 when it did not
//    run), "root_diameter_mm" (its fitted root, null unless it decided), "fit_rms_px",
//    "teeth_coherence", "timing_ms", the integrity checks (gear_integrity.h): "checks" {name:
//    {passed, refuses, value, limit, detail}}, "refused_by" (the check that made ok false, or
//    null), "warnings" (failed checks that do not refuse), "blur_px" (measured edge spread σ),
//    "tip_land_deg" (measured), "largest_uncovered_arc_deg", "uncovered_arcs_deg" [[begin, end],
//    ...] (on the measured plane), "residual_lag1", "residual_excess", "sigma_inflation",
//    "teeth_off_circle", "corner_residuals_px", "noise_dn", "blur_anisotropy_px",
//    "whole_tooth_tip_model", "blur_major_px" / "blur_minor_px" / "blur_direction_deg" (the frame's
//    blur as an ellipse: σ along and across its major axis, the axis from +x towards +y) and
//    "blur_anisotropic" (whether the whole-tooth-tip model used the directional part),
//    "blur_motion_length_px" (the fitted linear smear's length along blur_direction_deg, null
//    unless the PSF was fitted as a segment), and with a link "tracker" {"center_mm", "normal",
//    "center_sigma_mm"}}.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "circlemetry/core/camera.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/tracker_link.h"

namespace circlemetry {

// `link` may be null. Failed measurements give ok = false with the error and null values.
std::string GearMeasurementJsonLine(const std::string& frame, const GearMeasurement& m,
                                    const TrackerLink* link = nullptr);
// A frame that could not be measured at all (unreadable file, size mismatch, ...).
std::string GearFailureJsonLine(const std::string& frame, const std::string& error);

// BGR overlay, downscaled so its longer side is at most max_side: used corners (green), rejected
// tip corners (red), other CSS corners (grey dots), root corners of the root-circle cue (small
// orange circles, when it ran), the fitted ellipse mapped into the frame
// (yellow), the image of the true centre (green cross) and the ellipse centre (magenta cross).
cv::Mat RenderGearOverlay(const cv::Mat& image, const Camera& camera, const GearMeasurement& m,
                          int max_side = 4096);

}  // namespace circlemetry
