// Sub-pixel localisation of a corner found at pixel precision (Kong et al. 2021 §1.2, and better).
//
// Two methods:
//  * RefineCornerQuadratic — the paper's step: fit R(x,y) = a + bx + cy + dx² + exy + fy² (eq. 4)
//    to a corner response on the 3×3 neighbourhood of its peak and take the stationary point
//    (eq. 5; closed form in docs/algorithms.md#sub-pixel-corners). The response here is
//    Shi–Tomasi's minimum eigenvalue. It is biased: the response of a blurred obtuse corner peaks
//    inside the corner, a fraction of the integration window away from the vertex, and a tip
//    chamfer moves it further.
//  * RefineCornerByEdgeIntersection — fit a blurred-step edge model directly to the pixels of each
//    of the two arms (a band along each arm, starting a few pixels away from the vertex where the
//    blur of the other arm is gone), then intersect the two fitted edges. The edge model is
//      I(p) = lo + (hi − lo) · Φ(dist(p, edge) / w),  edge: u = c0 + c1 s + c2 s²
//    in the arm's frame (s along the arm, u across), fitted by Gauss–Newton. It uses every pixel,
//    so it has no interpolation bias, and it returns the vertex of the sharp corner even when
//    the real tip is chamfered or rounded (set arm_start_px beyond the chamfer).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <opencv2/core.hpp>
#include <string>

#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class QuadraticPeakStatus {
  kOk,
  kNotAMaximum,     // the quadratic has no maximum (a saddle or a minimum)
  kOffsetTooLarge,  // its maximum lies farther than max_offset from the centre
};
template <>
struct EnumNameTable<QuadraticPeakStatus> {
  static constexpr std::string_view kWhat = "quadratic peak status";
  static constexpr std::array<std::pair<QuadraticPeakStatus, std::string_view>, 3> kNames = {{
      {QuadraticPeakStatus::kOk, "ok"},
      {QuadraticPeakStatus::kNotAMaximum, "not_a_maximum"},
      {QuadraticPeakStatus::kOffsetTooLarge, "offset_too_large"},
  }};
};

// The stationary point of the quadratic fitted to a 3×3 patch r[row][col] (offsets −1, 0, 1).
struct QuadraticPeak {
  QuadraticPeakStatus status = QuadraticPeakStatus::kNotAMaximum;
  Eigen::Vector2d offset = Eigen::Vector2d::Zero();  // (x, y) relative to the centre pixel
  bool ok() const { return status == QuadraticPeakStatus::kOk; }
};
QuadraticPeak FitQuadraticPeak3x3(const double r[3][3], double max_offset = 1.0);

struct QuadraticRefineOptions {
  int block_size = 5;     // Shi–Tomasi integration window
  int search_radius = 2;  // the response peak is searched this far from the pixel corner

  // Throws InputError naming the first field out of range.
  void Validate() const;
};
enum class QuadraticRefineStatus {
  kOk,
  kNearBorder,  // the response window does not fit inside the image
};
template <>
struct EnumNameTable<QuadraticRefineStatus> {
  static constexpr std::string_view kWhat = "quadratic refinement status";
  static constexpr std::array<std::pair<QuadraticRefineStatus, std::string_view>, 2> kNames = {{
      {QuadraticRefineStatus::kOk, "ok"},
      {QuadraticRefineStatus::kNearBorder, "near_border"},
  }};
};

struct QuadraticRefineResult {
  QuadraticRefineStatus status = QuadraticRefineStatus::kNearBorder;
  std::string message;  // why not, when !ok()
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  bool ok() const { return status == QuadraticRefineStatus::kOk; }
};
// `image`: CV_8UC1 or CV_16UC1. `corner_px` is rounded to the nearest pixel first.
QuadraticRefineResult RefineCornerQuadratic(const cv::Mat& image, const Eigen::Vector2d& corner_px,
                                            const QuadraticRefineOptions& options = {});

// One arm of a corner: the edge leaving the vertex.
struct CornerArm {
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();  // unit, from the vertex along the arm
  double length_px = 20.0;  // usable length (e.g. up to half the way to the next corner)
  // Known curvature of the arm's edge (1/px, positive when it bends towards +normal, normal =
  // direction rotated by +90°), e.g. the addendum ellipse for the tip land; NaN = fit it.
  double curvature = std::numeric_limits<double>::quiet_NaN();
  // `direction` is the edge's known tangent at the vertex (e.g. the tip circle's, from an ellipse
  // already measured): only the edge's offset is fitted, so a short arm — a tip land shortened by
  // a chamfer or round — still places it.
  bool known_direction = false;
};

