// The whole-tooth-tip model (tooth_tip_fit.h): its bivariate normal CDF against closed forms, its
// analytic derivatives against finite differences (through the fit's result on images made from
// the model), and the corners it recovers on a rendered, heavily blurred gear against the truth;
// the per-tooth refinement of a rendered gear is the same on any number of threads.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "circlemetry/core/ellipse_fit.h"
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

// A straight-flanked tooth tip (corners cl, cr, flanks leaning 0.3 rad), rendered by
// supersampling the exact region S× and convolving it with `psf` (a kernel on the supersampled
// grid, normalised here), then averaged down to pixels.
struct TipScene {
  static constexpr int W = 96, S = 8;
  Eigen::Vector2d cl{40.3, 40.6}, cr{52.1, 40.1};  // y down = inwards here
  double lean = 0.3;
  cv::Mat Render(const cv::Mat& psf) const {
    cv::Mat hi(W * S, W * S, CV_32F);
    const Eigen::Vector2d t = (cr - cl).normalized(), n(-t.y(), t.x());  // n points +y (inwards)
    const Eigen::Vector2d fl = Eigen::Rotation2Dd(lean) * n, fr = Eigen::Rotation2Dd(-lean) * n;
    for (int y = 0; y < W * S; ++y)
      for (int x = 0; x < W * S; ++x) {
        const Eigen::Vector2d q((x + 0.5) / S - 0.5, (y + 0.5) / S - 0.5);
        const bool below = (q - cl).dot(n) > 0;
        const bool in_l = (q - cl).x() * fl.y() - (q - cl).y() * fl.x() > 0;
        const bool in_r = (q - cr).x() * fr.y() - (q - cr).y() * fr.x() < 0;
        hi.at<float>(y, x) = below && in_l && in_r ? 20.f : 220.f;
      }
    cv::Mat k = psf / cv::sum(psf)[0], blurred, img;
    cv::filter2D(hi, blurred, CV_32F, k, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
    cv::resize(blurred, img, cv::Size(W, W), 0, 0, cv::INTER_AREA);
    img.convertTo(img, CV_8U);
    return img;
  }
  ToothTipFit Fit(const cv::Mat& img, const Eigen::Vector2d& excess_qr = Eigen::Vector2d::Zero(),
                  double sigma0 = 1.0) const {
    const Eigen::Vector2d t = (cr - cl).normalized();
    const Eigen::Vector2d outward = -Eigen::Vector2d(-t.y(), t.x());
    return FitToothTip(img, cl + Eigen::Vector2d(1.2, 1.5), cr + Eigen::Vector2d(-1.0, 1.4),
                       outward, 0.0, sigma0, {}, excess_qr);
  }
  double CornerError(const ToothTipFit& fit) const {
    return std::max((fit.low_corner - cl).norm(), (fit.high_corner - cr).norm());
  }
};

// A Gaussian of covariance Σ (px², image axes) sampled on the S× grid.
cv::Mat GaussianKernel(const Eigen::Matrix2d& cov, int S) {
  const Eigen::Matrix2d inv = (cov * S * S).inverse();
  const int r =
      static_cast<int>(std::ceil(4.5 * std::sqrt(cov.eigenvalues().real().maxCoeff()) * S));
  cv::Mat k(2 * r + 1, 2 * r + 1, CV_32F);
  for (int y = -r; y <= r; ++y)
    for (int x = -r; x <= r; ++x) {
      const Eigen::Vector2d d(x, y);
      k.at<float>(y + r, x + r) = static_cast<float>(std::exp(-0.5 * d.dot(inv * d)));
    }
  return k;
}

// Σ = λ₁ddᵀ + λ₂d⊥d⊥ᵀ as its isotropic σ² and the traceless excess (q, r) of ToothTipBlur.
Eigen::Matrix2d Covariance(double major, double minor, double angle_rad) {
  const Eigen::Vector2d d(std::cos(angle_rad), std::sin(angle_rad)), e(-d.y(), d.x());
  return major * major * d * d.transpose() + minor * minor * e * e.transpose();
}
Eigen::Vector2d Excess(const Eigen::Matrix2d& cov) {
  return Eigen::Vector2d(0.5 * (cov(0, 0) - cov(1, 1)), cov(0, 1));
}

// The model's own assumptions: the fit must return the corners to noise level.
TEST(ToothTip, RecoversTheSharpCornersOfABlurredTipItWasNotToldAbout) {
  const TipScene sc;
  const cv::Mat img = sc.Render(GaussianKernel(Eigen::Matrix2d::Identity() * 4.0, TipScene::S));
  const ToothTipFit fit = sc.Fit(img);
  ASSERT_TRUE(fit.ok()) << fit.message;
  EXPECT_NEAR(fit.sigma_px, 2.0, 0.1);
  EXPECT_LT((fit.low_corner - sc.cl).norm(), 0.05) << fit.low_corner.transpose();
  EXPECT_LT((fit.high_corner - sc.cr).norm(), 0.05) << fit.high_corner.transpose();
}

// Φ₂ near |ρ| = 1, where a strongly anisotropic PSF puts the wedges: against the one-dimensional
// integral Φ₂ = ∫_{−∞}^h φ(x)Φ((k − ρx)/√(1−ρ²)) dx by Simpson's rule on a fine grid.
TEST(ToothTip, BivariateNormalCdfHoldsNearPerfectCorrelation) {
  const auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
  auto reference = [&](double h, double k, double rho) {
    const double q = std::sqrt(1 - rho * rho), lo = -12, hi = std::min(h, 12.0);
    const int n = 60000;
    const double dx = (hi - lo) / n;
    double sum = 0;
    for (int i = 0; i <= n; ++i) {
      const double x = lo + i * dx;
      const double f = std::exp(-0.5 * x * x) / std::sqrt(2 * kPi) * Phi((k - rho * x) / q);
      sum += f * (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2));
    }
    return sum * dx / 3;
  };
  double worst = 0;
  for (double rho : {0.951, 0.99, 0.999, -0.97, -0.995})
    for (double h : {-2.0, -0.3, 0.0, 0.8, 2.5})
      for (double dk : {-1.5, -0.05, 0.0, 0.01, 0.3})
        worst = std::max(worst,
                         std::abs(BivariateNormalCdf(h, h + dk, rho) - reference(h, h + dk, rho)));
  EXPECT_LT(worst, 1e-7);
  // Far pixels under a thin PSF: finite, and the limits.
  EXPECT_NEAR(BivariateNormalCdf(60, -60, 0.999), 0.0, 1e-12);
  EXPECT_NEAR(BivariateNormalCdf(60, 60, -0.999), 1.0, 1e-12);
}

