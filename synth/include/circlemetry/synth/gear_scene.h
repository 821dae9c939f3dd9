// Synthetic backlit gear frames with exact ground truth (synth_gear), after the paper's Fig. 3.
//
// The part is a real 3-D spur gear: involute teeth (module, tooth count, pressure angle, addendum
// and root circles, optional tip chamfer or tip round) extruded over the face width, with the upper
// end-face disc (boss) on the side facing the camera. Gear frame ("local"): origin at the centre of
// the addendum circle on the end face nearest the camera, z along the axis pointing away from the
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
// Truth corners are the tooth-tip corners of the near end face: where the tip circle meets the
// involute flank. With a tip chamfer or round the material there is cut away, and the truth
// corner is the *virtual sharp corner* — the intersection of the tip circle with the extended
// flank. It lies exactly on the addendum circle, at the same place for a sharp, chamfered or
// rounded tip of the same gear, and it is what an edge-line fit of tip land and flank beyond the
// cut converges to. The real outline leaves the tip circle at the "land end" and the flank at the
// "flank end" (the tangent points of a round, the ends of a chamfer; both equal the corner when
// sharp): TipCornerEndsLocal. A corner is visible when the viewing rays through it and through
// both edges meeting there pass through no material — neither the boss or occluder in front nor
// the gear body behind — by more than `visibility_margin_px`; only then does the silhouette show
// that tooth-tip corner.
//
// The tooth is the spec's (GearSpec::ToothHalfAngleAt: profile shift included) unless
// GearRenderOptions::flank_shape asks for a family the spec does not describe (straight flanks),
// so that a measurement can be shown not to depend on sharing the generator's tooth model. Beyond
// the solid, a frame can carry conditions the detector does not model (docs/synth.md): a backlight
// ramp, vignetting, specular glints on tooth tips, dark image-plane fixtures and frame surrounds,
// and the PSF, bit depth and container of ImagingOptions. A tip corner under a fixture (within the
// visibility margin) is not visible in the truth.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/conic.h"
#include "circlemetry/core/enum_names.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/projection.h"
#include "circlemetry/synth/raster.h"

namespace circlemetry::synth {

// The shape of the rendered flanks. kInvolute: the spec's involute (radial below the base circle).
// kStraight: on each side of a tooth, the straight line from the involute's root point (on the
// root circle) to its virtual sharp tip corner (on the addendum circle): same tip corners, same
// root points, a different tooth in between.
enum class FlankShape { kInvolute, kStraight };
}  // namespace circlemetry::synth

namespace circlemetry {
template <>
struct EnumNameTable<synth::FlankShape> {
  static constexpr std::string_view kWhat = "flank shape";
  static constexpr std::array<std::pair<synth::FlankShape, std::string_view>, 2> kNames = {{
      {synth::FlankShape::kInvolute, "involute"},
      {synth::FlankShape::kStraight, "straight"},
  }};
};
}  // namespace circlemetry

namespace circlemetry::synth {
std::string FlankShapeName(FlankShape shape);            // "involute", "straight"
FlankShape FlankShapeFromName(const std::string& name);  // std::invalid_argument otherwise

// Dimensions derived from a GearSpec (mm, rad).
struct GearGeometry {
  GearSpec spec;  // the source: ToothHalfAngle is spec.ToothHalfAngleAt
  FlankShape flank_shape = FlankShape::kInvolute;
  int teeth = 0;
  double module_mm = 0.0;
  double pressure_angle = 0.0;
  double pitch_radius = 0.0, base_radius = 0.0, addendum_radius = 0.0, root_radius = 0.0;
  double tip_chamfer = 0.0;  // radial depth of the chamfer on the flank
  double tip_round = 0.0;    // radius of the round tangent to tip circle and flank
  double face_width = 0.0;
  double boss_radius = 0.0, boss_height = 0.0;
  double tip_half_angle = 0.0;        // half the angular width of the tip land (after a cut)
  double sharp_tip_half_angle = 0.0;  // ψ(addendum radius): half angle between virtual corners
  // Radius where the involute flank ends: the addendum radius when sharp, addendum − chamfer, or
  // the radius of the round's tangent point on the flank.
  double flank_end_radius = 0.0;