struct EdgeIntersectionOptions {
  // The band of each arm starts where the other arm's blurred edge no longer reaches it: every
  // band pixel at least blur_support_px from the other arm (≈ 3σ of a 0.7 px PSF plus half a
  // pixel), and at least arm_start_px from the vertex (raise it beyond a tip chamfer). A fixed
  // start of 4 px would leave almost nothing of a 1/4-scale tip land (~11 px).
  double blur_support_px = 2.5;
  double arm_start_px = 2.5;
  double band_half_width_px = 2.5;  // pixels within this distance of the edge are fitted
  int max_iterations = 8;
  int refits = 0;  // re-select the band around the fitted edge and fit again
  // Bands and starts sized from the blur each arm measured: after the fits, each arm's band
  // half width becomes blur_sigmas × its fitted width + 0.5 px (at least band_half_width_px) and
  // its start clears blur_sigmas × the other arm's width + 0.5 px (at least blur_support_px, and
  // only while the arm keeps half its usable length); the bands are re-centred on the fitted
  // edges and both arms fitted again, when a band or a start moves by more than
  // blur_refit_margin_px, at most max_blur_refits times. The erf edge model is exact for a
  // Gaussian blur, where the band needs no plateau; a smear's edge is a ramp L·|cos| wide, and a
  // band inside the ramp holds no plateau to place the fit by, which then stays where the band
  // was started (0.5–0.9 px off for a 7 px smear). 0 = off (the default; measure_gear turns it
  // on where the frame's widest edges need it and the tip land is long enough).
  double blur_sigmas = 0.0;
  double blur_refit_margin_px = 0.5;
  int max_blur_refits = 2;
  // |hi − lo| in grey levels of the image given (the addendum detector scales its 8-bit working
  // threshold to the frame's data range, gray_levels.h).
  double min_contrast = 10.0;
  // Per arm. Five or six parameters are fitted; a 1/4-scale tip land (~11 px) leaves ~20 pixels.
  int min_pixels = 12;
  double min_arm_length_px = 3.0;  // usable arm (length_px − start) shorter than this: no fit
  double min_known_direction_arm_px = 1.5;  // the same for an arm of known direction
  double max_shift_px = 4.0;  // a vertex that moves farther from the start is rejected

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

enum class EdgeFitStatus {
  kOk,
  kNotFitted,    // not run, or its normal equations had no finite solution
  kNonFinite,    // the fitted edge is not finite
  kLowContrast,  // |hi − lo| below min_contrast
};
template <>
struct EnumNameTable<EdgeFitStatus> {
  static constexpr std::string_view kWhat = "edge fit status";
  static constexpr std::array<std::pair<EdgeFitStatus, std::string_view>, 4> kNames = {{
      {EdgeFitStatus::kOk, "ok"},
      {EdgeFitStatus::kNotFitted, "not_fitted"},
      {EdgeFitStatus::kNonFinite, "non_finite"},
      {EdgeFitStatus::kLowContrast, "low_contrast"},
  }};
};

struct EdgeFit {
  EdgeFitStatus status = EdgeFitStatus::kNotFitted;
  double c0 = 0, c1 = 0, c2 = 0;  // u(s) in the arm frame
  double lo = 0, hi = 0, width = 0;
  double rms = 0;  // grey-level residual
  int pixels = 0;
  bool ok() const { return status == EdgeFitStatus::kOk; }
};

enum class EdgeIntersectionStatus {
  kOk,
  kBadImageType,    // not CV_8UC1 or CV_16UC1
  kParallelArms,    // the arms are nearly parallel: no well-defined vertex
  kArmTooShort,     // an arm leaves too little length for an edge fit
  kEdgeFitFailed,   // an arm's edge fit failed
  kNoIntersection,  // the fitted edges do not intersect
  kMovedTooFar,     // the vertex moved more than max_shift_px from the start
};
template <>
struct EnumNameTable<EdgeIntersectionStatus> {
  static constexpr std::string_view kWhat = "edge intersection status";
  static constexpr std::array<std::pair<EdgeIntersectionStatus, std::string_view>, 7> kNames = {{
      {EdgeIntersectionStatus::kOk, "ok"},
      {EdgeIntersectionStatus::kBadImageType, "bad_image_type"},
      {EdgeIntersectionStatus::kParallelArms, "parallel_arms"},
      {EdgeIntersectionStatus::kArmTooShort, "arm_too_short"},
      {EdgeIntersectionStatus::kEdgeFitFailed, "edge_fit_failed"},
      {EdgeIntersectionStatus::kNoIntersection, "no_intersection"},
      {EdgeIntersectionStatus::kMovedTooFar, "moved_too_far"},
  }};
};

struct EdgeIntersectionResult {
  EdgeIntersectionStatus status = EdgeIntersectionStatus::kBadImageType;
  std::string message;  // why not, when !ok()
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  EdgeFit arm_a, arm_b;
  bool ok() const { return status == EdgeIntersectionStatus::kOk; }
};
// Where along each arm the fitted band starts for arms leaving the vertex in the unit directions
// dir_a and dir_b (the corner's interior angle φ between them): band pixels on the interior side
// are (s·sin φ − h·cos φ) from the other arm, so s0 = (blur_support + h·max(0, cos φ)) / sin φ,
// h = band_half_width_px, and at least arm_start_px.
double EdgeFitArmStart(const EdgeIntersectionOptions& options, const Eigen::Vector2d& dir_a,
                       const Eigen::Vector2d& dir_b);

EdgeIntersectionResult RefineCornerByEdgeIntersection(const cv::Mat& image,
                                                      const Eigen::Vector2d& corner_px,
                                                      const CornerArm& arm_a,
                                                      const CornerArm& arm_b,
                                                      const EdgeIntersectionOptions& options = {});

}  // namespace circlemetry
