// measure_gear's integrity checks (gear_integrity.h) and the envelope axes they guard: each check
// on exact synthetic inputs first, then on 1/4-scale frames whose truth is known, so that a frame
// is either measured within its σ or refused by the check that names the reason.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/metrology/gear_integrity.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Two corners per tooth at θ_k ∓ ψ, sides +1 / −1 (the land towards increasing angle).
void ToothCorners(int teeth, double psi, double phase, double visible_from, double visible_to,
                  std::vector<double>* phi, std::vector<int>* side) {
  for (int k = 0; k < teeth; ++k) {
    const double centre = phase + 2 * kPi * k / teeth;
    for (int s : {+1, -1}) {
      const double f = std::remainder(centre - s * psi, 2 * kPi);
      if (f < visible_from || f > visible_to) continue;
      phi->push_back(f);
      side->push_back(s);
    }
  }
}

TEST(GearIntegrity, ToothPhaseRecoversTheTipLandAndSeparatesNeighbouringCounts) {
  std::vector<double> phi;
  std::vector<int> side;
  const double psi = 0.39 * kDeg;
  ToothCorners(116, psi, 0.3, -kPi, kPi, &phi, &side);
  const ToothPhaseFit fit = FitToothPhase(phi, side, 116, +1);
  EXPECT_NEAR(fit.coherence, 1.0, 1e-9);
  EXPECT_NEAR(fit.half_angle_rad, psi, 1e-6);
  // The wrong sense swaps land and gap: ψ' = π/z − ψ fits as well, which is why the sense is an
  // input and not fitted.
  const ToothPhaseFit swapped = FitToothPhase(phi, side, 116, -1);
  EXPECT_NEAR(swapped.half_angle_rad, kPi / 116 - psi, 1e-6);
  for (int z : {114, 115, 117, 118}) EXPECT_LT(FitToothPhase(phi, side, z, +1).coherence, 0.1) << z;
  // With 40 % of the turn hidden a neighbouring count keeps |sinc| of the coherence, well below
  // the 1/1.25 the check asks for.
  phi.clear();
  side.clear();
  ToothCorners(116, psi, 0.3, -kPi, 0.2 * kPi, &phi, &side);
  EXPECT_LT(FitToothPhase(phi, side, 117, +1).coherence, 0.6);
  EXPECT_GT(FitToothPhase(phi, side, 116, +1).coherence, 0.999);
}

TEST(GearIntegrity, CoverageAndResidualStructure) {
  std::vector<double> phi;
  for (int k = 0; k < 100; ++k) phi.push_back(-kPi + 0.6 * 2 * kPi * k / 99);  // 216° covered
  const AngularCoverage cov = AngularCoverageOf(phi, 10 * kDeg);
  EXPECT_NEAR(cov.largest_gap_rad / kDeg, 144.0, 0.1);
  ASSERT_EQ(cov.uncovered.size(), 1u);
  // White residuals have a lag-1 autocorrelation near 0, a smooth pattern near 1.
  std::vector<double> white, smooth;
  uint64_t state = 12345;
  for (int k = 0; k < 400; ++k) {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    white.push_back(static_cast<double>(state >> 11) / 9007199254740992.0 - 0.5);
    smooth.push_back(std::sin(3 * 2 * kPi * k / 400));
  }
  EXPECT_LT(std::abs(Lag1Autocorrelation(white)), 0.15);
  EXPECT_GT(Lag1Autocorrelation(smooth), 0.95);
}

