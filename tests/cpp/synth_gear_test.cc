// Gear frames and sphere targets: truth geometry, visibility and rendered silhouettes.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "circlemetry/core/conic.h"
#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"
#include "circlemetry/synth/targets.h"
#include "test_support.h"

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
  EXPECT_FALSE(InsideGearProfile(
      g,
      Eigen::Vector2d(94.0, 0).norm() * Eigen::Vector2d(std::cos(M_PI / 116), std::sin(M_PI / 116)),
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
      worst = std::max(worst,
                       std::abs(SampsonDistance(t.addendum_conic_ideal, cam.UndistortPixel(px))));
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
    const bool hidden =
        !tilted.tip_corner_visible[2 * tooth] && !tilted.tip_corner_visible[2 * tooth + 1];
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
  const double area =
      cv::sum(o.background_level * fs - ideal)[0] / ((o.background_level - o.part_level) * fs);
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
      EXPECT_TRUE(c.x() > 10 && c.y() > 10 && c.x() < cam.width() - 11 &&
                  c.y() < cam.height() - 11);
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
  g.teeth = 1000000;  // would take minutes per frame
  EXPECT_THROW(g.Validate("gear.yaml"), InputError);
  g = PaperGear();
  g.module_mm = 16.0;  // ten times the drawing's: the tooth shape would be taken from a typo
  try {
    g.Validate("gear.yaml");
    ADD_FAILURE() << "module 16 accepted for a 188.8 mm, 116-tooth gear";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("module_mm"), std::string::npos) << e.what();
  }
  g.module_mm = 1.6;  // the drawing's own
  EXPECT_NO_THROW(g.Validate("gear.yaml"));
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

// ---- Tip round (issue 3): a circular arc tangent to tip circle and flank -----------------------

GearSpec RoundedGear(double round_mm) {
  GearSpec g = PaperGear();
  g.boss_diameter_mm = 0.0;  // keep every tooth in view
  g.boss_height_mm = 0.0;
  g.tip_round_mm = round_mm;
  return g;
}

double TurnAngle(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return std::abs(std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b)));
}

// Direction change between consecutive profile pieces (finite differences at the junction).
std::vector<double> JunctionTurns(const Profile2d& p) {
  std::vector<double> turns;
  constexpr double h = 1e-7;
  for (size_t k = 0; k < p.pieces.size(); ++k) {
    const auto& a = p.pieces[k];
    const auto& b = p.pieces[(k + 1) % p.pieces.size()];
    EXPECT_LT((a(1.0) - b(0.0)).norm(), 1e-9) << "pieces " << k << ", " << k + 1 << " do not chain";
    turns.push_back(TurnAngle(a(1.0) - a(1.0 - h), b(h) - b(0.0)));
  }
  return turns;
}

double DistanceToSegment(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                         const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double s = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (p - a - s * d).norm();
}

// Distance to the closed polygon, from the segments starting within `window` px of p (the
// polygons here have ~10⁵ vertices; the nearest segment is always among those checked).
double DistanceToPolygon(const Eigen::Vector2d& p, const Polygon& poly, double window = 20.0) {
  double best = 1e300;
  for (size_t i = 0; i < poly.size(); ++i) {
    if ((poly[i] - p).squaredNorm() > window * window) continue;
    best = std::min(best, DistanceToSegment(p, poly[i], poly[(i + 1) % poly.size()]));
  }
  return best;
}

bool InsidePolygon(const Eigen::Vector2d& p, const Polygon& poly) {
  bool inside = false;
  for (size_t i = 0, j = poly.size() - 1; i < poly.size(); j = i++) {
    if ((poly[i].y() > p.y()) == (poly[j].y() > p.y())) continue;
    const Eigen::Vector2d d = poly[i] - poly[j];
    if (p.x() < poly[j].x() + d.x() * (p.y() - poly[j].y()) / d.y()) inside = !inside;
  }
  return inside;
}

size_t NearestVertex(const Polygon& poly, const Eigen::Vector2d& p) {
  size_t best = 0;
  for (size_t i = 1; i < poly.size(); ++i) {
    if ((poly[i] - p).squaredNorm() < (poly[best] - p).squaredNorm()) best = i;
  }
  return best;
}

