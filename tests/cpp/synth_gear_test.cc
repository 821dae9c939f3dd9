// Gear frames and sphere targets: truth geometry, visibility and rendered silhouettes.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "circlemetry/calib/conic.h"
#include "circlemetry/calib/errors.h"
#include "circlemetry/calib/ellipse_fit.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"
#include "circlemetry/synth/targets.h"

namespace circlemetry::synth {
namespace {

GearSpec PaperGear() {
  GearSpec g;  // addendum 188.8 mm, 116 teeth → module 1.6
  g.boss_diameter_mm = 180.0;
  g.boss_height_mm = 20.0;
  return g;
}

TEST(SynthGear, InvoluteProfileHasTheRightDimensions) {
  const GearGeometry g = MakeGearGeometry(PaperGear());
  EXPECT_NEAR(g.module_mm, 1.6, 1e-12);
  EXPECT_NEAR(g.pitch_radius, 92.8, 1e-9);
  EXPECT_NEAR(g.base_radius, 92.8 * std::cos(20 * M_PI / 180), 1e-9);
  // Zero backlash: the tooth is half the circular pitch thick at the pitch circle.
  EXPECT_NEAR(2 * g.ToothHalfAngle(g.pitch_radius) * g.pitch_radius, M_PI * 1.6 / 2, 1e-9);
  const auto corners = TipCornersLocal(g);
  ASSERT_EQ(corners.size(), 232u);
  for (const auto& c : corners) EXPECT_NEAR(c.norm(), 94.4, 1e-9);
  // Tip land ≈ 1.3 mm wide for this gear.
  EXPECT_NEAR((corners[1] - corners[0]).norm(), 1.3, 0.1);
  EXPECT_TRUE(InsideGearProfile(g, {50, 0}, 0.01));
  EXPECT_TRUE(InsideGearProfile(g, {94.0, 0}, 0.01));  // tooth 0 is centred on +x
  EXPECT_FALSE(InsideGearProfile(g, Eigen::Vector2d(94.0, 0).norm() *
                                        Eigen::Vector2d(std::cos(M_PI / 116), std::sin(M_PI / 116)),
                                 0.01));  // mid-gap
}

TEST(SynthGear, TipCornersLieOnTheAddendumCircleImage) {
  for (CameraPreset preset : {CameraPreset::kPaperMildQuarter, CameraPreset::kPaperSevereQuarter}) {
    const Camera cam = PresetCamera(preset);
    GearPoseSamplingOptions po;
    po.tilt_deg = 10.0;
    const RigidPose pose = SampleGearPoses(cam, PaperGear(), 1, 2, po)[0];
    const GearFrameTruth t = ComputeGearTruth(cam, PaperGear(), pose, {});
    EXPECT_NEAR(t.tilt_deg, 10.0, 1e-9);
    EXPECT_GT(t.normal.z(), 0.0);
    double worst = 0;
    for (const auto& px : t.tip_corners_px) {
      worst = std::max(worst, std::abs(SampsonDistance(t.addendum_conic_ideal, cam.UndistortPixel(px))));
    }
    EXPECT_LT(worst, 1e-6);
    // The ellipse centre is not the image of the centre: several px at this scale and tilt.
    const Eigen::Vector2d ideal_center = cam.UndistortPixel(t.center_px);
    EXPECT_GT((t.addendum_ellipse_ideal.center() - ideal_center).norm(), 0.5);
  }
}

TEST(SynthGear, BossHidesARunOfTeethWhenTilted) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  const GearSpec spec = PaperGear();
  const GearFrameTruth fronto = ComputeGearTruth(cam, spec, GearPose(0, 0, 0, {0, 0, 800}), {});
  EXPECT_EQ(fronto.visible_corners(), 232);
  const GearFrameTruth tilted = ComputeGearTruth(cam, spec, GearPose(10, 30, 0, {0, 0, 800}), {});
  // Longest run of teeth with both corners hidden: the boss side (Fig. 3(b)). Where the tilt
  // sweeps the far face past the near one, hidden and visible corners alternate instead.
  int run = 0, best = 0;
  for (int k = 0; k < 2 * 116; ++k) {
    const int tooth = k % 116;
    const bool hidden = !tilted.tip_corner_visible[2 * tooth] && !tilted.tip_corner_visible[2 * tooth + 1];
    run = hidden ? run + 1 : 0;
    best = std::max(best, std::min(run, 116));
  }
  EXPECT_GT(best, 15);
  EXPECT_LT(best, 80);
  GearSpec no_boss = spec;
  no_boss.boss_diameter_mm = 0.0;
  const GearFrameTruth bare = ComputeGearTruth(cam, no_boss, GearPose(10, 30, 0, {0, 0, 800}), {});
  EXPECT_GT(bare.visible_corners(), tilted.visible_corners() + 30);
  EXPECT_LT(bare.visible_corners(), 232);  // the swept far face still hides some
}

TEST(SynthGear, OccluderHidesItsFractionOfTheTeeth) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  GearSpec spec = PaperGear();
  GearOccluder occ;
  occ.fraction = 0.25;
  occ.start_deg = 40;
  const GearFrameTruth t = ComputeGearTruth(cam, spec, GearPose(0, 0, 0, {1, -1, 800}), occ);
  const double visible = t.visible_corners() / 232.0;
  EXPECT_NEAR(visible, 0.75, 0.03);
}

