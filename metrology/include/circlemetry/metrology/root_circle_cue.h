// Which of the two poses of the addendum circle is the true one, from the gear's root circle
// (docs/algorithms.md#concentric-circles: a second circle, concentric and coplanar, fixes the
// plane).
//
// Both candidate poses reproduce the addendum conic exactly, but they predict different images for
// every other circle of the plane about the same centre: the images of the concentric circles of
// one plane form the pencil Q_a + μ·v vᵀ spanned by the addendum conic and the (doubled) vanishing
// line v, and the candidates have different vanishing lines. For the root circle (0.96 of the
// addendum radius for the paper's gear) the two predictions differ by ~0.17 px RMS per degree of
// tilt at 1/4 scale of the paper's camera (0.16 px at 1°, 0.33 at 2°, 0.68 at 4°; 4× that at full
// scale), while the root corners are located to a few hundredths of a pixel.
//
// The cost of a candidate is the RMS Sampson distance (px) of the measured root corners to the
// image that candidate predicts for a circle of its plane about its centre, with the radius fitted
// (one parameter, Gauss–Newton from the spec's root radius). Fitting the radius costs no
// discrimination — the pencil's direction differs between the candidates, its scale does not
// (the best radius moves < 0.002 mm for the wrong candidate at 1–6°) — and absorbs what a radius
// error does: a uniform bias of the corners in or out of the concave root corner, a root diameter
// the spec gets wrong by a little.
//
// Decisive when (all three):
//  * separation: the squared-cost gap N·(c_wrong² − c_right²) exceeds min_separation_sigma times
//    its standard deviation under the corner noise σ, 2σ·√N·D with D = √(c_wrong² − c_right²),
//    i.e. √N·D / (2σ) ≥ min_separation_sigma (σ from the root corners' own ellipse fit);
//  * ratio: c_wrong ≥ min_cost_ratio · c_right, a guard against systematic errors a noise
//    argument does not see;
//  * consistency: the better candidate explains the corners about as well as a free ellipse does
//    (c_right ≤ max_cost_over_sigma · σ + max_cost_floor_px), and its fitted radius is within
//    max_radius_error_depth tooth depths of the spec's root radius (else the points are not the
//    root circle of this face, e.g. the far face's).
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "circlemetry/metrology/circle_pose.h"
#include "circlemetry/metrology/robust_ellipse.h"

namespace circlemetry {

struct RootCircleCueOptions {
  int min_points = 12;                // robust inliers needed
  double min_separation_sigma = 5.0;  // √N·D / (2σ)
  double min_cost_ratio = 1.5;
  double max_cost_over_sigma = 2.0;
  double max_cost_floor_px = 0.05;
  double max_radius_error_depth = 0.3;  // |fitted − spec root radius| / tooth depth
  RobustEllipseOptions robust;          // outlier rejection among the root corners

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct RootCircleChoice {
  CandidateChoice choice;                        // cue "root_circle", costs in px RMS
  std::array<double, 2> radius_mm = {0.0, 0.0};  // best-fitting root radius per candidate
  double sigma_px = 0.0;                         // root-corner noise about their own robust ellipse
  double separation_sigma = 0.0;                 // √N·D / (2σ)
  int num_points = 0;                            // inliers used
  std::vector<bool> inlier;                      // per input point
};

// `root_points_ideal_px`: undistorted root corners of the same end face as the addendum circle
// of `pose`. `root_radius_mm`: the spec's root radius (start of the radius fit and plausibility
// bound); `tooth_depth_mm`: addendum minus root radius. Throws InputError for a non-positive
// radius or depth or an invalid K; an unusable point set (too few, no ellipse) is an ambiguous
// choice with the reason.
RootCircleChoice ChooseByRootCircle(const CirclePoseResult& pose, const Eigen::Matrix3d& K,
                                    const std::vector<Eigen::Vector2d>& root_points_ideal_px,
                                    double root_radius_mm, double tooth_depth_mm,
                                    const RootCircleCueOptions& options = {});

// RMS Sampson distance (px) of `points_ideal_px` to the image of the circle of the candidate's
// plane about its centre whose radius fits them best (returned in *radius_mm, started from
// radius_guess_mm).
double ConcentricCircleCost(const CirclePose& candidate, const Eigen::Matrix3d& K,
                            const std::vector<Eigen::Vector2d>& points_ideal_px,
                            double radius_guess_mm, double* radius_mm);

}  // namespace circlemetry