// An anisotropic Gaussian PSF (σ 2.6 px along 30°, 0.6 px across: a smear plus a sharp lens).
// Told the PSF's shape, the model returns the sharp corners; the isotropic model, which has to
// blend the three edges' different widths into one σ, puts them tenths of a pixel off.
TEST(ToothTip, AnisotropicPsfGivesTheSharpCornersWhereTheIsotropicModelIsOff) {
  const TipScene sc;
  const Eigen::Matrix2d cov = Covariance(2.6, 0.6, 30 * kPi / 180);
  const cv::Mat img = sc.Render(GaussianKernel(cov, TipScene::S));
  const ToothTipFit aniso = sc.Fit(img, Excess(cov), 1.5);
  ASSERT_TRUE(aniso.ok()) << aniso.message;
  EXPECT_NEAR(aniso.sigma_px, std::sqrt(0.5 * cov.trace()), 0.05);
  EXPECT_LT(sc.CornerError(aniso), 0.03);
  const ToothTipFit iso = sc.Fit(img, Eigen::Vector2d::Zero(), 1.5);
  ASSERT_TRUE(iso.ok()) << iso.message;
  EXPECT_GT(sc.CornerError(iso), 0.15);
  std::printf(
      "anisotropic Gaussian PSF: corners off by %.3f px (anisotropic model), %.3f px "
      "(isotropic)\n",
      sc.CornerError(aniso), sc.CornerError(iso));
}

