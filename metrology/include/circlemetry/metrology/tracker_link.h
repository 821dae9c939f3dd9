// The camera ↔ laser-tracker link (docs/tracker_link.md): sphere targets (SMRs) whose centres the
// tracker measures are seen by the camera; their exact 3-D centres in the camera frame
// (docs/algorithms.md#sphere-targets) and the tracker coordinates give tracker_from_camera by
// 3-D/3-D absolute orientation, unique from three spheres. A PnP link from ≥ 4 generic points seen
// as pixels is offered as well.
//
// Files: targets.json (written by synth_gear / by hand from the tracker's export)
//   {"format": "circlemetry.targets/1",
//    "targets": [{"name": "A", "radius_mm": 19.05, "tracker_mm": [x, y, z]}, ...]}
// and link.json (written by link_tracker, read by measure_gear)
//   {"format": "circlemetry.link/1", "method": "absolute_orientation",
//    "tracker_from_camera": {"R": [[...], [...], [...]], "t": [x, y, z]}, "rvec": [...],
//    "covariance": 6×6 over (rvec rad, t mm), "residuals_mm": [[...], ...], "rms_mm": r,
//    "targets": [{"name", "radius_mm", "tracker_mm", "camera_mm", "center_px", "residual_mm"}]}
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/metrology/absolute_orientation.h"
#include "circlemetry/metrology/circle_pose.h"
#include "circlemetry/metrology/sphere_target.h"

namespace circlemetry {

struct TrackerTarget {
  std::string name;
  double radius_mm = 0.0;
  Eigen::Vector3d tracker_mm = Eigen::Vector3d::Zero();
};

// Throws InputError naming `source` and the field for a malformed file (wrong format tag, missing
// key, non-positive radius, duplicate name, fewer than 3 targets).
std::vector<TrackerTarget> ParseTargetsJson(const std::string& text,
                                            const std::string& source = "targets.json");
std::vector<TrackerTarget> ReadTargetsJson(const std::string& path);
std::string TargetsJsonString(const std::vector<TrackerTarget>& targets);
void WriteTargetsJson(const std::string& path,
                      const std::vector<TrackerTarget>& targets);  // atomic

struct LinkedTarget {
  std::string name;
  double radius_mm = 0.0;
  Eigen::Vector3d tracker_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d camera_mm = Eigen::Vector3d::Zero();    // measured centre in the camera frame
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();    // image of the centre (distorted pixels)
  Eigen::Vector3d residual_mm = Eigen::Vector3d::Zero();  // tracker_from_camera·camera − tracker
  Eigen::Matrix3d camera_cov_mm2 = Eigen::Matrix3d::Zero();
};

struct TrackerLink {
  std::string method = "absolute_orientation";  // or "pnp"
  RigidTransform tracker_from_camera;
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();  // (rvec, t)
  bool covariance_ok = false;
  double rms_mm = 0.0;  // of the 3-D residuals (absolute orientation) ...
  double rms_px = 0.0;  // ... or of the reprojection (PnP)
  std::vector<LinkedTarget> targets;
};

std::string LinkJsonString(const TrackerLink& link);
void WriteLinkJson(const std::string& path, const TrackerLink& link);  // atomic
TrackerLink ParseLinkJson(const std::string& text, const std::string& source = "link.json");
TrackerLink ReadLinkJson(const std::string& path);

struct LinkTrackerOptions {
  SphereDetectorOptions detector;
  PointMatchOptions matching;
  // Weight the absolute orientation by each sphere centre's covariance (its depth is ~D/ρ times
  // less certain than its lateral position). σ of the edge points is estimated from the fit
  // residuals but not below this floor, so exact synthetic data still get a usable weighting.
  bool weight_by_covariance = true;
  double min_edge_sigma_px = 0.01;
  double tracker_sigma_mm = 0.0;  // isotropic uncertainty of the tracker coordinates (0 = exact)

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

enum class LinkTrackerStatus {
  kOk,
  kTooFewSpheres,   // fewer than 3 spheres found
  kTooManySpheres,  // more spheres found than the targets list
  kSphereFailed,    // a sphere's centre could not be found from its silhouette
  kAmbiguousMatch,  // the spheres do not match the targets one way only
};
template <>
struct EnumNameTable<LinkTrackerStatus> {
  static constexpr std::string_view kWhat = "tracker link status";
  static constexpr std::array<std::pair<LinkTrackerStatus, std::string_view>, 5> kNames = {{
      {LinkTrackerStatus::kOk, "ok"},
      {LinkTrackerStatus::kTooFewSpheres, "too_few_spheres"},
      {LinkTrackerStatus::kTooManySpheres, "too_many_spheres"},
      {LinkTrackerStatus::kSphereFailed, "sphere_failed"},
      {LinkTrackerStatus::kAmbiguousMatch, "ambiguous_match"},
  }};
};

struct LinkTrackerResult {
  LinkTrackerStatus status = LinkTrackerStatus::kTooFewSpheres;
  std::string message;  // why not, or a summary when ok()
  TrackerLink link;
  std::vector<DetectedSphere> detections;
  PointMatch match;
  bool ok() const { return status == LinkTrackerStatus::kOk; }
};

// Sphere silhouettes in undistorted pixels (one point set per sphere) → 3-D centres → matching →
// absolute orientation. `center_px` of the linked targets is left in ideal pixels unless a camera
// is given to the image-level function below. Throws InputError for bad targets.
LinkTrackerResult LinkTrackerFromSilhouettes(
    const std::vector<std::vector<Eigen::Vector2d>>& silhouettes_ideal_px, const Eigen::Matrix3d& K,
    const std::vector<TrackerTarget>& targets, const LinkTrackerOptions& options = {});

// The whole link from one image of the targets (DetectSpheres with the camera's distortion).
// Returns a failed status and a message when fewer than 3 spheres are found or the match is
// ambiguous.
LinkTrackerResult LinkTrackerFromImage(const cv::Mat& image, const Camera& camera,
                                       const std::vector<TrackerTarget>& targets,
                                       const LinkTrackerOptions& options = {});

// PnP link from ≥ 4 generic points (tracker coordinates) and their distorted pixels; refuses 3.
TrackerLink LinkTrackerByPnP(const std::vector<Eigen::Vector2d>& pixels, const Camera& camera,
                             const std::vector<TrackerTarget>& points);

// A measured circle pose (camera frame) in the tracker frame, with covariance: the pose's own
// (optional, zero = none) plus the link's, to first order.
struct TrackerCirclePose {
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  Eigen::Matrix3d center_cov_mm2 = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d normal_cov = Eigen::Matrix3d::Zero();
};
TrackerCirclePose TransformCirclePoseToTracker(
    const TrackerLink& link, const CirclePose& pose_in_camera,
    const CirclePoseCovariance& covariance_in_camera = {});

}  // namespace circlemetry
