// Exact projection of 3-D curves and solids into a distorted image, as dense polygons.
//
// A curve in the camera frame is pushed through the full camera model (perspective + distortion)
// and sampled adaptively: a chord is split until the projected curve at its ¼, ½ and ¾ points lies
// within `max_chord_error_px` of it, so the polygon error is bounded in the image where it matters,
// whatever the distortion does. Solids are right prisms (a planar profile extruded along its
// normal); their image is the union of the images of their front-facing faces, which for a closed
// solid is exactly the image of the solid (every ray that hits it enters through such a face).
#pragma once

#include <Eigen/Core>
#include <functional>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/synth/raster.h"

namespace circlemetry::synth {

// A rigid transform camera_from_local: p_cam = R · p_local + t (mm).
struct RigidPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return R * p + t; }
  RigidPose Inverse() const { return {R.transpose(), -(R.transpose() * t)}; }
  // From a Rodrigues vector (OpenCV's rvec) and translation.
  static RigidPose FromRvecTvec(const Eigen::Vector3d& rvec, const Eigen::Vector3d& tvec);
  Eigen::Vector3d Rvec() const;
};

struct CurveSamplingOptions {
  double max_chord_error_px = 2e-5;  // the bound is 1e-4 px
  int min_segments = 8;              // per smooth piece, before refinement
  int max_depth = 30;                // bisection limit per initial segment

  // std::invalid_argument naming the first field out of range.
  void Validate() const;
};

// A smooth curve, parameter in [0, 1]; image curves return pixels, space curves camera-frame mm.
using ImageCurve = std::function<Eigen::Vector2d(double)>;
using SpaceCurve = std::function<Eigen::Vector3d(double)>;

// Parameters 0 = s_0 < … < s_n = 1 such that every chord of every curve in `curves` is within
// the tolerance of that curve.
std::vector<double> AdaptiveParameters(const std::vector<ImageCurve>& curves,
                                       const CurveSamplingOptions& options = {});

// Distorted pixel of a camera-frame point. Throws std::invalid_argument naming `what` when the
// point is not in front of the camera.
Eigen::Vector2d ProjectPoint(const Camera& camera, const Eigen::Vector3d& p_cam,
                             const char* what = "point");

// The image of a space curve for s in [0, 1): the sample at s = 1 is left out so that closed
// curves and consecutive pieces chain without duplicates.
void AppendProjectedCurve(const Camera& camera, const SpaceCurve& curve,
                          const CurveSamplingOptions& options, Polygon* out);

// The image of a circle in 3-D (centre, unit normal, radius; camera frame) as a dense polygon.
Polygon ProjectCircle3d(const Camera& camera, const Eigen::Vector3d& center,
                        const Eigen::Vector3d& normal, double radius,
                        const CurveSamplingOptions& options = {});

// A closed planar profile in the local z = 0 plane: smooth pieces on [0, 1], each starting where
// the previous one ended (corners between pieces are kept exactly).
struct Profile2d {
  std::vector<std::function<Eigen::Vector2d(double)>> pieces;
};

// The image of the prism profile × [z_begin, z_end] (local z) with pose camera_from_local, as the
// union of polygons of its front-facing faces: end faces and lateral quads.
std::vector<Polygon> ProjectPrism(const Camera& camera, const RigidPose& camera_from_local,
                                  const Profile2d& profile, double z_begin, double z_end,
                                  const CurveSamplingOptions& options = {});

}  // namespace circlemetry::synth
