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
  const auto local_area = [](const GearSpec& s) {
    Profile2d p = GearProfile(MakeGearGeometry(s));
    double twice = 0;
    for (const auto& piece : p.pieces) {
      for (int k = 0; k < 2000; ++k) {
        const Eigen::Vector2d a = piece(k / 2000.0), b = piece((k + 1) / 2000.0);
        twice += a.x() * b.y() - a.y() * b.x();
      }
    }
    return 0.5 * twice;
  };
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

}  // namespace
}  // namespace circlemetry::synth
