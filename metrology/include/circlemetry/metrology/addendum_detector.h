// Tooth-tip corners of a gear in one frame (Kong et al. 2021 §1.1–1.2), found without touching the
// full-resolution frame outside a thin annulus:
//
//   1. coarse localisation on a decimated copy (mean of the 2×2 pixels at the centre of each D×D
//      block, so u_full = (u_small + 0.5)·D − 0.5; Otsu; the polarity owning the frame border is
//      the background, the largest blob of the other one the gear): an ellipse fitted to its
//      outline (only its toothed part when a smooth occluder or fixture edge merges with the blob,
//      and robustly when much of it is foreign) and the 95th / 5th
//      percentiles of the outline's elliptical radius give rough tip and root ellipses;
//   2. an annular ROI from part of the tooth depth below the tip (`ring_inner_depth`; 1 = the
//      root, as in the paper) to just outside the tip, cut into overlapping angular sectors
//      processed in parallel;
//   3. per sector: 3×3 Sobel, Canny with thresholds from the gradient histogram of the whole ring
//      (edge_contours.h), chain tracing with gap filling, improved CSS corners (css_corners.h);
//   4. the tooth-tip corners are the convex CSS corners near the tip ellipse where a roughly
//      tangential arm (the tip land) meets an inward arm (the flank) — two per visible tooth;
//   5. sub-pixel refinement (subpixel_corner.h): the paper's 3×3 quadratic on a corner response, or
//      (default) the intersection of edge-model fits of the tip land and the flank.
//
// Corners are in the distorted pixels of the frame; undistortion and the ellipse fit are the job
// of gear_measurement.h.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"
#include "circlemetry/core/enum_names.h"
#include "circlemetry/core/gray_levels.h"
#include "circlemetry/metrology/css_corners.h"
#include "circlemetry/metrology/edge_contours.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/metrology/subpixel_corner.h"