// A linear smear of L px along `angle_rad`: the segment, sampled densely on the S× grid.
cv::Mat BoxKernel(double L, double angle_rad, int S) {
  const int r = static_cast<int>(std::ceil(0.5 * L * S)) + 1;
  cv::Mat box = cv::Mat::zeros(2 * r + 1, 2 * r + 1, CV_32F);
  for (int i = 0; i <= 400; ++i) {
    const double u = (i / 400.0 - 0.5) * L * S;
    const int x = static_cast<int>(std::lround(r + u * std::cos(angle_rad)));
    const int y = static_cast<int>(std::lround(r + u * std::sin(angle_rad)));
    box.at<float>(y, x) += 1.f;
  }
  return box;
}

// A 10 px linear smear is a line segment, not a Gaussian. With a Gaussian of the segment's
// variance (L²/12 along it) the corners carry the shapes' difference — measured here, for three
// directions of the smear against the tooth. (The frame-wide fit replaces that Gaussian by the
// segment where it fits better: next test.)
TEST(ToothTip, BoxSmearAgainstItsMatchedGaussianBiasesCornersLittle) {
  const TipScene sc;
  for (double angle_deg : {0.0, 20.0, 70.0}) {
    const double a = angle_deg * kPi / 180, L = 10.0;
    const cv::Mat img = sc.Render(BoxKernel(L, a, TipScene::S));
    const Eigen::Matrix2d cov = Covariance(L / std::sqrt(12.0), 0.0, a);
    const ToothTipFit iso = sc.Fit(img, Eigen::Vector2d::Zero(), 1.5);
    const ToothTipFit fit = sc.Fit(img, Excess(cov), 1.5);
    ASSERT_TRUE(fit.ok()) << fit.message;
    ASSERT_TRUE(iso.ok()) << iso.message;
    std::printf(
        "box smear %.0f px at %.0f deg: corners off by %.3f px with the matched Gaussian "
        "(σ %.2f px), %.3f px with the isotropic model\n",
        L, angle_deg, sc.CornerError(fit), fit.sigma_px, sc.CornerError(iso));
    EXPECT_LT(sc.CornerError(fit), 0.15) << angle_deg;
  }
}

