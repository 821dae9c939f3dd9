// Laser-tracker sphere targets (SMRs) on the part, with exact images and truth (targets.json).
//
// A sphere's image is bounded by its tangent cone: the rays at angle β = asin(R/D) around the
// direction of the centre. Its ideal (undistorted) image conic is Q = K⁻ᵀ (X Xᵀ − (|X|² − R²) I)
// K⁻¹ for centre X (camera frame, mm); the rendered boundary is the distorted image of the cone's
// rays. Spheres are rendered bright on dark in their own image (the retro-reflectors lit by the
// camera's ring light), separate from the backlit part.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/conic.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/projection.h"

namespace circlemetry::synth {

struct SphereTarget {
  std::string name;
  double radius_mm = 19.05;
  Eigen::Vector3d center_local = Eigen::Vector3d::Zero();  // in the part (gear) frame
};

// Default mounting on the gear: the spec's targets (or, if it has none, two 1.5" and one 0.5" SMR)
// resting on the boss top (or the end face) at 55 % of its radius, at uneven angles so that the
// triangle has no symmetry.
std::vector<SphereTarget> DefaultGearTargets(const GearSpec& spec);

struct SphereTargetTruth {
  std::string name;
  double radius_mm = 0.0;
  Eigen::Vector3d center_camera = Eigen::Vector3d::Zero();
  Eigen::Vector3d center_tracker = Eigen::Vector3d::Zero();           // exact
  Eigen::Vector3d center_tracker_measured = Eigen::Vector3d::Zero();  // with tracker noise
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();  // distorted image of the centre
  Conic conic_ideal = Conic::Zero();                    // ideal pixels, ‖Q‖_F = 1
  EllipseParams ellipse_ideal;
};

// The sphere's ideal image conic (see above). Throws std::invalid_argument if the camera centre is
// inside or on the sphere.
Conic SphereImageConic(const Eigen::Matrix3d& K, const Eigen::Vector3d& center, double radius);
// The distorted image boundary of the sphere as a dense polygon.
Polygon ProjectSphere(const Camera& camera, const Eigen::Vector3d& center, double radius,
                      const CurveSamplingOptions& sampling = {});

struct TargetRenderOptions {
  double background_level = 0.05;
  double target_level = 0.90;
  double tracker_noise_mm = 0.0;  // σ per coordinate of the "measured" tracker positions
  CurveSamplingOptions sampling;
  RasterOptions raster;
  ImagingOptions imaging;

  // std::invalid_argument naming the first field out of range (levels, sampling, raster, imaging).
  void Validate() const;
};

struct TargetFrame {
  cv::Mat image;
  std::vector<SphereTargetTruth> truth;
};

TargetFrame RenderTargets(const Camera& camera, const std::vector<SphereTarget>& targets,
                          const RigidPose& camera_from_part, const RigidPose& tracker_from_camera,
                          const TargetRenderOptions& options, int frame_index = 0);

// A fixed, known camera→tracker transform for synthetic data (a tracker ~2.7 m away, rotated).
RigidPose DefaultTrackerFromCamera();

// targets.json: {"format": "circlemetry.targets/1", "frame": "tracker",
//  "targets": [{"name", "radius_mm", "tracker_mm": [x,y,z]}],             ← what a tracker reports
//  "truth": {"tracker_from_camera": {"R", "t", "rvec"}, "targets": [{"name", "camera_mm",
//            "tracker_mm_exact", "center_px", "ellipse_ideal", "conic_ideal"}]}}
std::string TargetsJson(const std::vector<SphereTargetTruth>& truth,
                        const RigidPose& tracker_from_camera, const std::string& image_file);

}  // namespace circlemetry::synth