  // Half angular thickness ψ(r) of the spec's involute tooth at radius r (zero backlash, profile
  // shift included; constant, i.e. a radial flank, below the base circle).
  double ToothHalfAngle(double r) const;
  // Half angular thickness of the rendered tooth at radius r ∈ [root, addendum]: ToothHalfAngle
  // for involute flanks, the straight line's angle for straight ones (equal at both ends).
  double FlankHalfAngle(double r) const;
  double PitchAngle() const;  // 2π / teeth
};
// Validates (InputError naming the field): tip land and root gap must exist, boss inside reason.
GearGeometry MakeGearGeometry(const GearSpec& spec, FlankShape flank_shape = FlankShape::kInvolute);

// Closed CCW outline of the tooth profile in the local z = 0 plane, pieces split at corners.
Profile2d GearProfile(const GearGeometry& g);
// Tip corners (the virtual sharp corners, see the top of this file) in the local plane, two per
// tooth (k·2: lower angle, k·2+1: higher), on the addendum circle.
std::vector<Eigen::Vector2d> TipCornersLocal(const GearGeometry& g);
// Where the real outline leaves the tip circle (`land`, on the addendum circle) and the flank
// (`flank`) at each tip corner, same order as TipCornersLocal; with a round, its tangent points
// and `round_center` its centre (at addendum radius − tip_round); both ends equal the corner when
// the tip is sharp.
struct TipCornerEnds {
  Eigen::Vector2d land = Eigen::Vector2d::Zero();
  Eigen::Vector2d flank = Eigen::Vector2d::Zero();
  Eigen::Vector2d round_center = Eigen::Vector2d::Zero();  // only meaningful with a round
};
std::vector<TipCornerEnds> TipCornerEndsLocal(const GearGeometry& g);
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

// An opaque dark object between the part and the camera (a clamp, a jaw, a frame around the
// light table), modelled in the image plane: the rectangle [x0, x1] × [y0, y1] in pixels (pixel
// (u, v) covers [u − ½, u + ½] × [v − ½, v + ½]; the rectangle may extend beyond the frame),
// rendered at `level` (fraction of full scale) over everything behind it.
struct DarkFixture {
  double x0 = 0.0, y0 = 0.0, x1 = 0.0, y1 = 0.0;
  double level = 0.03;
};
// Bands `band_px` high along the top and bottom edges of the frame, full width.
std::vector<DarkFixture> FixtureBands(int width, int height, double band_px, double level);
// A dark frame `border_px` wide around the whole image border.
std::vector<DarkFixture> FrameSurround(int width, int height, double border_px, double level);

// Specular glints: a small bright disc on the near end face just inside the tip land of some
// teeth (highlights off a polished tip). Only teeth with both tip corners visible get one; which
// ones follows (imaging seed, frame index, tooth), see GlintTeeth.
struct GearGlints {
  double fraction = 0.0;   // of the eligible teeth; 0 = none
  double level = 0.7;      // fraction of full scale
  double radius_px = 1.5;  // disc radius in the image
  double inset_px = 1.0;   // gap between the disc and the tip circle's image
};

struct GearRenderOptions {
  double background_level = 0.85;  // backlight, fraction of full scale
  double part_level = 0.06;
  double visibility_margin_px = 1.0;
  CurveSamplingOptions sampling;
  RasterOptions raster;
  ImagingOptions imaging;
  FlankShape flank_shape = FlankShape::kInvolute;
  // Illumination of the ideal irradiance, before the PSF. The ramp changes the backlight (not the
  // part or fixtures) by `backlight_ramp` of background_level across the frame along
  // `backlight_ramp_angle_deg` (BacklightRampField); vignetting multiplies the whole image
  // (VignettingField).
  double backlight_ramp = 0.0;
  double backlight_ramp_angle_deg = 0.0;
  double vignetting = 0.0;
  GearGlints glints;
  std::vector<DarkFixture> fixtures;  // composited in order, over the part and the glints
  // How the writer (e.g. synth_gear) stores the frames; only recorded in the truth here.
  std::string file_format = "png";  // "png" or "jpeg"
  int jpeg_quality = 95;