// The teeth_count check alone on exact corners of a fronto-parallel 116-tooth gear, seen over a
// whole turn and over one 120° arc. Over the arc even the right count cannot beat z ± 1 by the full
// margin (C(z ± 1) ≈ |sinc 60°| = 0.83, so at best 1.21×): the margin asked follows the arc, and a
// spec one tooth off still loses outright (its coherence is the arc's 0.83 against 1).
TEST(GearIntegrity, TheToothCountMarginFollowsTheArcTheCornersCover) {
  GearSpec gear;
  const Eigen::Matrix3d K = (Eigen::Matrix3d() << 7000, 0, 1152, 0, 7000, 875, 0, 0, 1).finished();
  CirclePose pose;
  pose.center_mm = Eigen::Vector3d(0, 0, 800);
  pose.normal = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d e1 = pose.normal.unitOrthogonal(), e2 = pose.normal.cross(e1);
  auto assess = [&](double from, double to, int spec_teeth) {
    std::vector<double> phi;
    std::vector<int> side;
    ToothCorners(116, gear.TipHalfAngle(), 0.3, from, to, &phi, &side);
    GearSpec spec = gear;
    spec.teeth = spec_teeth;
    GearIntegrityInput in;
    in.gear = &spec;
    in.K = K;
    in.candidates = {pose};
    for (double f : phi) {
      const Eigen::Vector3d X =
          pose.center_mm + gear.addendum_radius_mm() * (std::cos(f) * e1 + std::sin(f) * e2);
      in.used_ideal.push_back((K * X).hnormalized());
    }
    in.used_side = side;
    in.used_residual_px.assign(phi.size(), 0.0);
    in.ellipse_ideal.cx = K(0, 2);
    in.ellipse_ideal.cy = K(1, 2);
    in.ellipse_ideal.a = in.ellipse_ideal.b = 7000 * gear.addendum_radius_mm() / 800;
    in.blur_px = 0.5;
    in.contrast_to_noise = 100;
    const GearIntegrity g = AssessGearIntegrity(in, GearIntegrityOptions{});
    for (const IntegrityCheck& c : g.checks)
      if (c.name == "teeth_count") return c;
    ADD_FAILURE() << "no teeth_count check";
    return IntegrityCheck{};
  };
  // A whole turn: the full margin, and both neighbours refused.
  EXPECT_TRUE(assess(-kPi, kPi, 116).passed) << assess(-kPi, kPi, 116).detail;
  for (int wrong : {115, 117}) {
    const IntegrityCheck c = assess(-kPi, kPi, wrong);
    EXPECT_FALSE(c.passed) << wrong;
    EXPECT_NE(c.detail.find("1.25x that count"), std::string::npos) << c.detail;
  }
  // 120°: the right count passes (the old fixed 1.25 refused it), one off is still refused.
  const IntegrityCheck right = assess(-60 * kDeg, 60 * kDeg, 116);
  EXPECT_TRUE(right.passed) << right.detail;
  for (int wrong : {114, 115, 117, 118}) {
    const IntegrityCheck c = assess(-60 * kDeg, 60 * kDeg, wrong);
    EXPECT_FALSE(c.passed) << wrong << ": " << c.detail;
  }
}

// 1/4-scale frames of the paper's gear (a 44 px tooth pitch), 4° tilt, with a fixture prior.
struct QuarterScene {
  Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;
  synth::GearRenderOptions render;
  synth::RigidPose pose;
  QuarterScene() {
    gear.boss_diameter_mm = 150.0;
    gear.boss_height_mm = 15.0;
    render.imaging.blur_sigma_px = 0.5;
    render.imaging.read_noise_dn = 2.0;
    synth::GearPoseSamplingOptions ps;
    ps.tilt_deg = 4.0;
    pose = synth::SampleGearPoses(camera, gear, 1, 4242, ps)[0];
  }
  synth::GearFrame Render(const GearSpec& part) const {
    return synth::RenderGearFrame(camera, part, pose, {}, render, 0);
  }
  synth::GearFrame Render(const GearSpec& part, const synth::GearOccluder& occluder) const {
    return synth::RenderGearFrame(camera, part, pose, occluder, render, 0);
  }
  GearMeasurement Measure(const synth::GearFrame& frame, const GearSpec& spec) const {
    GearMeasurementOptions o;
    o.prior_normal =
        Eigen::AngleAxisd(1.2 * kDeg, frame.truth.normal.unitOrthogonal()) * frame.truth.normal;
    return MeasureGear(frame.image, camera, spec, o);
  }
};

double CentreError(const GearMeasurement& m, const synth::GearFrame& f) {
  return (m.center_mm - f.truth.center_mm).norm();
}
double CentreSigma(const GearMeasurement& m) {
  return std::sqrt(m.covariance.center_cov_mm2.trace());
}