TEST(SynthGearTipRound, RoundIsTangentToTipCircleAndFlank) {
  const double rho = 0.4;
  const GearGeometry g = MakeGearGeometry(RoundedGear(rho));
  const auto ends = TipCornerEndsLocal(g);
  ASSERT_EQ(ends.size(), 232u);
  for (size_t i : {0u, 1u, 101u}) {
    const TipCornerEnds& e = ends[i];
    EXPECT_NEAR(e.land.norm(), g.addendum_radius, 1e-12);
    EXPECT_NEAR(e.round_center.norm(), g.addendum_radius - rho, 1e-12);
    EXPECT_NEAR((e.land - e.round_center).norm(), rho, 1e-12);
    EXPECT_NEAR((e.flank - e.round_center).norm(), rho, 1e-12);
    // The flank tangent point is on the involute, and the radius to it is normal to the flank.
    const double r = e.flank.norm();
    const double a_flank = std::atan2(e.flank.y(), e.flank.x());
    const double tooth = std::round(a_flank / g.PitchAngle()) * g.PitchAngle();
    const double side = i % 2 == 0 ? -1.0 : 1.0;
    const auto flank = [&](double rr) {
      const double a = tooth + side * g.ToothHalfAngle(rr);
      return Eigen::Vector2d(rr * std::cos(a), rr * std::sin(a));
    };
    EXPECT_LT((flank(r) - e.flank).norm(), 1e-12);
    const Eigen::Vector2d tangent = (flank(r + 1e-6) - flank(r - 1e-6)).normalized();
    EXPECT_LT(std::abs(tangent.dot((e.flank - e.round_center).normalized())), 1e-8);
  }
  EXPECT_GT(g.flank_end_radius, g.addendum_radius - 2 * rho);
  EXPECT_LT(g.flank_end_radius, g.addendum_radius - 0.1 * rho);
  // The only kinks of the outline are where the flanks meet the root circle; a sharp tip adds two
  // per tooth.
  const auto count_kinks = [](const std::vector<double>& turns) {
    int kinks = 0;
    for (double t : turns) {
      if (t > 1e-3) {
        ++kinks;
      } else {
        EXPECT_LT(t, 1e-5) << "a junction that is neither a kink nor smooth";
      }
    }
    return kinks;
  };
  EXPECT_EQ(count_kinks(JunctionTurns(GearProfile(g))), 2 * 116);
  EXPECT_EQ(count_kinks(JunctionTurns(GearProfile(MakeGearGeometry(RoundedGear(0.0))))), 4 * 116);
}

