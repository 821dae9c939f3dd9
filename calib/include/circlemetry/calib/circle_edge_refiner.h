// Sub-pixel contour of one circle's image and its HyperLS ellipse.
//
// Starting from a rough ellipse (a blob's moment ellipse), the refiner samples the image along the
// ellipse normals, locates the edge on every profile by the area (integral) rule — the step that
// has the same integral as the normalised profile between its two plateaus — and fits the edge
// points with HyperLS (ellipse_fit.h), dropping outliers by Sampson distance. It repeats this with
// windows re-centred on the current ellipse. Why this is unbiased: docs/detection.md.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"
#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/enum_names.h"
#include "circlemetry/core/gray_levels.h"

namespace circlemetry {

struct CircleEdgeOptions {
  int passes = 3;            // sampling + fit rounds; later rounds re-centre the windows
  double rays_per_px = 1.0;  // normals per pixel of perimeter
  int min_rays = 48;
  int max_rays = 400;
  double step_px = 0.25;  // sample spacing along a normal
  // Window half-width along the normal for the first pass, in px. 0: from the ellipse size.
  double initial_half_window_px = 0.0;
  // The first of several passes only has to bring the edge into the later, narrow windows: it uses
  // this share of the rays and, where its window is wide (≥ 64 samples across, i.e. large coarse
  // reductions), up to this sample spacing. On full-size views that window is most of the cost.
  // (Circles below ≈ 240 px across get min_rays' 48 either way; on the 230-px circles of
  // bench_calib_speed, 1/8 instead of 1/16 moved no centre by more than 2e-6 px.)
  double initial_ray_fraction = 0.0625;
  double initial_step_px = 1.0;
  // Passes between the first and the last only re-centre the windows (their centring error enters
  // the final edge points at a few % of itself), so they use this share of the rays (below
  // ≈ 240 px across min_rays' 48; on the 230-px circles of bench_calib_speed 1/4 instead of 1/16,
  // 180 instead of 48 rays, moved the centres by 9e-6 px RMS, 3e-5 px at most).
  double recentre_ray_fraction = 0.0625;
  double min_half_window_px = 2.5;
  // Circles whose semi-minor axis is below this (px) place every edge with the circle's median
  // inner and outer plateau levels instead of each profile's own: their windows' ends, a few
  // samples each, crowd into a small core and ring where JPEG blocks and noise shift them
  // together, while the light cannot vary much across so small a circle (docs/detection.md
  // "Small circles"). 0: every profile its own levels.
  double shared_levels_below_px = 8.0;
  // Circles whose semi-minor axis is below this (px) take as their centre the first moment of the
  // image's contrast against the background over the fitted ellipse grown by moment_margin_px
  // (docs/detection.md "Small circles"): the moment holds for any blur kernel and averages every
  // pixel of the circle once, where the profiles of so small a circle share the same few pixels
  // and reach neither plateau under motion blur. The background is a plane fitted to a ring of
  // moment_ring_px beyond the window, by which a dark circle's contrast is divided (light that
  // varies linearly across the circle then moves nothing); the same moment of the fitted
  // ellipse's own model image is subtracted, so that window and pixel grid move nothing either.
  // Only for circles measured without neighbours whose free room (outer_clearance_px) holds
  // window and ring. 0: the ellipse's centre always.
  double moment_center_below_px = 8.0;
  double moment_margin_px = 1.0;  // the moment's window: the fitted ellipse grown by this (px)
  double moment_ring_px = 1.5;    // width of the background ring beyond that window (px)
  // Later passes use max(min_half_window_px, window_per_edge_width · measured edge spread).
  double window_per_edge_width = 4.0;
  // Room outside the circle that is known to be free (e.g. half the gap to the nearest
  // neighbour); limits the outer end of the windows. ≤ 0: unlimited. Not used when the
  // neighbours themselves are given (the overload below).
  double outer_clearance_px = 0.0;
  // Edge contrast required, in grey levels of the 8-bit working scale: raw values are scaled by
  // the frame's real range (gray_levels.h), so 12-bit data in a 16-bit container ask for 8/255
  // of 4095, not of 65535.
  double min_contrast = 8.0;
  // That range when the caller knows it (DetectCircleGrid measures it once per image); else it
  // is measured from the image on each call.
  std::optional<GrayLevels> gray_levels;
  double outlier_factor = 3.0;     // drop points with Sampson distance > factor · RMS …
  double outlier_floor_px = 0.02;  // … but never below this
  double max_fit_rms_px = 0.6;     // after outlier removal; larger means "not an ellipse"
  double max_fit_rms_rel = 0.02;   //   … or above this fraction of the semi-minor axis
  double min_inlier_fraction = 0.6;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

enum class CircleEdgeStatus {
  kOk,
  kDiverged,              // the contour left the candidate or lost its shape
  kTooFewProfiles,        // too few edge profiles inside the image
  kLowContrast,           // the edge is below the contrast floor
  kInconsistentProfiles,  // the profiles disagree (contrast varies, too many outliers)
  kFitFailed,             // the ellipse fit on the edge points failed
  kNotElliptic,           // the contour is not an ellipse within the RMS limit
};
template <>
struct EnumNameTable<CircleEdgeStatus> {
  static constexpr std::string_view kWhat = "circle edge status";
  static constexpr std::array<std::pair<CircleEdgeStatus, std::string_view>, 7> kNames = {{
      {CircleEdgeStatus::kOk, "ok"},
      {CircleEdgeStatus::kDiverged, "diverged"},
      {CircleEdgeStatus::kTooFewProfiles, "too_few_profiles"},
      {CircleEdgeStatus::kLowContrast, "low_contrast"},
      {CircleEdgeStatus::kInconsistentProfiles, "inconsistent_profiles"},
      {CircleEdgeStatus::kFitFailed, "fit_failed"},
      {CircleEdgeStatus::kNotElliptic, "not_elliptic"},
  }};
};

struct CircleEdgeResult {
  CircleEdgeStatus status = CircleEdgeStatus::kDiverged;
  std::string message;                       // why not, when !ok()
  EllipseFitResult fit;                      // final HyperLS fit on the inlier points
  std::vector<Eigen::Vector2d> edge_points;  // inliers, full-resolution px
  int num_rays = 0;
  // The circle's centre: the fitted ellipse's, or for small circles the moment of the image
  // (CircleEdgeOptions::moment_center_below_px; then moment_center is true).
  Eigen::Vector2d center_px{0, 0};
  bool moment_center = false;
  double contrast = 0.0;        // |object − background| level, image DN
  double edge_spread_px = 0.0;  // median RMS width of the edge profiles (≈ blur σ)
  bool ok() const { return status == CircleEdgeStatus::kOk; }
};

// `image` is CV_8UC1 or CV_16UC1 at full resolution; `initial` must be within a few pixels of the
// edge (the first window covers max(initial_half_window_px, ~20% of the semi-minor axis)).
CircleEdgeResult RefineCircleEdge(const cv::Mat& image, const EllipseParams& initial,
                                  const CircleEdgeOptions& options = {});

// The same for a circle whose neighbours come closer than a blurred edge is wide (gaps of a few
// px): each profile that would reach into one of `neighbours` (their current ellipses) ends at the
// midpoint between this circle's predicted edge and the neighbour's boundary along it, and is
// normalised with this circle's background level (from the profiles that run free) instead of a
// plateau it cannot see. Where two edges of equal contrast face each other, the neighbour's blur
// below the midpoint balances this edge's blur beyond it, so the area rule stays exact
// (docs/detection.md "Tight gaps"). Profiles that do not reach a neighbour are measured exactly as
// without neighbours; an empty list is the overload above.
CircleEdgeResult RefineCircleEdge(const cv::Mat& image, const EllipseParams& initial,
                                  const CircleEdgeOptions& options,
                                  const std::vector<EllipseParams>& neighbours);

}  // namespace circlemetry
