// The root-circle cue (root_circle_cue.h): below ~7° of tilt a backlit gear's silhouette carries
// no occlusion cue, and without a fixture prior the two poses of the addendum circle stayed
// ambiguous (centres 0.7–2.3 mm apart at 2–6°). The flank–root corners lie on a second circle of
// the same plane about the same centre, whose image the two candidates predict differently
// (~0.17 px RMS per degree of tilt at 1/4 scale). 1/4-scale paper camera, as the other metrology
// tests.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "circlemetry/core/errors.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/gear_report.h"
#include "circlemetry/metrology/root_circle_cue.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}

// The candidate nearer to the truth (what a perfect cue would choose).
int TrueCandidate(const CirclePoseResult& pose, const Eigen::Vector3d& normal) {
  return AngleDeg(pose.candidates[0].normal, normal) <= AngleDeg(pose.candidates[1].normal, normal)
             ? 0
             : 1;
}

synth::GearRenderOptions QuarterScaleRender(int seed) {
  synth::GearRenderOptions ro;
  ro.imaging.blur_sigma_px = 0.5;
  ro.imaging.read_noise_dn = 2.0;
  ro.imaging.seed = seed;
  return ro;
}

// Rendered frames, no prior: the cue decides, picks the true candidate, and the result is as
// accurate as with a prior; with the cue off the same frames are ambiguous.
void ExpectResolvedWithoutPrior(double hide_fraction, const std::vector<double>& tilts,
                                const std::vector<double>& azimuths, double max_normal_deg,
                                double max_center_mm, int min_root_corners) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;  // Ø188.8 mm × 116 teeth; root from the module: 181.6 mm, as the renderer draws
  int f = 0;
  for (double tilt : tilts) {
    for (double az : azimuths) {
      SCOPED_TRACE("tilt " + std::to_string(tilt) + "°, azimuth " + std::to_string(az) + "°");
      const synth::RigidPose pose =
          synth::GearPose(tilt, az, 13.0 * f, Eigen::Vector3d(1.5 - 0.5 * f, -1.0, 805.0 + f));
      synth::GearOccluder occ;
      occ.fraction = hide_fraction;
      occ.start_deg = 97.0 * f;
      const synth::GearFrame fr =
          synth::RenderGearFrame(camera, gear, pose, occ, QuarterScaleRender(21 + f), f);
      ++f;
      const GearMeasurement m = MeasureGear(fr.image, camera, gear);
      ASSERT_TRUE(m.ok()) << m.message;
      EXPECT_FALSE(m.ambiguous) << m.disambiguation;
      EXPECT_EQ(m.chosen, TrueCandidate(m.pose, fr.truth.normal)) << m.disambiguation;
      EXPECT_LT(AngleDeg(m.normal, fr.truth.normal), max_normal_deg);
      EXPECT_LT((m.center_mm - fr.truth.center_mm).norm(), max_center_mm);
      // The occlusion cues go first (they cost nothing); where they decide (the far end face from
      // ~6°) the root circle is not needed and not measured.
      const bool by_root = m.disambiguation.rfind("root_circle: ", 0) == 0;
      if (tilt < 5.5) {
        EXPECT_TRUE(by_root) << m.disambiguation;
      }
      if (by_root) {
        // The fitted root diameter is the spec's (181.6 mm) to a small fraction of the depth.
        EXPECT_NEAR(m.root_diameter_mm, gear.EffectiveRootDiameter(), 0.1);
        EXPECT_GE(m.root_corners_used, min_root_corners);
        // ... and measure_gear's JSON line says so.
        const nlohmann::json j = nlohmann::json::parse(GearMeasurementJsonLine("f", m));
        EXPECT_EQ(j.at("root_corners_used").get<int>(), m.root_corners_used);
        EXPECT_DOUBLE_EQ(j.at("root_diameter_mm").get<double>(), m.root_diameter_mm);
      }

      // Without the cue nothing separates the candidates below ~5°; from ~6° the far end face
      // starts to stick out on the side the axis leans to (first for gears off the optical
      // axis), and the far-face cue sometimes decides.
      GearMeasurementOptions off;
      off.use_root_circle = false;
      const GearMeasurement before = MeasureGear(fr.image, camera, gear, off);
      ASSERT_TRUE(before.ok()) << before.message;
      if (tilt < 5.5) {
        EXPECT_TRUE(before.ambiguous) << before.disambiguation;
      } else if (!before.ambiguous) {
        EXPECT_EQ(before.chosen, m.chosen) << before.disambiguation;
      }
      EXPECT_GT((before.pose.candidates[0].center_mm - before.pose.candidates[1].center_mm).norm(),
                0.3 * tilt);  // what was at stake: ~0.37 mm per degree
    }
  }
}

// Measured: normal error 0.0025–0.0089°, centre error 0.001–0.004 mm, the wrong candidate 10–37×
// worse than the right one (separation 75–150 σ) at 2–6°.
TEST(RootCircle, ResolvesTwoToSixDegreesWithoutAPrior) {
  ExpectResolvedWithoutPrior(0.0, {2.0, 3.0, 4.0, 6.0}, {20.0, 140.0, 260.0}, 0.03, 0.015, 50);
}

// 40 % of the turn behind an occluder plate: fewer root corners (19–36 at 5°: the tilt hides
// the near face's roots on the side the axis leans to), still decisive.
TEST(RootCircle, ResolvesWithFortyPercentOfTheTeethHidden) {
  ExpectResolvedWithoutPrior(0.4, {3.0, 5.0}, {60.0, 200.0}, 0.04, 0.025, 15);
}