namespace circlemetry {

enum class SubpixelMethod {
  kNone,              // CSS pixel positions
  kQuadratic,         // the paper's 3×3 quadratic fit of the Shi–Tomasi response (eq. 4–5)
  kEdgeIntersection,  // intersect edge-model fits of tip land and flank (default)
};
template <>
struct EnumNameTable<SubpixelMethod> {
  static constexpr std::string_view kWhat = "sub-pixel method";
  static constexpr std::array<std::pair<SubpixelMethod, std::string_view>, 3> kNames = {{
      {SubpixelMethod::kEdgeIntersection, "edge"},
      {SubpixelMethod::kQuadratic, "quadratic"},
      {SubpixelMethod::kNone, "none"},
  }};
};
std::string ToString(SubpixelMethod m);                         // "none", "quadratic", "edge"
SubpixelMethod SubpixelMethodFromString(const std::string& s);  // throws InputError

// Which corners of the tooth profile to find. Tip corners (tip land meets flank; convex, on the
// addendum circle) are the measurement. Root corners (flank meets root land; concave, on the root
// circle, a second circle concentric with and coplanar to the addendum circle) fix which of the two
// poses of the addendum circle is the true one (root_circle_cue.h); they are searched in the mirror
// image of the tip corners' ring, from just inside the root up ring_inner_depth of the tooth
// depth, best placed by `tip_ellipse_hint` (the measured addendum ellipse).
enum class GearCornerKind { kTip, kRoot };

// How the tip corners are found before their sub-pixel step.
enum class CornerSearch {
  // Canny edges of the whole ring, chains and the improved CSS corners (steps 2–4 above; the
  // paper's method, and the default).
  kCss,
  // No edge images: two grey-level profiles along the ring cross every tooth's flanks, a radial
  // one its tip land, and each corner starts where the flank's line meets the land's
  // (addendum_profile_search.cc). A few thousand samples instead of the ring's gradients, edges
  // and chains; tip corners only (root corners always use kCss).
  kProfiles,
};
template <>
struct EnumNameTable<CornerSearch> {
  static constexpr std::string_view kWhat = "corner search";
  static constexpr std::array<std::pair<CornerSearch, std::string_view>, 2> kNames = {{
      {CornerSearch::kCss, "css"},
      {CornerSearch::kProfiles, "profiles"},
  }};
};

// Sizes in these options come in two kinds, because a frame can show the gear at any scale (the
// paper's 9216×7000 frames have a tooth pitch of ~180 px, their 1/4-scale copies ~44 px):
//  * sizes of the gear's geometry (ring widths, arm lengths, smoothing scales that must not merge
//    the two corners of a tip land) are fractions of the tooth pitch, tip land or tooth depth in
//    pixels, which are derived per frame from the spec and the coarse tip ellipse
//    (ToothScalePx below); where a pixel value is given it is a ceiling reached only at large
//    scales;
//  * sizes of the image formation (blur, the 3×3 Sobel support, pixel staircase, noise) and of
//    the work split stay in pixels.
struct AddendumDetectorOptions {
  // Coarse localisation factor; 0 = automatic, about 1/450 of the shorter image side (16 for the
  // paper's 9216×7000 frames), so the decimated gear has a similar size in any frame.
  int decimation = 0;
  // Inner ring edge as a fraction of the rough tooth depth below the tip (1 = the root circle,
  // as in the paper); the tip corners only need the upper part of the flanks.
  double ring_inner_depth = 0.4;
  // Added outside the tip and inside the inner edge, in tooth pitches (12 px at a 180 px pitch);
  // at least half the decimation factor + 1 px, the resolution of the coarse tip ellipse.
  double ring_margin_pitch = 0.07;
  double sector_length_px = 200.0;  // arc length of one sector at the tip (work split)
  // Each side; corners are kept by their own sector only. It holds the chain context of a corner
  // near the sector end (CSS smoothing and angle arms, both in samples).
  double sector_overlap_px = 32.0;
  double canny_low_ratio = 0.5;
  // CSS options; sigma_high / sigma_low are ceilings: they are lowered to tip land / 3.5 and
  // tip land / 10 (not below 1 and 0.5 samples) so the two corners of one tip land stay apart.
  CssOptions css;
  // Chain tracing; min_length is a ceiling, lowered to half the tooth pitch.
  EdgeTraceOptions trace;
  GearCornerKind corner_kind = GearCornerKind::kTip;
  // Tip corners: elliptical radius within [tip − below·depth, tip + above·depth]; root corners
  // mirrored: [root − above·depth, root + below·depth].
  double tip_window_below = 0.4;
  double tip_window_above = 0.3;
  double max_tip_land_dot = 0.55;  // |cos| between tip-land arm and radial direction
  double min_flank_dot = 0.35;     // the flank arm points inwards: −cos ≥ this
  CornerSearch corner_search = CornerSearch::kCss;
  SubpixelMethod subpixel = SubpixelMethod::kEdgeIntersection;
  QuadraticRefineOptions quadratic;
  EdgeIntersectionOptions edge;
  // Longest arm used by the edge-intersection fit (cost ceiling; the arms are otherwise the tip
  // land less the fit's start at both ends, and 0.45 of the tooth depth for the flank).
  double max_arm_px = 30.0;
  int threads = 0;  // sectors on this many threads (0 = DefaultThreadCount())
  // A subset of the ring for a caller that needs a fixed number of well-spread corners rather
  // than all of them (the root-circle cue): at most this many sectors, every ⌈n / max⌉-th one
  // spread evenly around the turn (0 = all sectors). With `skipped_sectors_only` the sectors that
  // subset leaves out are processed instead, so two calls together cover the ring once.
  int max_sectors = 0;
  bool skipped_sectors_only = false;
  // Canny thresholds to use instead of the ones from the ring's gradient histogram (e.g. those of
  // an earlier call on the same ring, so that a subset and its complement agree).
  std::optional<CannyThresholds> canny_thresholds;
  // A known tip ellipse (distorted pixels, e.g. from a first measurement): skips the coarse
  // localisation and centres the ring on it.
  std::optional<EllipseParams> tip_ellipse_hint;
  // The frame's grey levels (gray_levels.h) when already known, e.g. from an earlier pass on the
  // same frame; otherwise taken from the coarse copy (or a row sample with a hint).
  std::optional<GrayLevels> gray_levels;
  // Half angle of the tip land (rad) measured on the frame (gear_integrity.h, FitToothPhase),
  // used instead of the spec's tooth where they disagree.
  std::optional<double> tip_half_angle_rad;

