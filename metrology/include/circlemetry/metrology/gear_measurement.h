// The addendum circle of a gear from one frame: centre (mm) and axis in the camera frame
// (Kong et al. 2021 §1.1–1.4, done exactly; docs/measure_gear.md).
//
//   tip corners (addendum_detector.h, distorted pixels)
//   → undistorted with the camera model: the points then lie exactly on a conic, so there is no
//     quasi-eccentricity to compensate (docs/algorithms.md#where-it-must-be-compensated)
//   → robust HyperLS ellipse: least-median-of-squares over 5-point subsets spread around the
//     circle, then HyperLS refits that drop points beyond k·1.4826·MAD of the Sampson distances
//     (corners of the far face, occluder edges, boss edges)
//   → circle pose from the conic and the addendum radius (circle_pose.h), both candidates, the
//     choice by a prior axis, else the root circle (root_circle_cue.h: the flank–root corners
//     must lie on a circle of the same plane about the same centre), else the boss-occlusion or
//     far-face cue, and first-order covariance
//   → consistency checks against the spec: range implied by the diameter, tooth count from the
//     periodicity of the corners around the fitted circle.
//
// The image of the true centre is the pole of the vanishing line, not the ellipse centre; the
// ellipse centre is reported too (the "naive" method) because its offset is what the paper's
// compensation is about.
#pragma once

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/conic.h"
#include "circlemetry/metrology/addendum_detector.h"
#include "circlemetry/metrology/circle_pose.h"
#include "circlemetry/metrology/gear_integrity.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/metrology/robust_ellipse.h"
#include "circlemetry/metrology/root_circle_cue.h"
#include "circlemetry/metrology/tooth_tip_fit.h"

namespace circlemetry {

struct GearMeasurementOptions {
  AddendumDetectorOptions detector;
  RobustEllipseOptions robust;
  int min_corners = 12;
  // Of the detected corners; well below 1/2 because a tilted 3-D gear shows tip corners of both
  // end faces (and the swept flanks) in its silhouette.
  double min_inlier_fraction = 0.3;
  // Plausible working range: a diameter that does not match the image puts the gear outside it.
  double min_distance_mm = 100.0;
  double max_distance_mm = 5000.0;
  // Tooth-count check: corner periodicity at the spec's count must reach this fraction of the
  // strongest periodicity found (and this absolute coherence).
  double min_teeth_coherence_ratio = 0.7;
  double min_teeth_coherence = 0.3;
  bool compute_covariance = true;  // first-order σ (one pass over the corners + 12 poses)
  std::optional<Eigen::Vector3d> prior_normal;  // e.g. the fixture's nominal axis
  // Without a decisive prior: detect the root corners in a second ring at the root and let the
  // root circle pick the candidate (root_circle_cue.h); costs a second corner pass.
  bool use_root_circle = true;
  // The root pass first processes at most this many sectors of its ring (~200 px of arc each),
  // spread around the turn: all of them at 1/4 scale, every 4th on a 9216×7000 frame, whose
  // root corners are ~4× as precise. The other sectors only when that subset does not decide.
  // 0 = always the whole ring.
  int root_max_sectors = 32;
  // Ceiling of the root corners' edge-fit arms (the tip corners' is detector.max_arm_px, 30 px):
  // reached on large frames only (a 1/4-scale root land is ~10 px). Two thirds of the pixels,
  // and on 9216×7000 frames more root corners on one ellipse than with 30 px arms (in
  // bench_gear_accuracy's full-size rows it decides the two frames at 4–5° that 30 px left
  // ambiguous with "neither candidate explains the root corners").
  double root_max_arm_px = 20.0;
  RootCircleCueOptions root_circle;
  GearIntegrityOptions integrity;
  // Teeth finer than this pitch (px, along the tip circle) are measured on the gear's crop
  // resampled 2–max_resampling× (bicubic): their lands are too short for the edge fits at the
  // frame's sampling. 0 = never.
  double min_tooth_pitch_px = 32.0;
  double max_resampling = 4.0;
  // Floor of the edge fits' blur support (detector.edge.blur_support_px) when it is sized from
  // the frame's measured blur (3σ + 0.5 px): the pixel footprint alone needs about this much.
  double min_blur_support_px = 1.2;
  // Edges wider than the edge fits' band: where the widest edges (90th percentile of the fitted
  // widths) are wider than min_wide_edge_width_px (a 0.7 px lens blur fits 0.7 px; a rounded or
  // chamfered tip at 1/4 scale reaches 0.85 px) and the tip land is at least
  // min_land_per_band_start times k·(median width) + 0.5 px, the frame is detected again with
  // each arm's band and start sized from its measured blur (detector.edge.blur_sigmas = k).
  // 0 = never.
  double edge_band_blur_sigmas = 3.0;
  double min_wide_edge_width_px = 1.0;
  double min_land_per_band_start = 4.0;
  // The whole-tooth-tip model (tooth_tip_fit.h), used where the measured blur exceeds tip land /
  // integrity.min_land_per_blur. Its `threads` left at 0 takes detector.threads.
  ToothTipFitOptions tooth_tip;
  // Measure again with the tip land of the corner pairs when it differs from the spec's by more
  // than this fraction (the arms of the edge fits are sized from it).
  double remeasure_tip_land_mismatch = 0.1;