// The rendered silhouette agrees with the truth: at a visible tip corner the pixel is partly
// covered (a corner of the silhouette), at a hidden one it is fully dark.
TEST(SynthGear, RenderedSilhouetteMatchesCornerVisibility) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  const GearSpec spec = PaperGear();
  GearOccluder occ;
  occ.fraction = 0.1;
  occ.start_deg = 200;
  const RigidPose pose = GearPose(8, 30, 7, {0.5, 0.3, 805});
  GearRenderOptions o;
  const cv::Mat ideal = RenderGearIdeal(cam, spec, pose, occ, o);
  const GearFrameTruth t = ComputeGearTruth(cam, spec, pose, occ);
  const double fs = 255.0;
  int checked_visible = 0, checked_hidden = 0, hidden_buried = 0;
  for (size_t i = 0; i < t.tip_corners_px.size(); ++i) {
    // Mean coverage of a 3 px disc around the corner: ≈ interior angle / 360° at a silhouette
    // corner (a tooth tip: ~0.3), ≈ 1 when the corner is buried in other material.
    const Eigen::Vector2d p = t.tip_corners_px[i];
    double sum = 0;
    int n = 0;
    for (int dy = -2; dy <= 2; ++dy) {
      for (int dx = -2; dx <= 2; ++dx) {
        if (dx * dx + dy * dy > 4) continue;
        const double v = ideal.at<float>(std::lround(p.y()) + dy, std::lround(p.x()) + dx);
        sum += (o.background_level * fs - v) / ((o.background_level - o.part_level) * fs);
        ++n;
      }
    }
    const double coverage = sum / n;
    if (t.tip_corner_visible[i]) {
      EXPECT_LT(coverage, 0.6) << "visible corner " << i << " is buried in the silhouette";
      EXPECT_GT(coverage, 0.1) << "visible corner " << i << " is off the silhouette";
      ++checked_visible;
    } else {
      ++checked_hidden;
      hidden_buried += coverage > 0.6;
    }
  }
  EXPECT_GT(hidden_buried, 0.5 * checked_hidden);
  EXPECT_GT(checked_visible, 80);
  EXPECT_GT(checked_hidden, 10);
  // The silhouette area is between the images of the root and addendum discs.
  const double area = cv::sum(o.background_level * fs - ideal)[0] / ((o.background_level - o.part_level) * fs);
  const double scale = cam.fx() / 805.0;
  EXPECT_GT(area, M_PI * std::pow(90.8 * scale, 2));
  EXPECT_LT(area, M_PI * std::pow(94.4 * scale, 2) * 1.1);
}

TEST(SynthGear, FramesAreDeterministic) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  GearRenderOptions o;
  o.imaging.read_noise_dn = 2.0;
  o.imaging.seed = 5;
  const RigidPose pose = SampleGearPoses(cam, PaperGear(), 1, 1)[0];
  const GearFrame a = RenderGearFrame(cam, PaperGear(), pose, {}, o, 0);
  const GearFrame b = RenderGearFrame(cam, PaperGear(), pose, {}, o, 0);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0);
}

