// Addendum detection and gear measurement on synthetic backlit gear frames (synth/gear_scene.h)
// with exact truth, at 1/4 of the paper's camera (2304×1750) with a smaller gear closer to it, so
// the teeth are as large in pixels as in the paper's setup while the frames stay small.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/metrology/addendum_detector.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/gear_report.h"
#include "circlemetry/metrology/tracker_link.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"
#include "test_support.h"

namespace circlemetry {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

GearSpec TestGear() {
  GearSpec g;
  g.addendum_diameter_mm = 60.0;
  g.teeth = 24;
  g.face_width_mm = 10.0;
  return g;
}

Camera TestCamera() { return synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter); }

synth::GearFrame Render(double tilt_deg, double hide_fraction, uint64_t seed) {
  synth::GearRenderOptions o;
  o.imaging.blur_sigma_px = 0.7;
  o.imaging.read_noise_dn = 2.0;
  o.imaging.seed = seed;
  synth::GearOccluder occ;
  occ.fraction = hide_fraction;
  occ.start_deg = 40.0;
  const synth::RigidPose pose =
      synth::GearPose(tilt_deg, 30.0 + 50.0 * seed, 7.0 * seed, Eigen::Vector3d(1.5, -2.0, 275.0));
  return synth::RenderGearFrame(TestCamera(), TestGear(), pose, occ, o, static_cast<int>(seed));
}

const synth::GearFrame& Frame5deg() {
  static const synth::GearFrame f = Render(5.0, 0.0, 1);
  return f;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) / kDeg;
}

// Distance from each detected corner to the nearest visible true corner.
std::vector<double> CornerErrors(const std::vector<Eigen::Vector2d>& corners,
                                 const synth::GearFrameTruth& truth) {
  std::vector<double> e;
  for (const auto& c : corners) {
    double best = 1e9;
    for (size_t k = 0; k < truth.tip_corners_px.size(); ++k)
      if (truth.tip_corner_visible[k]) best = std::min(best, (truth.tip_corners_px[k] - c).norm());
    e.push_back(best);
  }
  std::sort(e.begin(), e.end());
  return e;
}

// Options no measurement can use are refused before any work, naming the field.
TEST(GearMeasurementOptions, ValidateNamesTheField) {
  auto message = [](const std::function<void(GearMeasurementOptions&)>& set) -> std::string {
    GearMeasurementOptions o;
    set(o);
    try {
      o.Validate();
    } catch (const InputError& e) {
      return e.what();
    }
    return "valid";
  };
  EXPECT_EQ(message([](GearMeasurementOptions&) {}), "valid");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.min_corners = 4; }),
            "gear measurement options: min_corners must be at least 6 (a conic needs 5)");
  EXPECT_NE(message([](GearMeasurementOptions& o) {
              o.min_inlier_fraction = 1.5;
            }).find("min_inlier_fraction must be in [0"),
            std::string::npos);
  EXPECT_NE(message([](GearMeasurementOptions& o) {
              o.max_distance_mm = 50;
            }).find("min_distance_mm .. max_distance_mm"),
            std::string::npos);
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.prior_normal = Eigen::Vector3d::Zero(); }),
            "gear measurement options: prior_normal must be a finite, non-zero vector");
  EXPECT_NE(
      message([](GearMeasurementOptions& o) { o.max_resampling = 0.5; }).find("max_resampling"),
      std::string::npos);
  // The detector's own options are checked with them.
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.detector.decimation = 40; }),
            "addendum detector options: decimation must be in [0, 16]");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.detector.threads = -2; }),
            "addendum detector options: threads must be in [0, 1024]");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.detector.sector_length_px = 0; }),
            "addendum detector options: sector_length_px must be a positive number");
  // … and every options struct inside them, each naming itself and the field.
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.detector.css.sigma_low = 5.0; }),
            "CSS options: sigma_low must not exceed sigma_high");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.detector.edge.band_half_width_px = 0; }),
            "edge intersection options: band_half_width_px must be a positive number, got 0");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.detector.quadratic.block_size = 4; }),
            "quadratic refinement options: block_size must be odd");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.detector.trace.min_length = 1; }),
            "edge trace options: min_length must be at least 2, got 1");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.robust.max_leverage = 2.0; }),
            "robust ellipse options: max_leverage must be in [0, 1], got 2");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.root_circle.min_points = 3; }),
            "root circle cue options: min_points must be at least 6, got 3");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.root_circle.robust.lmeds_trials = 0; }),
            "robust ellipse options: lmeds_trials must be at least 1, got 0");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.integrity.max_uncovered_arc_deg = 400; }),
            "gear integrity options: max_uncovered_arc_deg must be in [0, 360], got 400");
  EXPECT_EQ(message([](GearMeasurementOptions& o) { o.tooth_tip.max_iterations = 0; }),
            "tooth-tip fit options: max_iterations must be at least 1, got 0");
}