  // InputError naming the option for values outside their ranges (imaging included).
  void Validate() const;
};

struct GearFrameTruth {
  RigidPose camera_from_gear;
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();  // addendum-circle centre, camera frame
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();    // axis, n_z > 0
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();  // distorted image of the true centre
  std::vector<Eigen::Vector2d> tip_corners_px;          // distorted images, see TipCornersLocal
  std::vector<bool> tip_corner_visible;
  // Distorted images of TipCornerEndsLocal (land / flank ends; = tip_corners_px when sharp).
  std::vector<Eigen::Vector2d> tip_land_ends_px, tip_flank_ends_px;
  Conic addendum_conic_ideal = Conic::Zero();  // image conic in ideal (undistorted) pixels
  EllipseParams addendum_ellipse_ideal;        // its ellipse; centre ≠ image of the centre
  double tilt_deg = 0.0;
  std::vector<int> glint_teeth;  // teeth carrying a glint (filled by RenderGearFrame)
  int visible_corners() const;
};

struct GearFrame {
  cv::Mat image;
  GearFrameTruth truth;
};

GearFrameTruth ComputeGearTruth(const Camera& camera, const GearSpec& spec,
                                const RigidPose& camera_from_gear, const GearOccluder& occluder,
                                double visibility_margin_px = 1.0);
// The same with the render options' visibility margin, flank shape and dark fixtures.
GearFrameTruth ComputeGearTruth(const Camera& camera, const GearSpec& spec,
                                const RigidPose& camera_from_gear, const GearOccluder& occluder,
                                const GearRenderOptions& options);
// The silhouette polygons (the union is the part's image), in pixels.
std::vector<Polygon> GearSilhouettePolygons(const Camera& camera, const GearSpec& spec,
                                            const RigidPose& camera_from_gear,
                                            const GearOccluder& occluder,
                                            const CurveSamplingOptions& sampling = {},
                                            FlankShape flank_shape = FlankShape::kInvolute);
// Teeth that carry a glint in this frame (ascending), from the truth's corner visibility.
std::vector<int> GlintTeeth(const GearFrameTruth& truth, const GearRenderOptions& options,
                            int frame_index);
// The ideal irradiance (CV_32F, DN of the bit depth) with every option of `options`; glints need
// the frame index (and compute the truth's visibility).
cv::Mat RenderGearIdeal(const Camera& camera, const GearSpec& spec,
                        const RigidPose& camera_from_gear, const GearOccluder& occluder,
                        const GearRenderOptions& options, int frame_index = 0);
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

  // std::invalid_argument naming the first field out of range.
  void Validate() const;
};
std::vector<RigidPose> SampleGearPoses(const Camera& camera, const GearSpec& spec, int n,
                                       uint64_t seed, const GearPoseSamplingOptions& options = {});
// Pose with the given axis tilt (deg), tilt azimuth (deg), tooth phase (deg) and centre (mm).
RigidPose GearPose(double tilt_deg, double azimuth_deg, double phase_deg,
                   const Eigen::Vector3d& center_mm);

// Truth file of synth_gear (docs/design.md#synthetic-truth): {"format", "camera", "gear",
// "frames": [{file, center_mm, normal, center_px, tip_corners_px, tip_corner_visible,
// tip_land_ends_px, tip_flank_ends_px, rvec, tvec, tilt_deg, addendum_ellipse (ideal pixels),
// addendum_conic_ideal, occluder, glint_teeth}], "render": every GearRenderOptions /
// ImagingOptions field}. `extra_frame_json[i]` (may be empty strings) are JSON objects merged
// into frame i (e.g. target truth).
struct GearTruthFrame {
  std::string file;
  GearFrameTruth truth;
  GearOccluder occluder;
  std::string extra_json;
};
std::string GearTruthJson(const std::string& camera_json, const GearSpec& spec,
                          const GearRenderOptions& options,
                          const std::vector<GearTruthFrame>& frames);

}  // namespace circlemetry::synth
