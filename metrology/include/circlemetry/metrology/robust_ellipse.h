// HyperLS ellipse fitting that survives outliers (tooth-tip corners of the far end face, edges of
// an occluder or of the boss; in the coarse stage, an occluder merged with the gear's blob).
//
// Least quantile of squares over 5-point HyperLS fits whose points come from five angular groups
// around the centroid — half of the subsets over all points (so they span the visible arc), half
// over a random contiguous half of the angular order (so that when two ellipses own different
// arcs, as the near and far end faces of a tilted gear do, unmixed subsets exist and a conic
// mixing both cannot win by default) — then HyperLS refits that drop points whose Sampson
// distance, studentised by its leverage (r/√(1 − h)), exceeds k·1.4826·MAD, and points whose
// leverage says no other point checks them, until the inlier set is stable; the result is the plain
// HyperLS fit of the final inliers, so it keeps HyperLS's accuracy.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"

namespace circlemetry {

struct RobustEllipseOptions {
  int lmeds_trials = 300;  // 5-point subsets for the initial robust conic
  // The subsets are ranked by this quantile of the Sampson distances (0.5 = least median of
  // squares; lower tolerates more outliers: a tilted 3-D gear can show more corners of its far
  // face and swept flanks than of the near face).
  double rank_quantile = 0.5;
  double outlier_k = 3.5;          // × 1.4826·MAD of the Sampson distances
  double outlier_floor_px = 0.03;  // never reject points closer than this
  // Points with a leverage above this (or 2.5× the mean leverage 5/n, for few points) are dropped:
  // a corner alone across an occluder or a cut decides the conic there and nothing checks it.
  double max_leverage = 0.6;
  int max_rounds = 10;
  uint64_t seed = 1;  // subsets are drawn deterministically

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

enum class RobustEllipseStatus {
  kOk,
  kTooFewPoints,   // fewer than 6 points given
  kNoEllipse,      // no 5-point subset gave an ellipse (degenerate or not elliptical points)
  kTooFewInliers,  // fewer than 6 points survived the outlier and leverage rejection
  kFitFailed,      // the final HyperLS fit on the inliers failed
};
template <>
struct EnumNameTable<RobustEllipseStatus> {
  static constexpr std::string_view kWhat = "robust ellipse status";
  static constexpr std::array<std::pair<RobustEllipseStatus, std::string_view>, 5> kNames = {{
      {RobustEllipseStatus::kOk, "ok"},
      {RobustEllipseStatus::kTooFewPoints, "too_few_points"},
      {RobustEllipseStatus::kNoEllipse, "no_ellipse"},
      {RobustEllipseStatus::kTooFewInliers, "too_few_inliers"},
      {RobustEllipseStatus::kFitFailed, "fit_failed"},
  }};
};

struct RobustEllipseResult {
  RobustEllipseStatus status = RobustEllipseStatus::kTooFewPoints;
  std::string message;  // why not, when !ok()
  Conic conic = Conic::Zero();
  EllipseParams ellipse;
  std::vector<bool> inlier;  // per input point
  int num_inliers = 0;
  double rms_px = 0.0;  // Sampson RMS of the inliers
  double robust_sigma_px = 0.0;
  bool ok() const { return status == RobustEllipseStatus::kOk; }
};
// Leverage h_i of each point in a geometric fit of the ellipse `e` to `points`: the diagonal of
// J (JᵀJ)⁺ Jᵀ, J the distances' Jacobian in (centre, axes, orientation). Near 1 for a point that
// alone decides part of the ellipse (its residual says nothing about its error).
std::vector<double> EllipseFitLeverages(const EllipseParams& e,
                                        const std::vector<Eigen::Vector2d>& points);

// HyperLS with robust outlier rejection (see the file comment). Needs ≥ 6 points.
RobustEllipseResult FitEllipseRobust(const std::vector<Eigen::Vector2d>& points,
                                     const RobustEllipseOptions& options = {});

}  // namespace circlemetry