TEST(AddendumDetector, CoarseLocalisationFindsTheTipEllipse) {
  const auto& f = Frame5deg();
  const CoarseGearLocation loc = LocateGearCoarse(f.image, TestGear());
  ASSERT_TRUE(loc.ok()) << loc.message;
  EXPECT_TRUE(loc.dark_gear);
  const EllipseParams& truth = f.truth.addendum_ellipse_ideal;
  EXPECT_LT((loc.tip.center() - truth.center()).norm(), 4.0);
  EXPECT_NEAR(loc.tip.a, truth.a, 0.01 * truth.a);
  EXPECT_NEAR(loc.tip.b, truth.b, 0.01 * truth.a);
}

TEST(AddendumDetector, FindsTwoSubpixelCornersPerVisibleTooth) {
  const auto& f = Frame5deg();
  const AddendumDetection det = DetectAddendumCorners(f.image, TestGear());
  ASSERT_TRUE(det.ok()) << det.message;
  const int visible = f.truth.visible_corners();
  ASSERT_GE(visible, 30);
  std::vector<Eigen::Vector2d> pos;
  for (const auto& c : det.corners) pos.push_back(c.position);
  const std::vector<double> e = CornerErrors(pos, f.truth);
  // Corners of the near end face: nearly all found, all accurate. The rest are silhouette
  // corners of the swept lateral faces (the 3-D part at 5° tilt), for the robust fit to reject.
  int on_near_face = 0;
  for (double d : e) {
    if (d < 1.0) {
      ++on_near_face;
      EXPECT_LT(d, 0.15);
    }
  }
  EXPECT_GE(on_near_face, visible * 9 / 10);
  EXPECT_LE(static_cast<int>(det.corners.size()) - on_near_face, visible / 4);
  EXPECT_LT(e[e.size() / 2], 0.05);  // median
}

// The corners found from profiles across the teeth are as many and as close to the truth as the
// CSS search's, with no more strays; behind an occluder, where the profiles find no teeth, the
// CSS search runs on those sectors and finds what it finds alone.
TEST(AddendumDetector, ProfileSearchFindsTheCssCornersAndFallsBackWhereTeethAreHidden) {
  for (const double hide : {0.0, 0.4}) {
    const synth::GearFrame f = hide > 0 ? Render(5.0, hide, 2) : Frame5deg();
    AddendumDetectorOptions css, profiles;
    profiles.corner_search = CornerSearch::kProfiles;
    const AddendumDetection a = DetectAddendumCorners(f.image, TestGear(), css);
    const AddendumDetection b = DetectAddendumCorners(f.image, TestGear(), profiles);
    ASSERT_TRUE(a.ok()) << a.message;
    ASSERT_TRUE(b.ok()) << b.message;
    const int visible = f.truth.visible_corners();
    std::vector<Eigen::Vector2d> pa, pb;
    for (const auto& c : a.corners) pa.push_back(c.position);
    for (const auto& c : b.corners) pb.push_back(c.position);
    const std::vector<double> ea = CornerErrors(pa, f.truth), eb = CornerErrors(pb, f.truth);
    const auto near_face = [](const std::vector<double>& e) {
      return static_cast<int>(std::count_if(e.begin(), e.end(), [](double d) { return d < 1.0; }));
    };
    std::printf(
        "hidden %.0f %%: %d visible corners; CSS %d on the near face of %zu, profiles %d of %zu "
        "(CSS on %d of %d sectors); median error %.4f / %.4f px\n",
        100 * hide, visible, near_face(ea), pa.size(), near_face(eb), pb.size(),
        b.sectors_processed, b.sectors, ea[ea.size() / 2], eb[eb.size() / 2]);
    EXPECT_GE(near_face(eb), near_face(ea) - 1) << "hidden " << hide;
    EXPECT_LE(static_cast<int>(pb.size()) - near_face(eb),
              static_cast<int>(pa.size()) - near_face(ea) + 1)
        << "hidden " << hide;
    for (double d : eb) {
      if (d < 1.0) {
        EXPECT_LT(d, 0.15) << "hidden " << hide;
      }
    }
    // The CSS search ran only where the profiles left teeth out: on a minority of the sectors
    // of the whole outline (the 3-D part hides 9 corners at 5°), and behind the occluder.
    EXPECT_EQ(a.sectors_processed, a.sectors);
    if (hide == 0.0) {
      EXPECT_LT(b.sectors_processed, a.sectors / 2);
    } else {
      EXPECT_GT(b.sectors_processed, 0);
    }
    // The edge fit from another start: as close to the truth (its band follows the start).
    EXPECT_LT(eb[eb.size() / 2], 1.2 * ea[ea.size() / 2] + 0.005) << "hidden " << hide;
  }
}