// The root pass covers a subset of its ring's sectors first; when the subset does not decide with
// a wide margin, the skipped sectors follow, and the union must be exactly the whole-ring pass
// (same corners, same decision). The margin is set out of reach here so the fallback always runs.
TEST(RootCircle, SectorSubsetFallsBackToTheWholeRing) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;
  const synth::RigidPose pose = synth::GearPose(3.0, 110.0, 7.0, Eigen::Vector3d(1.0, -0.5, 806.0));
  const synth::GearFrame fr =
      synth::RenderGearFrame(camera, gear, pose, {}, QuarterScaleRender(31), 0);
  GearMeasurementOptions subset;
  subset.root_max_sectors = 5;
  subset.root_circle.min_separation_sigma = 1e4;  // no subset is "decisive"
  GearMeasurementOptions whole = subset;
  whole.root_max_sectors = 0;
  const GearMeasurement a = MeasureGear(fr.image, camera, gear, subset);
  const GearMeasurement b = MeasureGear(fr.image, camera, gear, whole);
  ASSERT_TRUE(a.ok()) << a.message;
  ASSERT_TRUE(b.ok()) << b.message;
  ASSERT_GT(b.root_corners_px.size(), 50u);
  auto sorted = [](std::vector<Eigen::Vector2d> v) {
    std::sort(v.begin(), v.end(), [](const Eigen::Vector2d& p, const Eigen::Vector2d& q) {
      return p.x() < q.x() || (p.x() == q.x() && p.y() < q.y());
    });
    return v;
  };
  const std::vector<Eigen::Vector2d> pa = sorted(a.root_corners_px), pb = sorted(b.root_corners_px);
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t k = 0; k < pa.size(); ++k) EXPECT_LT((pa[k] - pb[k]).norm(), 1e-9);
  EXPECT_EQ(a.root_corners_used, b.root_corners_used);
  EXPECT_EQ(a.ambiguous, b.ambiguous);
  EXPECT_EQ(a.disambiguation, b.disambiguation);
}

// ChooseByRootCircle on exact geometry: points on the true root circle's image with Gaussian
// noise decide for the true candidate; points both candidates explain (the addendum circle
// itself), too few points, or a circle far from the spec's root stay ambiguous with a reason.
TEST(RootCircle, CueOnExactGeometry) {
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  const Eigen::Matrix3d K = camera.K();
  GearSpec gear;
  const double ra = gear.addendum_radius_mm(), rr = 0.5 * gear.EffectiveRootDiameter();
  const synth::RigidPose pose = synth::GearPose(1.0, 75.0, 0.0, Eigen::Vector3d(2.0, 1.0, 800.0));
  const Eigen::Vector3d n = pose.R.col(2);
  const CirclePoseResult p = CirclePoseFromConic(ImageOfCircle3d(K, pose.t, n, ra), K, ra);
  ASSERT_TRUE(p.ok());
  const int truth = TrueCandidate(p, n);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.04);
  auto noisy = [&](double r, int count) {
    std::vector<Eigen::Vector2d> pts = SampleCircle3dImage(K, pose.t, n, r, count);
    for (auto& q : pts) q += Eigen::Vector2d(noise(rng), noise(rng));
    return pts;
  };
  {
    const RootCircleChoice c = ChooseByRootCircle(p, K, noisy(rr, 200), rr, ra - rr);
    EXPECT_FALSE(c.choice.ambiguous) << c.choice.reason;
    EXPECT_EQ(c.choice.index, truth);
    EXPECT_NEAR(c.radius_mm[truth], rr, 0.01);
    EXPECT_NEAR(c.sigma_px, 0.04 * std::sqrt(0.5 * 3.14159265), 0.015);  // Sampson ⊥ component
    EXPECT_GT(c.choice.cost[1 - truth], 3.0 * c.choice.cost[truth]);
  }
  {
    // A radius the spec does not give (the corners found, say, on the far face's tip circle)...
    // here: the addendum circle, which both candidates reproduce.
    const RootCircleChoice c = ChooseByRootCircle(p, K, noisy(ra, 200), rr, ra - rr);
    EXPECT_TRUE(c.choice.ambiguous);
    EXPECT_NE(c.choice.reason.find("both candidates"), std::string::npos) << c.choice.reason;
  }
  {
    // A concentric circle far inside the root (0.7 r_a) separates the candidates but is not the
    // root circle of the spec.
    const RootCircleChoice c = ChooseByRootCircle(p, K, noisy(0.7 * ra, 200), rr, ra - rr);
    EXPECT_TRUE(c.choice.ambiguous);
    EXPECT_NE(c.choice.reason.find("not on the spec's root circle"), std::string::npos)
        << c.choice.reason;
  }
  {
    const RootCircleChoice c = ChooseByRootCircle(p, K, noisy(rr, 8), rr, ra - rr);
    EXPECT_TRUE(c.choice.ambiguous);
    EXPECT_EQ(c.choice.index, -1);
    EXPECT_NE(c.choice.reason.find("root corners"), std::string::npos) << c.choice.reason;
  }
  EXPECT_THROW(ChooseByRootCircle(p, K, noisy(rr, 50), -1.0, ra - rr), InputError);
  EXPECT_THROW(ChooseByRootCircle(p, K, noisy(rr, 50), rr, 0.0), InputError);
}

}  // namespace
}  // namespace circlemetry
