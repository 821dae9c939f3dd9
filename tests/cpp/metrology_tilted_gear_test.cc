// The hard case of bench_gear_accuracy at 1/4 scale: the paper's gear (boss Ø150×15 mm) tilted
// 10° with 40 % of the turn behind an occluder plate. At 10° the far end face sticks out of the
// silhouette on the side the axis leans to, so its tip corners own one arc and the near face's
// another (and the plate's smooth edge merges with the blob). Regressions guarded here:
//  * the coarse outline ellipse pulled tens of pixels off by the plate's edge (fixed by fitting
//    only the toothed part of the outline);
//  * a robust fit whose 5-point subsets always spanned both arcs, so a mixed conic of the two
//    faces won (0.8 px RMS, 5.6 mm off with a 0.08 mm σ — silently wrong).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

TEST(TiltedGear, TenDegreesWithFortyPercentHiddenAtQuarterScale) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;  // Ø188.8 mm, 116 teeth, 20 mm face width
  gear.boss_diameter_mm = 150.0;
  gear.boss_height_mm = 15.0;
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = 10.0;
  const auto poses = synth::SampleGearPoses(camera, gear, 4, 1100, ps);
  synth::GearRenderOptions ro;
  ro.imaging.blur_sigma_px = 0.5;
  ro.imaging.read_noise_dn = 2.0;
  for (int f = 0; f < 4; ++f) {
    synth::GearOccluder occ;
    occ.fraction = 0.4;
    occ.start_deg = 97.0 * f;
    ro.imaging.seed = 7 + f;
    const synth::GearFrame fr = synth::RenderGearFrame(camera, gear, poses[f], occ, ro, f);
    GearMeasurementOptions o;
    // A fixture prior off by 30 % of the tilt.
    o.prior_normal =
        Eigen::AngleAxisd(3.0 * kDeg, fr.truth.normal.unitOrthogonal()) * fr.truth.normal;
    const GearMeasurement m = MeasureGear(fr.image, camera, gear, o);
    ASSERT_TRUE(m.ok()) << "frame " << f << ": " << m.message;
    const double err = (m.center_mm - fr.truth.center_mm).norm();
    const double sigma = std::sqrt(m.covariance.center_cov_mm2.trace());
    // Measured 0.003–0.021 mm with σ 0.008–0.016 mm; the fit is one face, not a mixture.
    EXPECT_LT(err, 0.06) << "frame " << f;
    EXPECT_LT(err, 4 * sigma) << "frame " << f << " (σ " << sigma << ")";
    EXPECT_LT(m.fit_rms_px, 0.15) << "frame " << f;
    EXPECT_LT(std::acos(std::min(1.0, m.normal.dot(fr.truth.normal))) / kDeg, 0.1);
  }
}

}  // namespace
}  // namespace circlemetry

namespace circlemetry {
namespace {

// A rounded tooth tip (ρ = 0.4 mm ≈ 3.5 px here): the pose needs the virtual sharp corners (tip
// circle meets the extended flank). The edge-fit arms start at their default distance; starting
// them beyond the round leaves no tip land at this scale (a 10 px land), so the round's small
// pull on the corner is what this guards: measured 0.009–0.019 mm.
TEST(TiltedGear, RoundedTipsMeasureTheVirtualSharpCorners) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;
  gear.tip_round_mm = 0.4;
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = 10.0;
  const auto poses = synth::SampleGearPoses(camera, gear, 2, 31, ps);
  synth::GearRenderOptions ro;
  ro.imaging.read_noise_dn = 1.0;
  for (int f = 0; f < 2; ++f) {
    ro.imaging.seed = 3 + f;
    const synth::GearFrame fr = synth::RenderGearFrame(camera, gear, poses[f], {}, ro, f);
    GearMeasurementOptions o;
    o.prior_normal =
        Eigen::AngleAxisd(3.0 * kDeg, fr.truth.normal.unitOrthogonal()) * fr.truth.normal;
    const GearMeasurement m = MeasureGear(fr.image, camera, gear, o);
    ASSERT_TRUE(m.ok()) << "frame " << f << ": " << m.message;
    const double err = (m.center_mm - fr.truth.center_mm).norm();
    EXPECT_LT(err, 0.04) << "frame " << f;
    EXPECT_LT(std::acos(std::min(1.0, m.normal.dot(fr.truth.normal))) / kDeg, 0.05);
  }
}

}  // namespace
}  // namespace circlemetry
