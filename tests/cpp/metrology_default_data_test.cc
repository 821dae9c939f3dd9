// The README's main job on the bundled default data: the 1/4-scale paper camera
// (datasets/default/camera.json, 2304×1750, fx 6972.5) and the paper's gear
// (datasets/default/gear.yaml: 116 teeth, Ø188.8 mm, boss Ø180×12 mm) at ~800 mm, rendered as
// `synth_gear --frames 3 --seed 1 --tilt-deg 4 --noise-dn 1` renders them. A tooth pitch is ~44 px
// here and the tip land ~11 px, a quarter of the full-size benches: every size in the detector
// must follow the gear's scale in pixels, not fixed pixel constants.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/synth/gear_scene.h"

namespace circlemetry {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string DefaultData(const std::string& name) {
  return std::string(CIRCLEMETRY_SOURCE_DIR) + "/datasets/default/" + name;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}

TEST(DefaultData, AllThreeQuarterScaleFramesMeasureToMicrometres) {
  const Camera camera = ReadCameraJson(DefaultData("camera.json")).camera;
  const GearSpec gear = ReadGearYaml(DefaultData("gear.yaml"));
  ASSERT_EQ(camera.width(), 2304);
  // What synth_gear --frames 3 --seed 1 --tilt-deg 4 --noise-dn 1 renders.
  synth::GearPoseSamplingOptions po;
  po.tilt_deg = 4.0;
  const std::vector<synth::RigidPose> poses = synth::SampleGearPoses(camera, gear, 3, 1, po);
  synth::GearRenderOptions ro;
  ro.imaging.read_noise_dn = 1.0;
  ro.imaging.blur_sigma_px = 0.7;
  ro.imaging.seed = 1;
  double worst_centre = 0, worst_normal = 0;
  for (int i = 0; i < 3; ++i) {
    const synth::GearFrame f = synth::RenderGearFrame(camera, gear, poses[i], {}, ro, i);
    // The README's job has no prior: every frame must still be measured (at 4° the two normals
    // stay ambiguous, so both are reported and one of them is the truth).
    const GearMeasurement no_prior = MeasureGear(f.image, camera, gear);
    ASSERT_TRUE(no_prior.ok()) << "frame " << i << ": " << no_prior.message;
    EXPECT_GT(no_prior.corners_used, 180) << "frame " << i;  // of 232 tip corners
    EXPECT_GT(no_prior.detection.scale.pitch, 40.0);
    EXPECT_LT(no_prior.detection.scale.pitch, 48.0);
    double best = 1e9;
    for (const CirclePose& c : no_prior.pose.candidates)
      best = std::min(best, (c.center_mm - f.truth.center_mm).norm());
    EXPECT_LT(best, 0.02) << "frame " << i;

    // With the fixture's nominal axis (off by 30 % of the tilt) the choice is made.
    GearMeasurementOptions o;
    const Eigen::Vector3d side = f.truth.normal.unitOrthogonal();
    o.prior_normal = Eigen::AngleAxisd(0.3 * 4.0 * kDeg, side) * f.truth.normal;
    const GearMeasurement m = MeasureGear(f.image, camera, gear, o);
    ASSERT_TRUE(m.ok()) << "frame " << i << ": " << m.message;
    EXPECT_FALSE(m.ambiguous);
    const double centre_err = (m.center_mm - f.truth.center_mm).norm();
    const double normal_err = AngleDeg(m.normal, f.truth.normal);
    worst_centre = std::max(worst_centre, centre_err);
    worst_normal = std::max(worst_normal, normal_err);
    // Measured: ≤ 0.0022 mm and ≤ 0.0038° (reported σ ~0.009 mm, mostly depth, and ~0.018°);
    // the bounds leave ~5× of that for other platforms' rounding and renderer changes.
    EXPECT_LT(centre_err, 0.01) << "frame " << i;
    EXPECT_LT(normal_err, 0.02) << "frame " << i;
    EXPECT_LT((m.center_px - f.truth.center_px).norm(), 0.1) << "frame " << i;
    // The reported σ covers the error and is not absurdly large.
    const double sigma = std::sqrt(m.covariance.center_cov_mm2.trace());
    EXPECT_GT(3 * sigma, centre_err) << "frame " << i;
    EXPECT_LT(sigma, 0.05) << "frame " << i;
  }
  RecordProperty("worst_centre_error_mm", std::to_string(worst_centre));
  RecordProperty("worst_normal_error_deg", std::to_string(worst_normal));
}

// synth_gear writes targets_NNNN.png (bright sphere targets on black) beside the gear frames, so
// `measure_gear DIR` meets them: a smooth blob must be "no gear found", not a corner count.
TEST(DefaultData, ASphereTargetFrameIsNoGear) {
  const Camera camera = ReadCameraJson(DefaultData("camera.json")).camera;
  const GearSpec gear = ReadGearYaml(DefaultData("gear.yaml"));
  cv::Mat image(camera.height(), camera.width(), CV_8UC1, cv::Scalar(12));
  cv::circle(image, cv::Point(1060, 440), 170, cv::Scalar(230), cv::FILLED, cv::LINE_AA);
  cv::circle(image, cv::Point(1590, 900), 56, cv::Scalar(230), cv::FILLED, cv::LINE_AA);
  cv::GaussianBlur(image, image, cv::Size(0, 0), 0.7);
  const GearMeasurement m = MeasureGear(image, camera, gear);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.message.find("no gear found"), std::string::npos) << m.message;
}

}  // namespace
}  // namespace circlemetry