  // Throws InputError naming the field ("addendum detector options: <field> ...") for a value
  // the detector cannot use (a decimation outside 0..16, a non-positive sector or arm length, a
  // window or ratio outside its range, a negative thread count). DetectAddendumCorners calls it.
  void Validate() const;
};

// The gear's sizes in pixels at the tip circle of this frame, from the spec's proportions and
// the semi-major axis of the (coarse) tip ellipse; every geometric size of the detector derives
// from these.
struct ToothScalePx {
  double pitch = 0.0;     // arc length of one tooth pitch at the tip circle: 2π·a / z
  double tip_land = 0.0;  // arc length of the tip land between the sharp corners
  double depth = 0.0;     // tooth depth (tip minus root radius)
};
ToothScalePx ToothScaleAt(const GearSpec& gear, double tip_semi_major_px);

enum class CoarseGearStatus {
  kOk,
  kFrameTooSmall,  // the decimated frame is too small to search
  kNoContrast,     // the frame's grey-level range is too small
  kNoBlob,         // no blob of a gear's size in the frame
  kNotGearShaped,  // the largest blob's outline is too short, not elliptical or not a gear's
};
template <>
struct EnumNameTable<CoarseGearStatus> {
  static constexpr std::string_view kWhat = "coarse gear status";
  static constexpr std::array<std::pair<CoarseGearStatus, std::string_view>, 5> kNames = {{
      {CoarseGearStatus::kOk, "ok"},
      {CoarseGearStatus::kFrameTooSmall, "frame_too_small"},
      {CoarseGearStatus::kNoContrast, "no_contrast"},
      {CoarseGearStatus::kNoBlob, "no_blob"},
      {CoarseGearStatus::kNotGearShaped, "not_gear_shaped"},
  }};
};

// The rough gear found on the decimated frame (full-resolution distorted pixels).
struct CoarseGearLocation {
  CoarseGearStatus status = CoarseGearStatus::kNoBlob;
  std::string message;          // why not, when !ok()
  EllipseParams outline;        // cv::fitEllipse of the outer contour
  EllipseParams tip;            // rough tip ellipse (outline scaled)
  double root_ratio = 0.0;      // measured rough root / tip radius
  bool dark_gear = true;        // gear darker than the background
  int blob_area_px = 0;         // on the decimated image
  bool touches_border = false;  // the tip ellipse leaves the frame
  GrayLevels levels;            // the data's real range; every grey-level threshold follows it
  bool ok() const { return status == CoarseGearStatus::kOk; }
};

// A tip corner, or a root corner with GearCornerKind::kRoot (the tip land is then the root land).
struct TipCorner {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // refined, distorted pixels
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();     // CSS position
  double theta = 0.0;      // angle around the rough centre in the tip-ellipse frame (rad)
  double angle_deg = 0.0;  // CSS corner angle
  bool refined = false;    // false when the sub-pixel step failed (position = pixel then)
  // +1 when the land leaves the corner towards increasing theta (the corner is the tooth's
  // low-theta end), −1 otherwise: the two corners of one tooth have opposite sides.
  int side = 0;
  // Edge fits of the refinement (kEdgeIntersection only; 0 otherwise): the flank's fitted
  // Gaussian edge spread σ (px; the imaging's blur, measured) and the arms' mean contrast (raw
  // values of the frame).
  double edge_width_px = 0.0;
  double edge_contrast = 0.0;
  // Predicted radial σ of the corner (px) where the refinement gives one (the whole-tooth-tip
  // model, tooth_tip_fit.h); 0 otherwise.
  double predicted_sigma_px = 0.0;
};

struct AddendumTimings {
  double coarse_ms = 0, gradient_ms = 0, corners_ms = 0, total_ms = 0;
  // Thread time summed over the sectors (ms; with T threads about T× the wall time they take):
  // Sobel + ring mask + histogram, Canny, chain tracing, CSS + selection, sub-pixel refinement.
  double sobel_cpu_ms = 0, canny_cpu_ms = 0, chains_cpu_ms = 0, css_cpu_ms = 0, subpixel_cpu_ms = 0;
};

enum class AddendumDetectionStatus {
  kOk,
  kNoGear,            // no gear found (`coarse` says why), or a blob without teeth
  kSpecMismatch,      // the gear spec does not match the image (tooth depth)
  kRingOutsideFrame,  // the ring around the gear lies outside the frame
  kTooFewCorners,     // fewer than 6 corners found
};
template <>
struct EnumNameTable<AddendumDetectionStatus> {
  static constexpr std::string_view kWhat = "addendum detection status";
  static constexpr std::array<std::pair<AddendumDetectionStatus, std::string_view>, 5> kNames = {{
      {AddendumDetectionStatus::kOk, "ok"},
      {AddendumDetectionStatus::kNoGear, "no_gear"},
      {AddendumDetectionStatus::kSpecMismatch, "spec_mismatch"},
      {AddendumDetectionStatus::kRingOutsideFrame, "ring_outside_frame"},
      {AddendumDetectionStatus::kTooFewCorners, "too_few_corners"},
  }};
};

struct AddendumDetection {
  AddendumDetectionStatus status = AddendumDetectionStatus::kNoGear;
  std::string message;  // why not, when !ok()
  CoarseGearLocation coarse;
  std::vector<TipCorner> corners;
  std::vector<Eigen::Vector2d> other_css_corners;  // CSS corners that are not tip corners
  int refine_failures = 0;
  CannyThresholds canny;
  ToothScalePx scale;  // of this frame
  int sectors = 0;     // of the whole ring
  // By the CSS search: fewer with max_sectors, and with CornerSearch::kProfiles only those
  // whose teeth the profiles did not all find.
  int sectors_processed = 0;
  long long ring_pixels = 0;
  AddendumTimings timings;
  bool ok() const { return status == AddendumDetectionStatus::kOk; }
};

// Throws InputError for an empty image or one that is not CV_8UC1 / CV_16UC1. Expected failures
// (no gear, gear cut by the frame, spec that does not fit) return a status and a message.
CoarseGearLocation LocateGearCoarse(const cv::Mat& image, const GearSpec& gear,
                                    const AddendumDetectorOptions& options = {});
AddendumDetection DetectAddendumCorners(const cv::Mat& image, const GearSpec& gear,
                                        const AddendumDetectorOptions& options = {});

// Elliptical radius and angle of p in the frame of ellipse e (ρ = 1 on the ellipse).
void EllipticalCoordinates(const EllipseParams& e, const Eigen::Vector2d& p, double* rho,
                           double* theta);
Eigen::Vector2d EllipsePoint(const EllipseParams& e, double rho, double theta);
// Unit outward normal of the ellipse scaled through p (the gradient of ρ), at p.
Eigen::Vector2d RadialDirection(const EllipseParams& e, const Eigen::Vector2d& p);
// Curvature (1/px) of the ellipse scaled through p, at p.
double EllipseCurvatureAt(const EllipseParams& e, const Eigen::Vector2d& p);
// Share of a closed curve outside the frame shrunk by margin_px: point_at(t) for 360 angles t
// over a turn, each outside unless margin ≤ x ≤ width − 1 − margin and likewise for y.
template <typename PointAt>
double FractionOutsideFrame(const PointAt& point_at, const cv::Size& frame, double margin_px = 0) {
  constexpr int kPoints = 360;
  int outside = 0;
  for (int k = 0; k < kPoints; ++k) {
    const Eigen::Vector2d p = point_at(2 * 3.14159265358979323846 * k / kPoints);
    outside += !(p.x() >= margin_px && p.y() >= margin_px && p.x() <= frame.width - 1 - margin_px &&
                 p.y() <= frame.height - 1 - margin_px);
  }
  return static_cast<double>(outside) / kPoints;
}

}  // namespace circlemetry