TEST(SynthGear, SampledPosesKeepThePartInsideAndTiltExactly) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  GearPoseSamplingOptions o;
  o.tilt_deg = 6.0;
  const auto poses = SampleGearPoses(cam, PaperGear(), 8, 4, o);
  ASSERT_EQ(poses.size(), 8u);
  for (const RigidPose& p : poses) {
    EXPECT_NEAR(std::acos(p.R(2, 2)) * 180 / M_PI, 6.0, 1e-9);
    EXPECT_GE(p.t.z(), 800.0);
    const GearFrameTruth t = ComputeGearTruth(cam, PaperGear(), p, {});
    for (const auto& c : t.tip_corners_px) {
      EXPECT_TRUE(c.x() > 10 && c.y() > 10 && c.x() < cam.width() - 11 && c.y() < cam.height() - 11);
    }
  }
  o.distance_mm = 500.0;  // the 188.8 mm part cannot fit the ~165 × 125 mm field there
  EXPECT_THROW(SampleGearPoses(cam, PaperGear(), 1, 4, o), std::invalid_argument);
}

TEST(SynthGear, TruthJsonFollowsTheDesignContract) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  const RigidPose pose = GearPose(5, 10, 0, {0, 0, 800});
  const GearFrameTruth t = ComputeGearTruth(cam, PaperGear(), pose, {});
  const nlohmann::json j = nlohmann::json::parse(GearTruthJson(
      R"({"format": "circlemetry.camera/1"})", PaperGear(), GearRenderOptions{},
      {{"frame_0000.png", t, GearOccluder{}, R"({"targets_file": "targets_0000.json"})"}}));
  const auto& f = j["frames"][0];
  EXPECT_EQ(f["file"], "frame_0000.png");
  EXPECT_EQ(f["targets_file"], "targets_0000.json");
  EXPECT_DOUBLE_EQ(f["center_mm"][2].get<double>(), 800.0);
  EXPECT_GT(f["normal"][2].get<double>(), 0.99);
  EXPECT_EQ(f["tip_corners_px"].size(), 232u);
  EXPECT_EQ(f["tip_corner_visible"].size(), 232u);
  EXPECT_EQ(f["center_px"].size(), 2u);
  EXPECT_EQ(j["gear"]["teeth"], 116);
}

TEST(SynthGear, BadGearsAreRejectedWithTheField) {
  GearSpec g = PaperGear();
  g.tip_chamfer_mm = 1.0;  // wider than half the 1.3 mm tip land
  EXPECT_THROW(MakeGearGeometry(g), InputError);
  g = PaperGear();
  g.pressure_angle_deg = 60;
  EXPECT_THROW(MakeGearGeometry(g), InputError);
  g = PaperGear();
  g.tip_chamfer_mm = 0.2;  // a valid chamfer: corners still on the addendum circle
  const GearGeometry ok = MakeGearGeometry(g);
  for (const auto& c : TipCornersLocal(ok)) EXPECT_NEAR(c.norm(), 94.4, 1e-9);
}

TEST(SynthTargets, SphereImagesAreTheirExactConics) {
  const Camera cam(LensModelId::kPinhole, 400, 300, {6972.5, 6972.5, 200.3, 150.7});
  const Eigen::Vector3d X(4.0, -3.0, 700.0);
  const double R = 6.35;
  const Conic Q = SphereImageConic(cam.K(), X, R);
  const Polygon poly = ProjectSphere(cam, X, R);
  for (const auto& p : poly) EXPECT_LT(std::abs(SampsonDistance(Q, p)), 1e-7);
  // Rendered: area centroid = ellipse centre (pushed outward from the centre's image).
  SphereTarget t{"smr", R, X};
  TargetRenderOptions o;
  o.imaging.bit_depth = 16;
  const TargetFrame f = RenderTargets(cam, {t}, RigidPose{}, DefaultTrackerFromCamera(), o);
  cv::Mat img;
  f.image.convertTo(img, CV_64F, 1.0, -std::round(o.background_level * 65535));
  const cv::Moments m = cv::moments(img);
  const Eigen::Vector2d centroid(m.m10 / m.m00, m.m01 / m.m00);
  const auto e = EllipseFromConic(Q);
  ASSERT_TRUE(e.ellipse);
  EXPECT_LT((centroid - e.ellipse->center()).norm(), 0.002);
  EXPECT_NEAR(f.truth[0].center_px.x(), 200.3 + 6972.5 * 4.0 / 700.0, 1e-9);
  // Tracker frame truth is the known transform of the camera-frame centre.
  EXPECT_LT((f.truth[0].center_tracker - DefaultTrackerFromCamera() * X).norm(), 1e-9);
}

}  // namespace
}  // namespace circlemetry::synth
