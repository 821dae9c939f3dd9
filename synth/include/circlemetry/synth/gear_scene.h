// Synthetic backlit gear frames with exact ground truth (synth_gear), after the paper's Fig. 3.
//
// The part is a real 3-D spur gear: involute teeth (module, tooth count, pressure angle, addendum
// and root circles, optional tip chamfer) extruded over the face width, with the upper end-face
// disc (boss) on the side facing the camera. Gear frame ("local"): origin at the centre of the
// addendum circle on the end face nearest the camera, z along the axis pointing away from the
// camera (so the measured normal has n_z > 0), tooth 0 centred on +x. Teeth occupy
// 0 ≤ z ≤ face_width, the boss −boss_height ≤ z ≤ 0.
//
// The backlit image is the silhouette of the solid: the union of the exact images of all its
// front-facing faces (projection.h) — top face, front-facing flanks/tips/roots of the lateral
// surface, boss top and front-facing boss side — plus an optional opaque occluder (an annular
// sector plate in front of the part). This is exact for the solid (not a top-and-bottom-outline
// approximation): on the side where a tilt makes the far end face stick out, the swept flanks are
// in the image too.
//
// Truth corners are the tooth-tip corners of the near end face, i.e. the ends of each tip land on
// the addendum circle (with a chamfer, the corner where the chamfer meets the tip circle). A
// corner is visible when the viewing ray through it passes through no material — neither the
// boss or occluder in front of it nor the gear body behind it — by more than
// `visibility_margin_px`; only then is it a corner of the silhouette.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/calib/camera.h"
#include "circlemetry/calib/conic.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/projection.h"
#include "circlemetry/synth/raster.h"

namespace circlemetry::synth {

// Dimensions derived from a GearSpec (mm, rad).
struct GearGeometry {
  int teeth = 0;
  double module_mm = 0.0;
  double pressure_angle = 0.0;
  double pitch_radius = 0.0, base_radius = 0.0, addendum_radius = 0.0, root_radius = 0.0;
  double tip_chamfer = 0.0;
  double face_width = 0.0;
  double boss_radius = 0.0, boss_height = 0.0;
  double tip_half_angle = 0.0;  // half the angular width of the tip land (after a chamfer)

  // Half angular thickness ψ(r) of a tooth at radius r (zero backlash; radial below the base
  // circle).
  double ToothHalfAngle(double r) const;
  double PitchAngle() const;  // 2π / teeth
};
// Validates (InputError naming the field): tip land and root gap must exist, boss inside reason.
GearGeometry MakeGearGeometry(const GearSpec& spec);

// Closed CCW outline of the tooth profile in the local z = 0 plane, pieces split at corners.
Profile2d GearProfile(const GearGeometry& g);
// Tip corners in the local plane, two per tooth (k·2: lower angle, k·2+1: higher), on the
// addendum circle.
std::vector<Eigen::Vector2d> TipCornersLocal(const GearGeometry& g);
// True when p lies inside the profile by more than margin_mm.
bool InsideGearProfile(const GearGeometry& g, const Eigen::Vector2d& p, double margin_mm);

// An opaque plate shaped as an annular sector, parallel to the end face and `gap_mm` in front of
// the boss top, covering `fraction` of the full turn from start_deg (local angle).
struct GearOccluder {
  double fraction = 0.0;  // 0 = none
  double start_deg = 0.0;
  double inner_radius_factor = 0.6;  // × root radius
  double outer_margin_mm = 8.0;      // beyond the addendum circle
  double gap_mm = 5.0;
};

struct GearRenderOptions {
  double background_level = 0.85;  // backlight, fraction of full scale
  double part_level = 0.06;
  double visibility_margin_px = 1.0;
  CurveSamplingOptions sampling;
  RasterOptions raster;
  ImagingOptions imaging;
};

struct GearFrameTruth {
  RigidPose camera_from_gear;
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();  // addendum-circle centre, camera frame
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();    // axis, n_z > 0
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();  // distorted image of the true centre
  std::vector<Eigen::Vector2d> tip_corners_px;           // distorted images, see TipCornersLocal
  std::vector<bool> tip_corner_visible;
  Conic addendum_conic_ideal = Conic::Zero();  // image conic in ideal (undistorted) pixels
  EllipseParams addendum_ellipse_ideal;        // its ellipse; centre ≠ image of the centre
  double tilt_deg = 0.0;
  int visible_corners() const;
};

struct GearFrame {
  cv::Mat image;
  GearFrameTruth truth;
};

GearFrameTruth ComputeGearTruth(const Camera& camera, const GearSpec& spec,
                                const RigidPose& camera_from_gear, const GearOccluder& occluder,
                                double visibility_margin_px = 1.0);
// The silhouette polygons (the union is the part's image), in pixels.
std::vector<Polygon> GearSilhouettePolygons(const Camera& camera, const GearSpec& spec,
                                            const RigidPose& camera_from_gear,
                                            const GearOccluder& occluder,
                                            const CurveSamplingOptions& sampling = {});
cv::Mat RenderGearIdeal(const Camera& camera, const GearSpec& spec, const RigidPose& camera_from_gear,
                        const GearOccluder& occluder, const GearRenderOptions& options);
GearFrame RenderGearFrame(const Camera& camera, const GearSpec& spec,
                          const RigidPose& camera_from_gear, const GearOccluder& occluder,
                          const GearRenderOptions& options, int frame_index = 0);

// Pose sampling: the addendum centre near the optical axis at `distance_mm`, the axis tilted by
// exactly tilt_deg (+ uniform jitter) towards a random azimuth, random tooth phase; every frame
// keeps the whole part `margin_px` inside the image (else std::invalid_argument).
struct GearPoseSamplingOptions {
  double distance_mm = 800.0;
  double depth_jitter_mm = 10.0;   // added distance in [0, jitter]
  double lateral_jitter_mm = 2.0;  // uniform in ±jitter
  double tilt_deg = 0.0;
  double tilt_jitter_deg = 0.0;
  double margin_px = 10.0;
};
std::vector<RigidPose> SampleGearPoses(const Camera& camera, const GearSpec& spec, int n,
                                       uint64_t seed, const GearPoseSamplingOptions& options = {});
// Pose with the given axis tilt (deg), tilt azimuth (deg), tooth phase (deg) and centre (mm).
RigidPose GearPose(double tilt_deg, double azimuth_deg, double phase_deg,
                   const Eigen::Vector3d& center_mm);

// Truth file of synth_gear (DESIGN.md): {"format", "camera", "gear", "frames": [{file, center_mm,
// normal, center_px, tip_corners_px, tip_corner_visible, rvec, tvec, tilt_deg, addendum_ellipse
// (ideal pixels), addendum_conic_ideal, occluder}], ...}. `extra_frame_json[i]` (may be empty
// strings) are JSON objects merged into frame i (e.g. target truth).
struct GearTruthFrame {
  std::string file;
  GearFrameTruth truth;
  GearOccluder occluder;
  std::string extra_json;
};
std::string GearTruthJson(const std::string& camera_json, const GearSpec& spec,
                          const GearRenderOptions& options, const std::vector<GearTruthFrame>& frames);

}  // namespace circlemetry::synth