TEST(GearIntegrity, NominalFramePassesEveryCheckAndReportsTheImaging) {
  const QuarterScene sc;
  const synth::GearFrame f = sc.Render(sc.gear);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  ASSERT_TRUE(m.ok()) << m.message;
  for (const IntegrityCheck& c : m.integrity.checks)
    EXPECT_TRUE(c.passed) << c.name << ": " << c.detail;
  // The rendered PSF is σ 0.5 px; the edge model measures it (the pixel footprint is separate).
  EXPECT_NEAR(m.blur_px, 0.5, 0.15);
  EXPECT_NEAR(m.noise_dn, 2.0, 0.5);
  // The tip land from the corner pairs against the spec's involute tooth.
  EXPECT_NEAR(m.integrity.tip_half_angle_rad / sc.gear.TipHalfAngle(), 1.0, 0.05);
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
}

TEST(GearIntegrity, SpecOneToothOffIsRefusedByTheToothCount) {
  const QuarterScene sc;
  const synth::GearFrame f = sc.Render(sc.gear);
  for (int dz : {-1, +1}) {
    GearSpec wrong = sc.gear;
    wrong.teeth += dz;
    const GearMeasurement m = sc.Measure(f, wrong);
    EXPECT_FALSE(m.ok()) << "teeth " << wrong.teeth;
    EXPECT_EQ(m.refused_by, "teeth_count") << m.message;
    EXPECT_NE(m.message.find("does not match"), std::string::npos) << m.message;
  }
}

TEST(GearIntegrity, HeavyBlurIsMeasuredByTheWholeTipModelAndBeyondTheEnvelopeRefused) {
  QuarterScene sc;
  // σ 2.5 px: the 11 px tip land cannot hold the per-corner edge fits (σ ≤ land / 7); the
  // whole-tooth-tip model takes over and measures the blur.
  sc.render.imaging.blur_sigma_px = 2.5;
  const synth::GearFrame f = sc.Render(sc.gear);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_TRUE(m.whole_tooth_tip_model);
  EXPECT_NEAR(m.blur_px, 2.5, 0.15);
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
  EXPECT_LT(CentreError(m, f), 0.05);
  // σ 5 px is outside the envelope: refused, with a reason.
  sc.render.imaging.blur_sigma_px = 5.0;
  const synth::GearFrame f5 = sc.Render(sc.gear);
  const GearMeasurement m5 = sc.Measure(f5, sc.gear);
  EXPECT_FALSE(m5.ok());
  EXPECT_FALSE(m5.message.empty());
}

// A 10 px linear smear (inside the envelope): the isotropic whole-tip model's σ swung by ~30 %
// between teeth and blur_isotropy refused every such frame. With the frame's anisotropic PSF
// fitted — as W, then as the segment it is — the frame is measured within its σ, the smear's
// length and direction are reported, and what is left of the teeth's σ spread is small. The smear
// runs at 125° here, not the bench's 20°.
TEST(GearIntegrity, TenPixelMotionIsMeasuredWithTheAnisotropicPsf) {
  QuarterScene sc;
  sc.render.imaging.psf = synth::PsfKind::kMotion;
  sc.render.imaging.motion_length_px = 10.0;
  sc.render.imaging.motion_angle_deg = 125.0;
  const synth::GearFrame f = sc.Render(sc.gear);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_TRUE(m.whole_tooth_tip_model);
  ASSERT_TRUE(m.blur_anisotropic);
  // Fitted as a segment (W, the Gaussian that fits a box profile best, read it as ~11.5 px).
  EXPECT_NEAR(m.blur_motion_length_px, 10.0, 0.5);
  EXPECT_NEAR(m.blur_direction_deg, 125.0, 2.0);
  const double length =
      std::sqrt(12 * (m.blur_major_px * m.blur_major_px - m.blur_minor_px * m.blur_minor_px));
  EXPECT_NEAR(length, m.blur_motion_length_px, 1e-6);
  EXPECT_LT(m.blur_minor_px, 1.0);
  EXPECT_LT(m.blur_anisotropy_px / m.blur_px, 0.1);  // was 0.3 with the isotropic model
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
  // 0.004 mm here; the bench's 4° frames of a 20° smear: 0.003–0.009 mm, 0.017–0.046 mm with W's
  // Gaussian alone, 0.2–0.5 mm with the isotropic model.
  EXPECT_LT(CentreError(m, f), 0.015);
}