TEST(AddendumDetector, PaperQuadraticStepIsBiasedIntoTheCorner) {
  const auto& f = Frame5deg();
  AddendumDetectorOptions o;
  o.subpixel = SubpixelMethod::kQuadratic;
  const AddendumDetection det = DetectAddendumCorners(f.image, TestGear(), o);
  ASSERT_TRUE(det.ok()) << det.message;
  std::vector<Eigen::Vector2d> pos;
  for (const auto& c : det.corners) pos.push_back(c.position);
  const std::vector<double> e = CornerErrors(pos, f.truth);
  EXPECT_GT(e[e.size() / 2], 0.5);
}

TEST(FitEllipseRobust, IgnoresAQuarterOfGrossOutliers) {
  std::vector<Eigen::Vector2d> pts;
  const EllipseParams truth{1200.0, 900.0, 700.0, 650.0, 0.3};
  for (int i = 0; i < 120; ++i) {
    const double t = 2 * 3.14159265358979 * i / 120;
    const double x = truth.a * std::cos(t), y = truth.b * std::sin(t);
    Eigen::Vector2d p(truth.cx + std::cos(truth.angle_rad) * x - std::sin(truth.angle_rad) * y,
                      truth.cy + std::sin(truth.angle_rad) * x + std::cos(truth.angle_rad) * y);
    if (i % 4 == 1) p += (p - truth.center()).normalized() * (3.0 + i % 7);  // outliers outside
    pts.push_back(p);
  }
  const RobustEllipseResult r = FitEllipseRobust(pts);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.num_inliers, 90);
  EXPECT_LT((r.ellipse.center() - truth.center()).norm(), 1e-6);
  EXPECT_NEAR(r.ellipse.a, truth.a, 1e-6);
  for (int i = 0; i < 120; ++i) EXPECT_EQ(r.inlier[i], i % 4 != 1) << i;
}

TEST(FitEllipseRobust, ALonePointAcrossAGapIsNotReliedOn) {
  // 70 points on 150° of arc with 0.02 px noise and one point in the middle of the 210° gap,
  // 0.7 px off (a pseudo-corner at an occluder's edge): kept, it would decide the conic there
  // with a small residual of its own.
  const EllipseParams truth{1200.0, 900.0, 700.0, 650.0, 0.3};
  auto at = [&](double t) {
    const double x = truth.a * std::cos(t), y = truth.b * std::sin(t);
    return Eigen::Vector2d(
        truth.cx + std::cos(truth.angle_rad) * x - std::sin(truth.angle_rad) * y,
        truth.cy + std::sin(truth.angle_rad) * x + std::cos(truth.angle_rad) * y);
  };
  std::vector<Eigen::Vector2d> pts;
  uint64_t state = 7;
  for (int i = 0; i < 70; ++i) {
    const Eigen::Vector2d p = at(kDeg * (-75.0 + 150.0 * i / 69));
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    const double noise = 0.04 * (static_cast<double>(state >> 11) / 9007199254740992.0 - 0.5);
    pts.push_back(p + noise * (p - truth.center()).normalized());
  }
  const Eigen::Vector2d lone = at(kDeg * 180.0);
  pts.push_back(lone + 0.7 * (lone - truth.center()).normalized());
  // Leverages sum to the five ellipse parameters; the lone point's is near 1.
  const std::vector<double> h = EllipseFitLeverages(truth, pts);
  double sum = 0;
  for (double v : h) sum += v;
  EXPECT_NEAR(sum, 5.0, 1e-3);
  EXPECT_GT(h.back(), 0.9);
  const RobustEllipseResult r = FitEllipseRobust(pts);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_FALSE(r.inlier.back());
  EXPECT_EQ(r.num_inliers, 70);
  EXPECT_LT((r.ellipse.center() - truth.center()).norm(), 0.5);  // 150° of arc, 0.02 px noise
}