// The rendered outline: C1 across the round (the polygon's direction changes by small steps only,
// also at the tangent points), the round sampled to < 1e-4 px, tip land and flank unchanged
// away from the round.
TEST(SynthGearTipRound, RenderedRoundIsSmoothAndEverythingElseUnchanged) {
  const Camera cam = PresetCamera(CameraPreset::kPaperSevereQuarter);
  const double rho = 0.4;
  const RigidPose pose = GearPose(12, 40, 3, {1.0, -0.5, 805});
  const GearGeometry g = MakeGearGeometry(RoundedGear(rho));
  const Polygon round = GearSilhouettePolygons(cam, RoundedGear(rho), pose, {})[0];  // near face
  const Polygon sharp = GearSilhouettePolygons(cam, RoundedGear(0.0), pose, {})[0];
  const GearFrameTruth t = ComputeGearTruth(cam, RoundedGear(rho), pose, {});
  const auto ends = TipCornerEndsLocal(g);
  const double px_per_mm = cam.fx() / 805.0;
  const size_t n = round.size();
  auto turn_at = [&](size_t i) {
    return TurnAngle(round[i] - round[(i + n - 1) % n], round[(i + 1) % n] - round[i]);
  };
  for (size_t c : {0u, 1u, 58u, 59u, 170u, 231u}) {
    const size_t i_land = NearestVertex(round, t.tip_land_ends_px[c]);
    const size_t i_flank = NearestVertex(round, t.tip_flank_ends_px[c]);
    ASSERT_LT((round[i_land] - t.tip_land_ends_px[c]).norm(), 1e-9);
    ASSERT_LT((round[i_flank] - t.tip_flank_ends_px[c]).norm(), 1e-9);
    // Walk the round (land → flank at odd corners, flank → land at even ones) and two beyond.
    const size_t first = c % 2 ? i_land : i_flank, last = c % 2 ? i_flank : i_land;
    const size_t arc_vertices = (last + n - first) % n;
    ASSERT_GE(arc_vertices, 4u) << "corner " << c;
    ASSERT_LT(arc_vertices, 2000u) << "corner " << c;
    double worst_turn = 0;
    for (size_t k = 0; k <= arc_vertices + 4; ++k) {
      worst_turn = std::max(worst_turn, turn_at((first + n - 2 + k) % n));
    }
    EXPECT_LT(worst_turn, 0.05) << "corner " << c;
    // At a tangent point the turn is half the arc's per-vertex turn (plus the tiny one of the
    // land or flank chord); a kink would add to it.
    for (size_t i : {i_land, i_flank}) {
      const double arc_side = turn_at(c % 2 == (i == i_land) ? (i + 1) % n : (i + n - 1) % n);
      EXPECT_LT(turn_at(i), 0.65 * arc_side) << "corner " << c;
    }
    // The sharp outline turns abruptly there.
    const size_t i_sharp = NearestVertex(sharp, t.tip_corners_px[c]);
    ASSERT_LT((sharp[i_sharp] - t.tip_corners_px[c]).norm(), 1e-9);
    const size_t m = sharp.size();
    EXPECT_GT(TurnAngle(sharp[i_sharp] - sharp[(i_sharp + m - 1) % m],
                        sharp[(i_sharp + 1) % m] - sharp[i_sharp]),
              0.8);
    // The polygon follows the exact image of the arc to < 1e-4 px.
    const Eigen::Vector2d u = ends[c].land - ends[c].round_center;
    const Eigen::Vector2d v = ends[c].flank - ends[c].round_center;
    const double a0 = std::atan2(u.y(), u.x());
    const double sweep = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
    Polygon arc_polyline(round.begin() + std::min(first, last),
                         round.begin() + std::max(first, last) + 1);
    ASSERT_EQ(arc_polyline.size(), arc_vertices + 1);
    double worst_chord = 0;
    for (int k = 0; k <= 400; ++k) {
      const double a = a0 + sweep * k / 400.0;
      const Eigen::Vector2d q =
          ends[c].round_center + rho * Eigen::Vector2d(std::cos(a), std::sin(a));
      const Eigen::Vector2d px = *cam.Project(pose * Eigen::Vector3d(q.x(), q.y(), 0.0));
      double d = 1e300;
      for (size_t m = 0; m + 1 < arc_polyline.size(); ++m) {
        d = std::min(d, DistanceToSegment(px, arc_polyline[m], arc_polyline[m + 1]));
      }
      worst_chord = std::max(worst_chord, d);
    }
    EXPECT_LT(worst_chord, 1e-4) << "corner " << c;
    // Near the corner, the rounded outline lies inside the sharp one (material is only removed),
    // by up to a fraction of the round's size at the arc's middle.
    double deepest = 0;
    for (size_t m = 1; m + 1 < arc_polyline.size(); ++m) {
      EXPECT_TRUE(InsidePolygon(arc_polyline[m], sharp)) << "corner " << c;
      deepest = std::max(deepest, DistanceToPolygon(arc_polyline[m], sharp));
    }
    EXPECT_GT(deepest, 0.05 * rho * px_per_mm) << "corner " << c;
  }
  // Away from the rounds (farther than 3ρ from every tip corner), the vertices of the rounded
  // outline lie on the sharp outline. Checked on a run of teeth around tooth 0.
  int checked = 0;
  for (size_t i = 0; i < n; ++i) {
    if ((round[i] - t.tip_corners_px[0]).norm() > 40.0) continue;
    bool near_corner = false;
    for (const auto& c : t.tip_corners_px) {
      near_corner |= (round[i] - c).norm() < 3 * rho * px_per_mm;
    }
    if (near_corner) continue;
    EXPECT_LT(DistanceToPolygon(round[i], sharp), 1e-4) << "vertex " << i;
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

TEST(SynthGearTipRound, CornerTruthIsTheVirtualSharpCornerOnTheAddendumCircle) {
  const Camera cam = PresetCamera(CameraPreset::kPaperSevereQuarter);
  const GearSpec spec = RoundedGear(0.5);
  const GearGeometry g = MakeGearGeometry(spec);
  const auto sharp_corners = TipCornersLocal(MakeGearGeometry(RoundedGear(0.0)));
  const auto corners = TipCornersLocal(g);
  ASSERT_EQ(corners.size(), sharp_corners.size());
  for (size_t i = 0; i < corners.size(); ++i) {
    EXPECT_LT((corners[i] - sharp_corners[i]).norm(), 1e-12);
  }

  const RigidPose pose = GearPose(10, 250, 1, {0.5, 0.5, 810});
  const GearFrameTruth t = ComputeGearTruth(cam, spec, pose, {});
  ASSERT_EQ(t.tip_land_ends_px.size(), 232u);
  ASSERT_EQ(t.tip_flank_ends_px.size(), 232u);
  double worst_corner = 0, worst_land = 0, least_flank = 1e9;
  for (size_t i = 0; i < 232; ++i) {
    const auto dist = [&](const Eigen::Vector2d& px) {
      return std::abs(SampsonDistance(t.addendum_conic_ideal, cam.UndistortPixel(px)));
    };
    worst_corner = std::max(worst_corner, dist(t.tip_corners_px[i]));
    worst_land = std::max(worst_land, dist(t.tip_land_ends_px[i]));
    least_flank = std::min(least_flank, dist(t.tip_flank_ends_px[i]));
  }
  EXPECT_LT(worst_corner, 1e-6);
  EXPECT_LT(worst_land, 1e-6);
  // The flank tangent point is (r_a − r_F) ≈ 0.2 mm ≈ 1.7 px inside the addendum circle.
  EXPECT_GT(least_flank, 0.5 * (g.addendum_radius - g.flank_end_radius) * cam.fx() / 810.0);
  // Without a boss, a fronto-parallel gear shows every rounded corner; tilted, most.
  EXPECT_EQ(ComputeGearTruth(cam, spec, GearPose(0, 0, 0, {0, 0, 800}), {}).visible_corners(), 232);
  const int sharp_visible = ComputeGearTruth(cam, RoundedGear(0.0), pose, {}).visible_corners();
  EXPECT_GT(t.visible_corners(), 100);
  EXPECT_LE(std::abs(t.visible_corners() - sharp_visible), 12) << sharp_visible;

  const nlohmann::json j = nlohmann::json::parse(GearTruthJson(
      R"({"format": "circlemetry.camera/1"})", spec, GearRenderOptions{}, {{"f.png", t, {}, ""}}));
  EXPECT_DOUBLE_EQ(j["gear"]["tip_round_mm"].get<double>(), 0.5);
  EXPECT_EQ(j["frames"][0]["tip_land_ends_px"].size(), 232u);
  EXPECT_DOUBLE_EQ(j["frames"][0]["tip_flank_ends_px"][7][1].get<double>(),
                   t.tip_flank_ends_px[7].y());
}

// Exact area of the local profile (shoelace on a dense sampling of every piece), in mm².
double ProfileArea(const GearGeometry& g) {
  const Profile2d p = GearProfile(g);
  double twice = 0;
  for (const auto& piece : p.pieces) {
    for (int k = 0; k < 2000; ++k) {
      const Eigen::Vector2d a = piece(k / 2000.0), b = piece((k + 1) / 2000.0);
      twice += a.x() * b.y() - a.y() * b.x();
    }
  }
  return 0.5 * twice;
}

// A gear.yaml with a tip round renders through ReadGearYaml (as synth_gear does): the rounds
// remove the area the local geometry says, in a fronto-parallel pinhole view (exact scale).
TEST(SynthGearTipRound, GearYamlWithARoundRendersTheRemovedArea) {
  const std::string dir = testing::ScratchDir("synth_gear_tip_round");
  WriteGearYaml(dir + "/gear.yaml", RoundedGear(0.6));
  const GearSpec spec = ReadGearYaml(dir + "/gear.yaml");
  EXPECT_DOUBLE_EQ(spec.tip_round_mm, 0.6);
  const Camera cam(LensModelId::kPinhole, 420, 420, {1600.0, 1600.0, 209.5, 209.5});
  const RigidPose pose = GearPose(0, 0, 0.7, {0, 0, 800});
  GearRenderOptions o;
  const auto dark_area = [&](const GearSpec& s) {
    const cv::Mat ideal = RenderGearIdeal(cam, s, pose, {}, o);
    const double contrast = (o.background_level - o.part_level) * 255.0;
    return cv::sum(o.background_level * 255.0 - ideal)[0] / contrast;
  };
  const auto local_area = [](const GearSpec& s) { return ProfileArea(MakeGearGeometry(s)); };
  const double scale2 = std::pow(1600.0 / 800.0, 2);
  const double removed_px2 = (local_area(RoundedGear(0.0)) - local_area(spec)) * scale2;
  EXPECT_GT(removed_px2, 10.0);
  const double rendered_px2 = dark_area(RoundedGear(0.0)) - dark_area(spec);
  EXPECT_NEAR(rendered_px2, removed_px2, 0.01 * removed_px2);
}

TEST(SynthGearTipRound, BadRoundsAreRejectedNamingTheField) {
  const std::string base = "addendum_diameter_mm: 188.8\nteeth: 116\n";
  const auto message = [&](const std::string& extra) -> std::string {
    try {
      ParseGearYaml(base + extra, "my_gear.yaml");
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message("tip_round_mm: -0.1\n").find("tip_round_mm"), std::string::npos);
  // Larger than the module (1.6 mm).
  EXPECT_NE(message("tip_round_mm: 1.7\n").find("tip_round_mm"), std::string::npos);
  const std::string both = message("tip_round_mm: 0.3\ntip_chamfer_mm: 0.2\n");
  EXPECT_NE(both.find("tip_round_mm"), std::string::npos);
  EXPECT_NE(both.find("my_gear.yaml"), std::string::npos);
  EXPECT_EQ(message("tip_round_mm: 0.3\n"), "");
  EXPECT_DOUBLE_EQ(ParseGearYaml(GearToYaml(RoundedGear(0.3))).tip_round_mm, 0.3);
  // Within the module but wider than the 1.3 mm tip land allows: the rounds would meet.
  try {
    MakeGearGeometry(RoundedGear(1.2));
    ADD_FAILURE() << "a round wider than the tip land was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tip_round_mm"), std::string::npos) << e.what();
  }
}

// ---- The generator's envelope (docs/synth.md): exact geometry by area and radius ---------------

// A gear with wide tip lands (≈ 15 px at 7 px/mm) and no boss: a fronto-parallel pinhole view
// shows exactly its near end face, at a scale of fx / 800 px per mm.
GearSpec EnvelopeGear() {
  GearSpec g;
  g.teeth = 20;
  g.module_mm = 3.0;
  g.addendum_diameter_mm = 66.0;
  g.root_diameter_mm = 52.5;
  return g;
}

Camera EnvelopeCamera() {
  return Camera(LensModelId::kPinhole, 540, 540, {5600.0, 5600.0, 269.3, 270.1});
}
constexpr double kEnvelopeScale = 5600.0 / 800.0;  // px per mm

// Σ(background − image) / contrast: the silhouette's area in px² whatever the PSF (it keeps mass),
// with the two levels as quantised.
double DarknessArea(const cv::Mat& image, const GearRenderOptions& o) {
  const double fs = FullScaleDn(o.imaging.bit_depth);
  const double bg = std::round(o.background_level * fs), part = std::round(o.part_level * fs);
  cv::Mat f;
  image.convertTo(f, CV_64F);
  return cv::sum(bg - f)[0] / (bg - part);
}

std::vector<ImagingOptions> EveryPsf() {
  std::vector<ImagingOptions> v(5);
  v[0].blur_sigma_px = 0.7;
  v[1].blur_sigma_px = 1.5;
  v[2].psf = PsfKind::kDisc;
  v[2].disc_radius_px = 1.2;
  v[3].psf = PsfKind::kDisc;
  v[3].disc_radius_px = 2.6;
  v[4].psf = PsfKind::kMotion;
  v[4].motion_length_px = 5.0;
  v[4].motion_angle_deg = 30.0;
  for (ImagingOptions& o : v) o.bit_depth = 16;
  return v;
}

TEST(SynthGearEnvelope, DarknessSumIsTheExactSilhouetteAreaForEveryPsf) {
  const Camera cam = EnvelopeCamera();
  const RigidPose pose = GearPose(0, 0, 4.3, {0, 0, 800});
  for (FlankShape shape : {FlankShape::kInvolute, FlankShape::kStraight}) {
    const double exact =
        ProfileArea(MakeGearGeometry(EnvelopeGear(), shape)) * kEnvelopeScale * kEnvelopeScale;
    for (const ImagingOptions& imaging : EveryPsf()) {
      GearRenderOptions o;
      o.imaging = imaging;
      o.flank_shape = shape;
      const GearFrame f = RenderGearFrame(cam, EnvelopeGear(), pose, {}, o);
      // 16-bit rounding and the rasteriser's y sampling: ~1e-6 of the area.
      EXPECT_NEAR(DarknessArea(f.image, o), exact, 2e-5 * exact)
          << PsfKindName(imaging.psf) << " " << FlankShapeName(shape);
    }
  }
}

// Bilinear sample of a CV_16U image.
double Bilinear(const cv::Mat& img, const Eigen::Vector2d& p) {
  const int x = static_cast<int>(std::floor(p.x())), y = static_cast<int>(std::floor(p.y()));
  const double fx = p.x() - x, fy = p.y() - y;
  auto at = [&](int yy, int xx) { return static_cast<double>(img.at<uint16_t>(yy, xx)); };
  return (1 - fy) * ((1 - fx) * at(y, x) + fx * at(y, x + 1)) +
         fy * ((1 - fx) * at(y + 1, x) + fx * at(y + 1, x + 1));
}

// The tip circle's radius from the 50 % crossings on rays through the tooth-tip centres: the
// addendum circle's image for a symmetric PSF (the curvature shift σ²/2ρ is < 0.005 px here).
TEST(SynthGearEnvelope, HalfCrossingsThroughTipCentresLieOnTheAddendumImage) {
  const Camera cam = EnvelopeCamera();
  const double phase_deg = 4.3;
  const RigidPose pose = GearPose(0, 0, phase_deg, {0, 0, 800});
  const GearGeometry g = MakeGearGeometry(EnvelopeGear());
  const double r_image = g.addendum_radius * kEnvelopeScale;
  const Eigen::Vector2d centre(269.3, 270.1);
  for (const ImagingOptions& imaging : EveryPsf()) {
    if (imaging.psf == PsfKind::kMotion) continue;  // not isotropic: no single radius
    GearRenderOptions o;
    o.imaging = imaging;
    const GearFrame f = RenderGearFrame(cam, EnvelopeGear(), pose, {}, o);
    const double fs = FullScaleDn(16);
    const double half = 0.5 * (o.background_level + o.part_level) * fs;
    double worst = 0, mean = 0;
    for (int k = 0; k < g.teeth; ++k) {
      const double a = k * g.PitchAngle() + phase_deg * M_PI / 180;
      const Eigen::Vector2d dir(std::cos(a), std::sin(a));
      // Walk outwards in 0.01 px steps from 6 px inside; the first upward crossing of half.
      double prev = Bilinear(f.image, centre + (r_image - 6.0) * dir), found = 0;
      for (int i = 1; i <= 1200 && found == 0; ++i) {
        const double r = r_image - 6.0 + 0.01 * i;
        const double v = Bilinear(f.image, centre + r * dir);
        if (prev < half && v >= half) found = r - 0.01 * (v - half) / (v - prev);
        prev = v;
      }
      ASSERT_GT(found, 0.0) << "tooth " << k;
      worst = std::max(worst, std::abs(found - r_image));
      mean += (found - r_image) / g.teeth;
    }
    // A symmetric PSF of variance v per axis moves the 50 % contour of a circle of radius ρ
    // inwards by v/(2ρ) (0.001-0.005 px here); v is the kernel's own second moment.
    const cv::Mat k = PsfKernel(imaging);
    double v = 0;
    for (int i = 0; i < k.rows; ++i) {
      for (int j = 0; j < k.cols; ++j) v += k.at<float>(i, j) * std::pow(j - k.cols / 2, 2);
    }
    const double expected = -v / (2 * r_image);
    // The mean over the teeth: a uniform dilation of 0.003 px would show. Single rays carry the
    // bilinear interpolation's error on a steep edge (it depends on the ray's sub-pixel phase).
    EXPECT_NEAR(mean, expected, 0.003) << PsfKindName(imaging.psf) << " R/σ "
                                       << imaging.disc_radius_px << "/" << imaging.blur_sigma_px;
    EXPECT_LT(worst, 0.06) << PsfKindName(imaging.psf);
  }
}

TEST(SynthGearEnvelope, StraightFlanksShareTheInvoluteTipCornersAndRootPoints) {
  const GearGeometry inv = MakeGearGeometry(EnvelopeGear());
  const GearGeometry str = MakeGearGeometry(EnvelopeGear(), FlankShape::kStraight);
  const auto ci = TipCornersLocal(inv), cs = TipCornersLocal(str);
  ASSERT_EQ(ci.size(), cs.size());
  for (size_t i = 0; i < ci.size(); ++i) EXPECT_LT((ci[i] - cs[i]).norm(), 1e-12);
  EXPECT_NEAR(str.FlankHalfAngle(str.root_radius), inv.ToothHalfAngle(inv.root_radius), 1e-12);
  EXPECT_NEAR(str.FlankHalfAngle(str.addendum_radius), inv.sharp_tip_half_angle, 1e-12);
  // In between, the straight flank is a chord of the convex involute: collinear with its ends,
  // inside the involute tooth.
  const auto upper = [](const GearGeometry& g, double r) {
    return Eigen::Vector2d(r * std::cos(g.FlankHalfAngle(r)), r * std::sin(g.FlankHalfAngle(r)));
  };
  const Eigen::Vector2d a = upper(str, str.root_radius), b = upper(str, str.addendum_radius);
  double deepest = 0;
  for (double t : {0.2, 0.5, 0.8}) {
    const double r = str.root_radius + t * (str.addendum_radius - str.root_radius);
    const Eigen::Vector2d p = upper(str, r);
    EXPECT_NEAR(p.norm(), r, 1e-9);
    const Eigen::Vector2d d = (b - a).normalized();
    EXPECT_LT(std::abs(d.x() * (p - a).y() - d.y() * (p - a).x()), 1e-9);
    EXPECT_LT(str.FlankHalfAngle(r), inv.ToothHalfAngle(r));
    deepest = std::max(deepest, (inv.ToothHalfAngle(r) - str.FlankHalfAngle(r)) * r);
  }
  EXPECT_GT(deepest, 0.02);  // mm: a different tooth, ≥ 0.14 px at 7 px/mm
  // The truth's corners are the same image points.
  const Camera cam = EnvelopeCamera();
  const RigidPose pose = GearPose(6, 40, 2, {0.5, -0.3, 805});
  GearRenderOptions o;
  o.flank_shape = FlankShape::kStraight;
  const GearFrameTruth ts = ComputeGearTruth(cam, EnvelopeGear(), pose, {}, o);
  const GearFrameTruth ti = ComputeGearTruth(cam, EnvelopeGear(), pose, {});
  for (size_t i = 0; i < ti.tip_corners_px.size(); ++i) {
    EXPECT_LT((ts.tip_corners_px[i] - ti.tip_corners_px[i]).norm(), 1e-9);
  }
  // The same corners are visible up to the flank probes (3 px down the flank, which differ).
  EXPECT_GT(ti.visible_corners(), 10);
  EXPECT_LE(std::abs(ts.visible_corners() - ti.visible_corners()), 2);
}

// ψ(r) = π/(2z) + 2x·tan α / z + inv α − inv α_r: at a fixed module and fixed addendum and root
// circles, a profile shift x turns each flank by 2x·tan α / z, which widens the tip land by that
// much a side and adds 2x·tan α·(r_a² − r_f²) of area.
TEST(SynthGearEnvelope, ProfileShiftWidensTheTipLandAsPsiPredicts) {
  const double x = 0.3, alpha = 20.0 * M_PI / 180;
  GearSpec shifted = EnvelopeGear();
  shifted.profile_shift = x;
  const GearGeometry g0 = MakeGearGeometry(EnvelopeGear()), g1 = MakeGearGeometry(shifted);
  const double turn = 2 * x * std::tan(alpha) / 20;
  EXPECT_NEAR(g1.sharp_tip_half_angle - g0.sharp_tip_half_angle, turn, 1e-12);
  const auto c0 = TipCornersLocal(g0), c1 = TipCornersLocal(g1);
  for (size_t i : {0u, 1u, 17u}) {
    EXPECT_NEAR(c1[i].norm(), 33.0, 1e-12);  // still on the addendum circle
    const double side = i % 2 ? 1.0 : -1.0;
    const double a0 = std::atan2(c0[i].y(), c0[i].x()), a1 = std::atan2(c1[i].y(), c1[i].x());
    EXPECT_NEAR(std::remainder(a1 - a0, 2 * M_PI), side * turn, 1e-12);
  }
  const Camera cam = EnvelopeCamera();
  const RigidPose pose = GearPose(0, 0, 4.3, {0, 0, 800});
  GearRenderOptions o;
  o.imaging.bit_depth = 16;
  const double s2 = kEnvelopeScale * kEnvelopeScale;
  const double predicted = 2 * x * std::tan(alpha) * (33.0 * 33.0 - 26.25 * 26.25) * s2;
  const double rendered = DarknessArea(RenderGearFrame(cam, shifted, pose, {}, o).image, o) -
                          DarknessArea(RenderGearFrame(cam, EnvelopeGear(), pose, {}, o).image, o);
  EXPECT_GT(predicted, 1000.0);
  EXPECT_NEAR(rendered, predicted, 2e-4 * predicted);
  // The land's chord in the image: 2·r_a·sin ψ_a at 7 px/mm.
  const GearFrameTruth t = ComputeGearTruth(cam, shifted, pose, {});
  EXPECT_NEAR((t.tip_corners_px[1] - t.tip_corners_px[0]).norm(),
              2 * 33.0 * std::sin(g1.sharp_tip_half_angle) * kEnvelopeScale, 1e-9);
}

TEST(SynthGearEnvelope, FixturesHideTheCornersUnderThemInTheTruthAndImage) {
  const Camera cam = EnvelopeCamera();
  const RigidPose pose = GearPose(0, 0, 4.3, {0, 0, 800});
  GearRenderOptions o;
  o.imaging.bit_depth = 16;
  o.fixtures = FixtureBands(cam.width(), cam.height(), 60.0, 0.02);  // cut the top and bottom teeth
  const GearFrameTruth plain = ComputeGearTruth(cam, EnvelopeGear(), pose, {});
  const GearFrame f = RenderGearFrame(cam, EnvelopeGear(), pose, {}, o);
  ASSERT_EQ(plain.visible_corners(), 40);
  int hidden = 0;
  for (size_t i = 0; i < f.truth.tip_corners_px.size(); ++i) {
    const double y = f.truth.tip_corners_px[i].y();
    const double to_band = std::min(y - 59.5, cam.height() - 60.5 - y);  // < 0: under a band
    if (to_band <= o.visibility_margin_px) {
      EXPECT_FALSE(f.truth.tip_corner_visible[i]) << "corner " << i << " under a band";
    }
    // Beyond the margin and the 3 px edge probes, a band does not hide a corner.
    if (to_band > o.visibility_margin_px + 3.5) EXPECT_TRUE(f.truth.tip_corner_visible[i]) << i;
    hidden += !f.truth.tip_corner_visible[i];
  }
  EXPECT_GE(hidden, 4);
  EXPECT_LE(hidden, 16);
  // In the image the band is flat at its own level, also where it covers teeth.
  const double level = std::round(0.02 * 65535);
  const cv::Mat top = f.image(cv::Rect(0, 0, cam.width(), 57));
  double lo = 0, hi = 0;
  cv::minMaxLoc(top, &lo, &hi);
  EXPECT_EQ(lo, level);
  EXPECT_EQ(hi, level);
  // A surround that does not touch the gear hides nothing.
  GearRenderOptions s;
  s.fixtures = FrameSurround(cam.width(), cam.height(), 20.0, 0.02);
  EXPECT_EQ(ComputeGearTruth(cam, EnvelopeGear(), pose, {}, s).visible_corners(), 40);
}

TEST(SynthGearEnvelope, IlluminationAndGlintsRenderWhereTheySayAndAreRecorded) {
  const Camera cam = EnvelopeCamera();
  const RigidPose pose = GearPose(0, 0, 4.3, {0, 0, 800});
  GearRenderOptions o;
  o.imaging.bit_depth = 16;
  o.backlight_ramp = 0.2;  // along +x
  o.glints.fraction = 0.5;
  o.glints.level = 0.8;
  o.glints.radius_px = 2.0;
  const GearFrame f = RenderGearFrame(cam, EnvelopeGear(), pose, {}, o, 3);
  const double bg = 0.85 * 65535;
  // The ramp: −10 % at the left edge's pixel centre, +10 % at the right's, linear in between
  // (checked beyond the kernel radius from the border, where replication bends it).
  for (int x : {6, 20, 520, 533}) {
    EXPECT_NEAR(f.image.at<uint16_t>(270, x), (1.0 + 0.1 * (x - 269.5) / 269.5) * bg, 1.0) << x;
  }
  EXPECT_NEAR(f.image.at<uint16_t>(3, 269), bg, 0.05 * 0.2 * bg);
  // The part is not lit by the backlight: its level does not ramp.
  EXPECT_NEAR(f.image.at<uint16_t>(270, 200), std::round(0.06 * 65535), 1.0);
  // Glints on about half the teeth, bright at their centres, and nowhere else on the tip lands.
  ASSERT_GE(f.truth.glint_teeth.size(), 4u);
  ASSERT_LE(f.truth.glint_teeth.size(), 16u);
  const GearGeometry g = MakeGearGeometry(EnvelopeGear());
  const double r_glint = g.addendum_radius * kEnvelopeScale - 3.0;  // inset 1 + radius 2
  for (int k = 0; k < g.teeth; ++k) {
    const double a = k * g.PitchAngle() + 4.3 * M_PI / 180;
    const Eigen::Vector2d p =
        Eigen::Vector2d(269.3, 270.1) + r_glint * Eigen::Vector2d(std::cos(a), std::sin(a));
    const double v = Bilinear(f.image, p);
    const bool has = std::count(f.truth.glint_teeth.begin(), f.truth.glint_teeth.end(), k) > 0;
    if (has) {
      EXPECT_GT(v, 0.5 * 65535) << "tooth " << k;
    } else {
      EXPECT_LT(v, 0.07 * 65535) << "tooth " << k;
    }
  }
  // Another frame index draws other teeth.
  EXPECT_NE(GlintTeeth(f.truth, o, 4), f.truth.glint_teeth);
  // Vignetting: the corners lose their fraction.
  GearRenderOptions v;
  v.imaging.bit_depth = 16;
  v.vignetting = 0.3;
  const cv::Mat vi = RenderGearIdeal(cam, EnvelopeGear(), pose, {}, v);
  EXPECT_NEAR(vi.at<float>(0, 0), 0.7 * bg, 1e-3 * bg);
  // Every option is in the truth's render block.
  o.imaging.psf = PsfKind::kMotion;
  o.imaging.container_bits = 16;
  o.imaging.align = BitAlign::kLeft;
  o.imaging.bit_depth = 12;
  o.flank_shape = FlankShape::kStraight;
  o.fixtures = FixtureBands(540, 540, 30, 0.01);
  const nlohmann::json j = nlohmann::json::parse(GearTruthJson(
      R"({"format": "circlemetry.camera/1"})", EnvelopeGear(), o, {{"f.png", f.truth, {}, ""}}));
  const auto& r = j["render"];
  EXPECT_EQ(r["psf"], "motion");
  EXPECT_EQ(r["bit_depth"], 12);
  EXPECT_EQ(r["container_bits"], 16);
  EXPECT_EQ(r["align"], "left");
  EXPECT_EQ(r["flank_shape"], "straight");
  EXPECT_DOUBLE_EQ(r["backlight_ramp"].get<double>(), 0.2);
  EXPECT_DOUBLE_EQ(r["glints"]["level"].get<double>(), 0.8);
  EXPECT_EQ(r["fixtures"].size(), 2u);
  EXPECT_DOUBLE_EQ(r["fixtures"][1]["y0"].get<double>(), 540 - 0.5 - 30);
  EXPECT_EQ(r["file_format"], "png");
  EXPECT_EQ(j["frames"][0]["glint_teeth"].size(), f.truth.glint_teeth.size());
  EXPECT_DOUBLE_EQ(j["gear"]["profile_shift"].get<double>(), 0.0);
  // JPEG needs 8-bit output.
  o.file_format = "jpeg";
  EXPECT_THROW(o.Validate(), InputError);
}

}  // namespace
}  // namespace circlemetry::synth