TEST(GearIntegrity, TwelveBitDataGiveTheEightBitResultWithinSigma) {
  QuarterScene sc;
  const synth::GearFrame f8 = sc.Render(sc.gear);
  const GearMeasurement m8 = sc.Measure(f8, sc.gear);
  ASSERT_TRUE(m8.ok()) << m8.message;
  for (const synth::BitAlign align : {synth::BitAlign::kRight, synth::BitAlign::kLeft}) {
    QuarterScene s12 = sc;
    s12.render.imaging.bit_depth = 12;
    s12.render.imaging.container_bits = 16;
    s12.render.imaging.align = align;
    s12.render.imaging.read_noise_dn = 2.0 * 16;
    const synth::GearFrame f12 = s12.Render(sc.gear);
    ASSERT_EQ(f12.image.type(), CV_16UC1);
    const GearMeasurement m12 = s12.Measure(f12, sc.gear);
    ASSERT_TRUE(m12.ok()) << m12.message;
    EXPECT_EQ(m12.detection.coarse.levels.data_bits, align == synth::BitAlign::kRight ? 12 : 16);
    EXPECT_LT((m12.center_mm - m8.center_mm).norm(),
              3 * std::hypot(CentreSigma(m8), CentreSigma(m12)));
    EXPECT_LT(CentreError(m12, f12), std::max(3 * CentreSigma(m12), 0.003));
  }
}

TEST(GearIntegrity, ADarkSurroundDoesNotDecideThePolarity) {
  QuarterScene sc;
  sc.render.fixtures = synth::FrameSurround(sc.camera.width(), sc.camera.height(), 40, 0.03);
  const synth::GearFrame f = sc.Render(sc.gear);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_TRUE(m.detection.coarse.dark_gear);
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
}

TEST(GearIntegrity, AnOccluderJoiningTheGearToADarkSurroundIsCutOff) {
  // The occluder plate reaches past the frame's dark surround, so part, plate and surround are
  // one dark blob whose outline is the surround's rectangle; the coarse search cuts the thin
  // surround off and finds the toothed outline inside.
  QuarterScene sc;
  sc.render.fixtures = synth::FrameSurround(sc.camera.width(), sc.camera.height(), 40, 0.03);
  synth::GearOccluder occ;
  occ.fraction = 0.4;
  occ.start_deg = 0.0;
  occ.outer_margin_mm = 400.0;  // the plate runs out of the frame
  const synth::GearFrame f = sc.Render(sc.gear, occ);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_GT(m.corners_used, 60);
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
  EXPECT_LT(CentreError(m, f), 0.05);
}

// Frame `f` of bench_gear_trust's cell (tilt, 40 % hidden) for `part`, with the bench's seeds:
// poses 7000 + 10·tilt + 100·hide, 6 per tilt; the occluder from 97·(f + 1) + 31·tilt degrees;
// noise seed 11 + f. Sets sc->pose to the frame's.
synth::GearFrame BenchFrameWithFortyPercentHidden(QuarterScene* sc, const GearSpec& part,
                                                  double tilt_deg, int f) {
  synth::GearPoseSamplingOptions ps;
  ps.tilt_deg = tilt_deg;
  ps.margin_px = -1e9;
  sc->pose = synth::SampleGearPoses(sc->camera, part, 6,
                                    7000 + static_cast<int>(tilt_deg * 10 + 40), ps)[f];
  synth::GearOccluder occ;
  occ.fraction = 0.4;
  occ.start_deg = 97.0 * (f + 1) + 31 * tilt_deg;
  sc->render.imaging.seed = 11 + f;
  return synth::RenderGearFrame(sc->camera, part, sc->pose, occ, sc->render, f);
}