// A 10 px box smear through a lens of σ 0.3 px (the PSF the model assumes: segment ⊗ Gaussian),
// its length and direction fitted with the tooth from where the frame's W reads them (15 % long)
// and 3° off: the corners within 0.01 px, where the matched Gaussian leaves 0.04–0.06 px, and the
// smear and the lens recovered. (Without the lens, a smear along the land leaves that edge
// blurred by the pixel's box footprint alone, which the model's 1/12 px² Gaussian stands for:
// 0.037 px at 0°, 0.002–0.007 px in the other directions here.)
TEST(ToothTip, BoxSmearFittedAsASegmentGivesTheSharpCornersAndTheSmear) {
  const TipScene sc;
  const Eigen::Vector2d t = (sc.cr - sc.cl).normalized();
  const Eigen::Vector2d outward = -Eigen::Vector2d(-t.y(), t.x());
  const double L = 10.0, lens = 0.3;
  const cv::Mat g = GaussianKernel(Eigen::Matrix2d::Identity() * lens * lens, TipScene::S);
  for (double angle_deg : {0.0, 20.0, 45.0, 70.0, 110.0, 135.0}) {
    const cv::Mat box = BoxKernel(L, angle_deg * kPi / 180, TipScene::S);
    cv::Mat padded, psf;
    const int r = g.rows / 2;
    cv::copyMakeBorder(box, padded, r, r, r, r, cv::BORDER_CONSTANT, 0);
    cv::filter2D(padded, psf, CV_32F, g / cv::sum(g)[0], cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    const cv::Mat img = sc.Render(psf);
    const ToothTipSmear start{1.15 * L, angle_deg + 3.0};
    ToothTipSmear fitted;
    const ToothTipFit fit = FitToothTipUnderSmear(img, sc.cl + Eigen::Vector2d(1.2, 1.5),
                                                  sc.cr + Eigen::Vector2d(-1.0, 1.4), outward, 0.0,
                                                  1.5, start, {}, &fitted);
    ASSERT_TRUE(fit.ok()) << fit.message;
    const double turn = std::remainder(fitted.direction_deg - angle_deg, 180.0);
    std::printf(
        "box smear %.0f px at %.0f deg ⊗ σ %.1f px, fitted as a segment: corners off by %.4f px, "
        "length %.3f px, direction %+.2f deg, σ %.3f px\n",
        L, angle_deg, lens, sc.CornerError(fit), fitted.length_px, turn, fit.sigma_px);
    EXPECT_LT(sc.CornerError(fit), 0.012) << angle_deg;
    EXPECT_NEAR(fitted.length_px, L, 0.05 * L) << angle_deg;
    EXPECT_LT(std::abs(turn), 2.0) << angle_deg;
    EXPECT_NEAR(fit.sigma_px, lens, 0.05) << angle_deg;
  }
}

// A linear smear across an edge is a ramp L·|cos| wide. The edge fits' default band (±2.5 px)
// then holds no plateau, and the erf fit stays where the band was started: on a coarse-pitch
// gear at 1/4 scale (30 teeth, a 38 px tip land, as long as the full-scale frames'), smeared
// 7 px at 20° to the rows, the corners were 0.15–0.55 px RMS off the true conic and the centre
// about 0.1 mm off. With each arm's band and start sized from the width it measures, the corners
// are within a few hundredths of a pixel of it and the centre within 0.01 mm.
TEST(ToothTip, SmearedLongLandsAreFittedWithBandsSizedFromTheBlur) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;
  gear.teeth = 30;
  gear.boss_diameter_mm = 150.0;
  gear.boss_height_mm = 15.0;
  synth::GearRenderOptions render;
  render.imaging.psf = synth::PsfKind::kMotion;
  render.imaging.motion_length_px = 7.0;
  render.imaging.motion_angle_deg = 20.0;
  render.imaging.read_noise_dn = 2.0;
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = 4.0;
  ps.margin_px = -1e9;
  const synth::RigidPose pose = synth::SampleGearPoses(camera, gear, 1, 7040, ps)[0];
  const synth::GearFrame frame = synth::RenderGearFrame(camera, gear, pose, {}, render, 0);
  auto measure = [&](double band_blur_sigmas, double* rms, double* err) {
    GearMeasurementOptions options;
    options.prior_normal = frame.truth.normal;
    options.edge_band_blur_sigmas = band_blur_sigmas;
    const GearMeasurement m = MeasureGear(frame.image, camera, gear, options);
    ASSERT_TRUE(m.ok()) << m.message;
    EXPECT_FALSE(m.whole_tooth_tip_model);  // the land is long enough for the edge fits
    ASSERT_GE(m.used_corners_px.size(), 24u);
    double sum = 0;
    for (const Eigen::Vector2d& p : m.used_corners_px) {
      const double d = SampsonDistance(frame.truth.addendum_conic_ideal, camera.UndistortPixel(p));
      sum += d * d;
    }
    *rms = std::sqrt(sum / m.used_corners_px.size());
    *err = (m.center_mm - frame.truth.center_mm).norm();
  };
  double rms = 0, err = 0, rms_fixed = 0, err_fixed = 0;
  measure(GearMeasurementOptions().edge_band_blur_sigmas, &rms, &err);
  measure(0.0, &rms_fixed, &err_fixed);  // the ±2.5 px band on every edge
  std::printf(
      "7 px smear on 38 px lands: corners %.3f px RMS off the true conic, centre %.4f mm "
      "(fixed band: %.3f px, %.4f mm)\n",
      rms, err, rms_fixed, err_fixed);
  EXPECT_LT(rms, 0.03);
  EXPECT_LT(err, 0.01);
  EXPECT_GT(rms_fixed, 0.1);  // what the sized bands are for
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
  ASSERT_TRUE(det.ok()) << det.message;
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
          << "corner " << i << " on " << threads << " threads: " << a.position.transpose() << " vs "
          << b.position.transpose();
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
  ASSERT_TRUE(m1.ok()) << m1.message;
  EXPECT_TRUE(m1.whole_tooth_tip_model);
  EXPECT_EQ(m1.center_mm, m3.center_mm);
  EXPECT_EQ(m1.normal, m3.normal);
  EXPECT_EQ(m1.used_corners_px, m3.used_corners_px);
  EXPECT_EQ(m1.sigma_px, m3.sigma_px);
}