TEST(GearMeasurement, CentreAndAxisMatchTheTruthAndBeatTheEllipseCentre) {
  const auto& f = Frame5deg();
  GearMeasurementOptions o;
  // A fixture prior 1.5° off resolves the two-fold normal ambiguity (candidates ~10° apart).
  o.prior_normal = Eigen::AngleAxisd(1.5 * kDeg, Eigen::Vector3d::UnitX()) * f.truth.normal;
  const GearMeasurement m = MeasureGear(f.image, TestCamera(), TestGear(), o);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_FALSE(m.ambiguous);
  const double centre_err = (m.center_mm - f.truth.center_mm).norm();
  EXPECT_LT(centre_err, 0.01);
  EXPECT_LT(AngleDeg(m.normal, f.truth.normal), 0.03);
  EXPECT_GT(m.normal.z(), 0.0);
  EXPECT_LT((m.center_px - f.truth.center_px).norm(), 0.05);
  // The naive centre (ray through the ellipse centre) is off by the eccentricity.
  EXPECT_GT((NaiveEllipseCenterMm(m, TestCamera()) - f.truth.center_mm).norm(), 10 * centre_err);
  // The reported σ is of the size of the actual error (no more than 10× off either way).
  const double sigma = std::sqrt(m.covariance.center_cov_mm2.trace());
  EXPECT_GT(sigma, 0.0);
  EXPECT_LT(sigma, 0.05);
  EXPECT_NEAR(m.teeth_coherence, 1.0, 0.5);
  // The JSON line carries the contract fields.
  const auto j = nlohmann::json::parse(GearMeasurementJsonLine("f.png", m));
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_TRUE(j["error"].is_null());
  EXPECT_NEAR(j["center_mm"][2].get<double>(), m.center_mm.z(), 1e-9);
  EXPECT_GT(j["normal"][2].get<double>(), 0.0);
  EXPECT_EQ(j["corners_used"].get<int>(), m.corners_used);
  for (const char* k : {"cx", "cy", "a", "b", "angle_deg"}) EXPECT_TRUE(j["ellipse"].contains(k));
}

TEST(GearMeasurement, WorksWithFortyPercentOfTheTeethHidden) {
  const synth::GearFrame f = Render(4.0, 0.4, 2);
  ASSERT_LT(f.truth.visible_corners(), 0.65 * 2 * TestGear().teeth);
  GearMeasurementOptions o;
  o.prior_normal = f.truth.normal;
  const GearMeasurement m = MeasureGear(f.image, TestCamera(), TestGear(), o);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_LT((m.center_mm - f.truth.center_mm).norm(), 0.03);
  EXPECT_LT(AngleDeg(m.normal, f.truth.normal), 0.1);
}

TEST(GearMeasurement, ChamferedTipsStillGiveTheAddendumCircle) {
  // The edge fits start beyond the chamfer, so the refined corner is the sharp corner of tip land
  // and flank, which lies on the addendum circle (not the chamfer's ends).
  GearSpec gear = TestGear();
  gear.tip_chamfer_mm = 0.25;
  synth::GearRenderOptions o;
  o.imaging.blur_sigma_px = 0.7;
  o.imaging.read_noise_dn = 2.0;
  o.imaging.seed = 5;
  const synth::RigidPose pose = synth::GearPose(3.0, 100.0, 3.0, Eigen::Vector3d(-1, 1, 275.0));
  const synth::GearFrame f = synth::RenderGearFrame(TestCamera(), gear, pose, {}, o, 5);
  GearMeasurementOptions mo;
  mo.prior_normal = f.truth.normal;
  const GearMeasurement m = MeasureGear(f.image, TestCamera(), gear, mo);
  ASSERT_TRUE(m.ok()) << m.message;
  EXPECT_GE(m.corners_used, 40);
  EXPECT_LT((m.center_mm - f.truth.center_mm).norm(), 0.02);
  EXPECT_LT(AngleDeg(m.normal, f.truth.normal), 0.05);
}