TEST(GearIntegrity, TheRegionAroundAGearJoinedToADarkSurroundIsNotTakenForThePart) {
  // A bench frame (dark surround, 1° tilt, 40 % hidden) whose occluder plate meets the surround
  // at the top: the bright region around the part is then bounded by the rectangle and by the
  // part's toothed outline, and was taken for a bright gear whose tooth depth (38 % of the tip
  // radius against the spec's 3.8 %) refused the frame as a wrong spec.
  QuarterScene sc;
  sc.render.fixtures = synth::FrameSurround(sc.camera.width(), sc.camera.height(), 40, 0.03);
  const synth::GearFrame f = BenchFrameWithFortyPercentHidden(&sc, sc.gear, 1.0, 4);
  const CoarseGearLocation loc = LocateGearCoarse(f.image, sc.gear);
  ASSERT_TRUE(loc.ok()) << loc.message;
  EXPECT_TRUE(loc.dark_gear);
  // Rough: the plate's arc pulls the coarse ellipse (~90 px here); the ring search corrects it.
  EXPECT_LT((loc.tip.center() - f.truth.addendum_ellipse_ideal.center()).norm(), 0.15 * loc.tip.a);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
}

TEST(GearIntegrity, TheTipLandIsReadAsTheToothsNotTheGaps) {
  // A bench frame of 232 teeth (22 px pitch, measured on a 2× resampled crop) at 10° with 40 %
  // hidden: the second round of the tip-land loop read the gap for the land (0.74 of the pitch),
  // and the arms sized from it lost 211 of 216 corners ("only 5 tooth-tip corners found").
  // The tooth phase fits the gap's reading as well as the land's; the land is the narrower.
  QuarterScene sc;
  GearSpec fine = sc.gear;
  fine.teeth = 232;
  const synth::GearFrame f = BenchFrameWithFortyPercentHidden(&sc, fine, 10.0, 3);
  const GearMeasurement m = sc.Measure(f, fine);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_EQ(m.resampling, 2);
  // The land measured is the tooth's, not the gap's.
  EXPECT_NEAR(m.integrity.tip_half_angle_rad, fine.TipHalfAngle(), 0.15 * fine.TipHalfAngle());
  EXPECT_GT(m.corners_used, 100);
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
}

TEST(GearIntegrity, FineTeethBehindAnOccluderAreNotTakenForAWrongSpec) {
  // A bench frame of 340 teeth (15 px pitch) at 10° with 40 % hidden: the coarse outline's tooth
  // depth, 3.7 % of the tip radius against the spec's 1.3 %, is the band the outline is kept in,
  // not a depth; it refused the frame as "gear spec does not match the image".
  QuarterScene sc;
  GearSpec fine = sc.gear;
  fine.teeth = 340;
  const synth::GearFrame f = BenchFrameWithFortyPercentHidden(&sc, fine, 10.0, 0);
  const GearMeasurement m = sc.Measure(f, fine);
  EXPECT_NE(m.status, GearMeasurementStatus::kSpecMismatch) << m.message;
  if (m.ok()) EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
}

TEST(GearIntegrity, ChamferedAndRoundedTipsYieldTheSharpCornersOnTheAddendumCircle) {
  // A 0.2 mm chamfer or round takes 1.7 px off both ends of an 11 px tip land: the arms are fitted
  // beyond it (the land by its offset along the tip ellipse's tangent), so the corners are the
  // virtual sharp ones and lie on the addendum circle.
  const QuarterScene sc;
  for (const bool chamfer : {true, false}) {
    GearSpec part = sc.gear;
    (chamfer ? part.tip_chamfer_mm : part.tip_round_mm) = 0.2;
    const synth::GearFrame f = sc.Render(part);
    const GearMeasurement m = sc.Measure(f, part);
    ASSERT_TRUE(m.ok()) << (chamfer ? "chamfer: " : "round: ") << m.message;
    EXPECT_GT(m.corners_used, 40) << chamfer;
    EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003)) << chamfer;
    EXPECT_LT(CentreError(m, f), 0.03) << chamfer;
    // The used corners lie on the true addendum conic to the noise, not a chamfer leg inside it.
    std::vector<double> d;
    for (const Eigen::Vector2d& p : m.used_corners_px)
      d.push_back(
          std::abs(SampsonDistance(f.truth.addendum_conic_ideal, sc.camera.UndistortPixel(p))));
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    EXPECT_LT(d[d.size() / 2], 0.08) << chamfer;
  }
}