// Under heavy blur CSS misses whole teeth. Given the tooth count, the teeth between found ones a
// few pitches apart are fitted too: from the corners of every third tooth alone, the model
// returns the teeth it returns from all of them, at the same places.
TEST(ToothTip, TeethNoCornerPointsToAreFittedBetweenFoundOnes) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;
  synth::GearRenderOptions render;
  render.imaging.blur_sigma_px = 2.5;
  render.imaging.read_noise_dn = 2.0;
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = 4.0;
  const synth::RigidPose pose = synth::SampleGearPoses(camera, gear, 1, 4242, ps)[0];
  const synth::GearFrame frame = synth::RenderGearFrame(camera, gear, pose, {}, render, 0);
  const AddendumDetection det = DetectAddendumCorners(frame.image, gear);
  ASSERT_TRUE(det.ok()) << det.message;
  ToothTipFitOptions options;
  options.min_contrast = AddendumDetectorOptions().edge.min_contrast / det.coarse.levels.to8();
  options.fit_anisotropy = false;  // the teeth alone, not the frame's PSF from a different set
  auto refine = [&](const std::vector<TipCorner>& corners, int teeth) {
    options.teeth = teeth;
    return RefineTipCornersByToothModel(frame.image, corners, det.coarse.tip, det.scale.tip_land,
                                        2.5, options);
  };
  const std::vector<TipCorner> all = refine(det.corners, 0);  // a low and a high corner per tooth
  ASSERT_GT(all.size(), 100u);
  std::vector<TipCorner> every_third;
  for (size_t k = 0; k + 1 < all.size(); k += 6) {
    every_third.push_back(all[k]);
    every_third.push_back(all[k + 1]);
  }
  EXPECT_EQ(refine(every_third, 0).size(), every_third.size());
  // No occluder on this frame: with long gaps allowed, the subset and the whole set of corners
  // lead to the same teeth, which are more than CSS pointed to.
  options.max_gap_fill_pitches = 12;
  const std::vector<TipCorner> all_filled = refine(det.corners, gear.teeth);
  const std::vector<TipCorner> filled = refine(every_third, gear.teeth);
  EXPECT_GT(all_filled.size(), 1.2 * all.size());
  EXPECT_GT(filled.size(), 0.85 * all_filled.size());
  int matched = 0;
  for (const TipCorner& c : filled) {
    double nearest = 1e9;
    for (const TipCorner& a : all_filled)
      if (a.side == c.side) nearest = std::min(nearest, (a.position - c.position).norm());
    matched += nearest < 0.05;
  }
  EXPECT_GT(matched, 0.95 * filled.size());
  // The inferred teeth are the gear's: on the true addendum conic like the others.
  std::vector<double> d;
  for (const TipCorner& c : filled)
    d.push_back(std::abs(
        SampsonDistance(frame.truth.addendum_conic_ideal, camera.UndistortPixel(c.position))));
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  EXPECT_LT(d[d.size() / 2], 0.05);
  // A gap longer than max_gap_fill_pitches (an occluder, the far face) stays empty.
  options.max_gap_fill_pitches = 2;
  EXPECT_EQ(refine(every_third, gear.teeth).size(), every_third.size());
}

}  // namespace
}  // namespace circlemetry