TEST(GearMeasurement, BadInputGivesAClearErrorNotAWrongPose) {
  const auto& f = Frame5deg();
  const Camera camera = TestCamera();
  // No gear: a flat, noisy frame.
  cv::Mat empty(f.image.size(), CV_8UC1, cv::Scalar(200));
  cv::randn(empty, 200, 2);
  GearMeasurement m = MeasureGear(empty, camera, TestGear());
  EXPECT_FALSE(m.ok());
  EXPECT_NE(m.message.find("no gear"), std::string::npos) << m.message;
  // Wrong tooth count.
  GearSpec wrong_teeth = TestGear();
  wrong_teeth.teeth = 31;
  m = MeasureGear(f.image, camera, wrong_teeth);
  EXPECT_FALSE(m.ok());
  EXPECT_NE(m.message.find("does not match"), std::string::npos) << m.message;
  // Wrong diameter: the gear would be 20× farther than it can be.
  GearSpec wrong_diameter = TestGear();
  wrong_diameter.addendum_diameter_mm *= 20;
  wrong_diameter.module_mm = TestGear().EffectiveModule() * 20;
  m = MeasureGear(f.image, camera, wrong_diameter);
  EXPECT_FALSE(m.ok());
  EXPECT_NE(m.message.find("diameter"), std::string::npos) << m.message;
  // A camera for another image size.
  const Camera full = synth::PresetCamera(synth::CameraPreset::kPaperMild);
  EXPECT_THROW(MeasureGear(f.image, full, TestGear()), InputError);
  // A truncated frame (a corrupt file decodes to nothing or to a partial image).
  cv::Mat half = f.image.rowRange(0, f.image.rows / 2).clone();
  EXPECT_THROW(MeasureGear(half, camera, TestGear()), InputError);
}

TEST(MeasureGearCli, WritesOneLinePerFrameAndReportsFailures) {
  const std::string exe = std::string(CIRCLEMETRY_BINARY_DIR) + "/bin/measure_gear";
  if (!std::filesystem::exists(exe)) GTEST_SKIP() << exe << " not built";
  const std::string dir = testing::ScratchDir("measure_gear_cli");
  const auto& f = Frame5deg();
  ASSERT_TRUE(cv::imwrite(dir + "/a_good.png", f.image));
  { std::ofstream(dir + "/b_corrupt.png") << "not a png"; }
  CameraFile cam;
  cam.camera = TestCamera();
  WriteCameraJson(dir + "/camera.json", cam);
  WriteGearYaml(dir + "/gear.yaml", TestGear());
  const std::string cmd = exe + " -q --camera " + dir + "/camera.json --gear " + dir +
                          "/gear.yaml --out " + dir + "/results.jsonl --overlay " + dir +
                          "/overlay " + dir + "/a_good.png " + dir + "/b_corrupt.png";
  const int rc = std::system(cmd.c_str());
  ASSERT_TRUE(WIFEXITED(rc));
  EXPECT_EQ(WEXITSTATUS(rc), 1);  // one frame failed
  std::ifstream in(dir + "/results.jsonl");
  std::string l1, l2, l3;
  ASSERT_TRUE(std::getline(in, l1));
  ASSERT_TRUE(std::getline(in, l2));
  EXPECT_FALSE(std::getline(in, l3));
  const auto j1 = nlohmann::json::parse(l1), j2 = nlohmann::json::parse(l2);
  EXPECT_TRUE(j1["ok"].get<bool>()) << l1;
  EXPECT_LT((Eigen::Vector3d(j1["center_mm"][0], j1["center_mm"][1], j1["center_mm"][2]) -
             f.truth.center_mm)
                .norm(),
            2.5);  // no prior: either candidate centre
  EXPECT_FALSE(j2["ok"].get<bool>());
  EXPECT_NE(j2["error"].get<std::string>().find("b_corrupt.png"), std::string::npos) << l2;
  EXPECT_TRUE(std::filesystem::exists(dir + "/overlay/a_good_overlay.png"));

  // With a tracker link, the same measurement in the tracker frame.
  TrackerLink link;
  link.tracker_from_camera.R =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  link.tracker_from_camera.t = Eigen::Vector3d(100, -50, 2000);
  WriteLinkJson(dir + "/link.json", link);
  const std::string cmd2 = exe + " -q --camera " + dir + "/camera.json --gear " + dir +
                           "/gear.yaml --link " + dir + "/link.json --out " + dir +
                           "/linked.jsonl " + dir + "/a_good.png";
  const int rc2 = std::system(cmd2.c_str());
  ASSERT_TRUE(WIFEXITED(rc2));
  EXPECT_EQ(WEXITSTATUS(rc2), 0);
  std::ifstream in2(dir + "/linked.jsonl");
  std::string l;
  ASSERT_TRUE(std::getline(in2, l));
  const auto j = nlohmann::json::parse(l);
  const Eigen::Vector3d c(j["center_mm"][0], j["center_mm"][1], j["center_mm"][2]);
  const Eigen::Vector3d tc(j["tracker"]["center_mm"][0], j["tracker"]["center_mm"][1],
                           j["tracker"]["center_mm"][2]);
  EXPECT_LT((tc - (link.tracker_from_camera.R * c + link.tracker_from_camera.t)).norm(), 1e-6);
}

}  // namespace
}  // namespace circlemetry