  // Throws InputError naming the field ("gear measurement options: <field> ...") for a value no
  // measurement can use (counts, fractions outside [0, 1], a distance range that is empty, a
  // prior normal that is not a finite non-zero vector, a resampling below 1), and validates the
  // detector's options. MeasureGear calls it first, so CLIs and bindings get the same message.
  void Validate() const;
};

struct GearMeasurementTimings {
  double detect_ms = 0, fit_ms = 0, pose_ms = 0, total_ms = 0;
  double root_ms = 0;              // root-corner pass of the root-circle cue (part of pose_ms)
  AddendumTimings root_detection;  // the root pass's detector stages, when it ran
};

enum class GearMeasurementStatus {
  kOk,
  kNoGear,            // no gear in the frame (or a blob without teeth)
  kGearOutsideFrame,  // the ring around the gear lies outside the frame
  kSpecMismatch,      // the gear spec does not match the image (depth, corner count, radius)
  kTooFewCorners,     // too few tooth-tip corners found, usable or agreeing on one ellipse
  kEllipseFitFailed,  // the robust addendum ellipse fit failed
  kPoseFailed,        // no circle pose from the fitted conic
  kRefused,           // an integrity check refused the frame (`refused_by` names it)
};
template <>
struct EnumNameTable<GearMeasurementStatus> {
  static constexpr std::string_view kWhat = "gear measurement status";
  static constexpr std::array<std::pair<GearMeasurementStatus, std::string_view>, 8> kNames = {{
      {GearMeasurementStatus::kOk, "ok"},
      {GearMeasurementStatus::kNoGear, "no_gear"},
      {GearMeasurementStatus::kGearOutsideFrame, "gear_outside_frame"},
      {GearMeasurementStatus::kSpecMismatch, "spec_mismatch"},
      {GearMeasurementStatus::kTooFewCorners, "too_few_corners"},
      {GearMeasurementStatus::kEllipseFitFailed, "ellipse_fit_failed"},
      {GearMeasurementStatus::kPoseFailed, "pose_failed"},
      {GearMeasurementStatus::kRefused, "refused"},
  }};
};

struct GearMeasurement {
  GearMeasurementStatus status = GearMeasurementStatus::kNoGear;
  std::string message;  // why not, when !ok()
  // The chosen solution (camera frame, mm; n_z > 0) and the image of the true centre in the
  // distorted pixels of the frame.
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();
  CirclePoseCovariance covariance;  // of the chosen solution
  double sigma_px = 0.0;            // corner noise used for the covariance (from the residuals)
  CirclePoseResult pose;            // both candidates
  int chosen = 0;
  bool ambiguous = false;      // no cue separated the two normals (both are reported)
  std::string disambiguation;  // cue used and its reason
  // The fitted addendum ellipse, in ideal (undistorted) pixels, and its centre mapped back to the
  // distorted frame: the naive "ellipse centre" estimate of center_px.
  Conic conic_ideal = Conic::Zero();
  EllipseParams ellipse_ideal;
  Eigen::Vector2d ellipse_center_px = Eigen::Vector2d::Zero();
  double fit_rms_px = 0.0;
  int corners_detected = 0;
  int corners_used = 0;
  std::vector<Eigen::Vector2d> used_corners_px;      // distorted pixels
  std::vector<Eigen::Vector2d> rejected_corners_px;  // tip corners rejected by the robust fit
  // Signed distance (ideal px, outside > 0) of each used corner to the fitted ellipse, in the
  // order of used_corners_px.
  std::vector<double> corner_residuals_px;
  // Root corners of the root-circle cue (distorted pixels), when it ran; `root_corners_used` of
  // them lie on one ellipse.
  std::vector<Eigen::Vector2d> root_corners_px;
  int root_corners_used = 0;
  double root_diameter_mm = 0.0;  // fitted by the cue for the chosen candidate (0 if not run)
  double teeth_coherence = 0.0;   // at the spec's tooth count (worst candidate in play)
  int strongest_teeth = 0;        // strongest corner periodicity among teeth − 2 … teeth + 2
  // The integrity checks (gear_integrity.h); `refused_by` names the one that refused the frame.
  GearIntegrity integrity;
  std::string refused_by;
  double blur_px = 0.0;   // measured edge spread σ of the used corners (median)
  double noise_dn = 0.0;  // grey-level noise σ of the frame (raw values)
  // 90th − 10th percentile of the used corners' fitted edge spreads (px): a direction-dependent
  // blur (motion, astigmatism) shows here.
  double blur_anisotropy_px = 0.0;
  // The tip corners come from the whole-tooth-tip model (heavy blur), not the edge fits.
  bool whole_tooth_tip_model = false;
  // The PSF the whole-tooth-tip model found (tooth_tip_fit.h, ToothTipBlur): principal σ (px,
  // without the pixel footprint) and the major axis' direction (deg from +x towards +y, [0, 180)).
  // A linear motion smear of length L along the major axis adds L²/12 to major² − minor². Without
  // that model, or when the frame's blur showed no significant anisotropy, major = minor =
  // blur_px and blur_anisotropic is false.
  double blur_major_px = 0.0;
  double blur_minor_px = 0.0;
  double blur_direction_deg = 0.0;
  bool blur_anisotropic = false;
  // The anisotropic PSF was fitted as a linear smear (a segment ⊗ a Gaussian): its length (px,
  // along blur_direction_deg; blur_minor_px is the Gaussian's σ). 0 when W (a Gaussian) fitted
  // the teeth better, or no anisotropic PSF was fitted.
  double blur_motion_length_px = 0.0;
  AddendumDetection detection;
  // The gear was measured on its crop resampled this many times (teeth finer than
  // GearMeasurementOptions::min_tooth_pitch_px); every pixel field is in the frame's pixels.
  int resampling = 1;
  GearMeasurementTimings timings;
  bool ok() const { return status == GearMeasurementStatus::kOk; }
};

// Throws InputError when the image does not match the camera (size) or the gear spec is invalid;
// every other failure (no gear, spec mismatch, too few corners, fit failure, a refusal) is a
// status with a message.
GearMeasurement MeasureGear(const cv::Mat& image, const Camera& camera, const GearSpec& gear,
                            const GearMeasurementOptions& options = {});

// The naive estimate of the 3-D centre: the ray through the ellipse centre intersected with the
// measured plane — what measuring from the ellipse centre gives.
Eigen::Vector3d NaiveEllipseCenterMm(const GearMeasurement& m, const Camera& camera);

}  // namespace circlemetry
