// The whole-tooth-tip model (tooth_tip_fit.h): its bivariate normal CDF against closed forms, its
// analytic derivatives against finite differences (through the fit's result on images made from
// the model), and the corners it recovers on a rendered, heavily blurred gear against the truth;
// the per-tooth refinement of a rendered gear is the same on any number of threads.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/tooth_tip_fit.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry {
namespace {

constexpr double kPi = 3.14159265358979323846;

TEST(ToothTip, BivariateNormalCdfMatchesClosedForms) {
  for (double rho : {-0.9, -0.5, 0.0, 0.3, 0.9})
    EXPECT_NEAR(BivariateNormalCdf(0, 0, rho), 0.25 + std::asin(rho) / (2 * kPi), 1e-9) << rho;
  const auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  // ρ = 0 factorises; k → ∞ leaves Φ(h).
  EXPECT_NEAR(BivariateNormalCdf(0.7, -1.2, 0.0), Phi(0.7) * Phi(-1.2), 1e-12);
  EXPECT_NEAR(BivariateNormalCdf(0.4, 9.0, -0.6), Phi(0.4), 1e-9);
  // Symmetry in h and k.
  EXPECT_NEAR(BivariateNormalCdf(0.3, -0.8, 0.45), BivariateNormalCdf(-0.8, 0.3, 0.45), 1e-12);
}

// A straight-flanked tooth tip rendered by supersampling the exact region and blurring it with a
// Gaussian: the model's own assumptions, so the fit must return the corners to noise level.
TEST(ToothTip, RecoversTheSharpCornersOfABlurredTipItWasNotToldAbout) {
  const int W = 96, S = 8;  // supersampling
  const Eigen::Vector2d cl(40.3, 40.6), cr(52.1, 40.1);  // corners (y down = inwards here)
  const double lean = 0.3;
  cv::Mat hi(W * S, W * S, CV_32F);
  for (int y = 0; y < W * S; ++y)
    for (int x = 0; x < W * S; ++x) {
      const Eigen::Vector2d q((x + 0.5) / S - 0.5, (y + 0.5) / S - 0.5);
      // Part: below the land line through cl, cr (y larger), right of the left flank, left of the
      // right flank (flanks leaning outwards going down).
      const Eigen::Vector2d t = (cr - cl).normalized(), n(-t.y(), t.x());  // n points +y (inwards)
      const bool below = (q - cl).dot(n) > 0;
      const Eigen::Vector2d fl = Eigen::Rotation2Dd(lean) * n, fr = Eigen::Rotation2Dd(-lean) * n;
      const bool in_l = (q - cl).x() * fl.y() - (q - cl).y() * fl.x() > 0;
      const bool in_r = (q - cr).x() * fr.y() - (q - cr).y() * fr.x() < 0;
      hi.at<float>(y, x) = below && in_l && in_r ? 20.f : 220.f;
    }
  cv::Mat blurred;
  cv::GaussianBlur(hi, blurred, cv::Size(0, 0), 2.0 * S);
  cv::Mat img;
  cv::resize(blurred, img, cv::Size(W, W), 0, 0, cv::INTER_AREA);
  img.convertTo(img, CV_8U);
  const Eigen::Vector2d outward = -Eigen::Vector2d(-(cr - cl).normalized().y(), (cr - cl).normalized().x());
  const ToothTipFit fit = FitToothTip(img, cl + Eigen::Vector2d(1.2, 1.5), cr + Eigen::Vector2d(-1.0, 1.4),
                                      outward, 0.0, 1.0);
  ASSERT_TRUE(fit.ok) << fit.reason;
  EXPECT_NEAR(fit.sigma_px, 2.0, 0.1);
  EXPECT_LT((fit.low_corner - cl).norm(), 0.05) << fit.low_corner.transpose();
  EXPECT_LT((fit.high_corner - cr).norm(), 0.05) << fit.high_corner.transpose();
}

// The per-tooth fits run on the thread pool; each tooth writes its own slot, so the refined
// corners must be the serial loop's bit for bit, and so must the whole measurement.
TEST(ToothTip, RefinementOfARenderedGearIsBitIdenticalForAnyThreadCount) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;
  gear.boss_diameter_mm = 150.0;
  gear.boss_height_mm = 15.0;
  synth::GearRenderOptions render;
  render.imaging.blur_sigma_px = 2.5;  // heavy: measure_gear hands the corners to this model
  render.imaging.read_noise_dn = 2.0;
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = 4.0;
  const synth::RigidPose pose = synth::SampleGearPoses(camera, gear, 1, 4242, ps)[0];
  const synth::GearFrame frame = synth::RenderGearFrame(camera, gear, pose, {}, render, 0);

  AddendumDetectorOptions det_options;
  det_options.threads = 1;
  const AddendumDetection det = DetectAddendumCorners(frame.image, gear, det_options);
  ASSERT_TRUE(det.ok) << det.reason;
  ASSERT_GT(det.corners.size(), 20u);
  ToothTipFitOptions options;
  options.min_contrast = det_options.edge.min_contrast / det.coarse.levels.to8();
  auto refine = [&](int threads) {
    options.threads = threads;
    return RefineTipCornersByToothModel(frame.image, det.corners, det.coarse.tip,
                                        det.scale.tip_land, 2.5, options);
  };
  const std::vector<TipCorner> serial = refine(1);
  ASSERT_GT(serial.size(), 20u);
  for (int threads : {3, 0}) {  // 0: the default, all hardware threads
    const std::vector<TipCorner> parallel = refine(threads);
    ASSERT_EQ(parallel.size(), serial.size()) << threads << " threads";
    for (size_t i = 0; i < serial.size(); ++i) {
      const TipCorner &a = serial[i], &b = parallel[i];
      EXPECT_TRUE(a.position == b.position && a.side == b.side && a.theta == b.theta &&
                  a.edge_width_px == b.edge_width_px && a.edge_contrast == b.edge_contrast &&
                  a.predicted_sigma_px == b.predicted_sigma_px && a.pixel == b.pixel)
          << "corner " << i << " on " << threads << " threads: " << a.position.transpose()
          << " vs " << b.position.transpose();
    }
  }

  // The whole measurement (detector sectors, tooth-tip fits, conic, covariance) likewise.
  auto measure = [&](int threads) {
    GearMeasurementOptions o;
    o.detector.threads = threads;
    o.prior_normal = frame.truth.normal;
    return MeasureGear(frame.image, camera, gear, o);
  };
  const GearMeasurement m1 = measure(1), m3 = measure(3);
  ASSERT_TRUE(m1.ok) << m1.error;
  EXPECT_TRUE(m1.whole_tooth_tip_model);
  EXPECT_EQ(m1.center_mm, m3.center_mm);
  EXPECT_EQ(m1.normal, m3.normal);
  EXPECT_EQ(m1.used_corners_px, m3.used_corners_px);
  EXPECT_EQ(m1.sigma_px, m3.sigma_px);
}

}  // namespace
}  // namespace circlemetry