TEST(GearIntegrity, FineTeethAreMeasuredOnAResampledCropInFramePixels) {
  // 340 teeth on the same gear: a 15 px pitch and a 4 px tip land, too short for the edge fits at
  // the frame's sampling. The crop is resampled 3× and every pixel field mapped back.
  QuarterScene sc;
  GearSpec fine = sc.gear;
  fine.teeth = 340;
  const synth::GearFrame f = sc.Render(fine);
  const GearMeasurement m = sc.Measure(f, fine);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_EQ(m.resampling, 3);
  EXPECT_GT(m.corners_used, 400);
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
  EXPECT_LT(CentreError(m, f), 0.02);
  // In the frame's pixels: the image of the centre, the blur the renderer used (σ 0.5 px) and the
  // corners on the true conic.
  EXPECT_LT((m.center_px - f.truth.center_px).norm(), 0.1);
  EXPECT_NEAR(m.blur_px, 0.5, 0.15);
  std::vector<double> d;
  for (const Eigen::Vector2d& p : m.used_corners_px)
    d.push_back(
        std::abs(SampsonDistance(f.truth.addendum_conic_ideal, sc.camera.UndistortPixel(p))));
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  EXPECT_LT(d[d.size() / 2], 0.05);
  const EllipseParams& te = f.truth.addendum_ellipse_ideal;
  EXPECT_LT((m.ellipse_ideal.center() - te.center()).norm(), 0.2);
  EXPECT_NEAR(m.ellipse_ideal.a, te.a, 0.2);
  const Eigen::Vector2d on_truth =
      te.center() + te.a * Eigen::Vector2d(std::cos(te.angle_rad), std::sin(te.angle_rad));
  EXPECT_LT(std::abs(SampsonDistance(m.conic_ideal, on_truth)), 0.2);
}

// Corners that agree on no ellipse send the measurement round once more in a ring four times as
// wide; that measurement must not widen its ring again (16× the margin is an option no detector
// takes: it threw an InputError about the detector's options, out of MeasureGear). Asking every
// corner to be an inlier makes both rounds fail.
TEST(GearIntegrity, TheWiderRingIsTriedOnceAndTheFrameRefusedWithItsReason) {
  const QuarterScene sc;
  const synth::GearFrame f = sc.Render(sc.gear);
  GearMeasurementOptions o;
  o.prior_normal = f.truth.normal;
  o.min_inlier_fraction = 1.0;
  GearMeasurement m;
  ASSERT_NO_THROW(m = MeasureGear(f.image, sc.camera, sc.gear, o));
  EXPECT_EQ(m.status, GearMeasurementStatus::kTooFewCorners) << m.message;
  EXPECT_NE(m.message.find("agree on one ellipse"), std::string::npos) << m.message;
}

TEST(GearIntegrity, AGearMostlyOutsideTheFrameIsRefusedOrWithinSigma) {
  QuarterScene sc;
  sc.pose.t += Eigen::Vector3d(-150, 0, 0);
  const synth::GearFrame f = sc.Render(sc.gear);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  if (m.ok()) {
    EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
  } else {
    EXPECT_FALSE(m.message.empty());
  }
}

TEST(GearIntegrity, AnUnspecifiedPressureAngleIsMeasuredFromTheCornerPairs) {
  const QuarterScene sc;
  GearSpec part = sc.gear;
  part.pressure_angle_deg = 25.0;  // the spec keeps 20°
  const synth::GearFrame f = sc.Render(part);
  const GearMeasurement m = sc.Measure(f, sc.gear);
  if (!m.ok())
    GTEST_SKIP() << "refused: " << m.message;  // refusing is allowed, a wrong pose is not
  EXPECT_NEAR(m.integrity.tip_half_angle_rad / part.TipHalfAngle(), 1.0, 0.1);
  EXPECT_LT(CentreError(m, f), std::max(3 * CentreSigma(m), 0.003));
  bool warned = false;
  for (const IntegrityCheck& c : m.integrity.checks) warned |= c.name == "tip_land" && !c.passed;
  EXPECT_TRUE(warned) << "the tip land differs from the spec's by 24 %";
}

}  // namespace
}  // namespace circlemetry
