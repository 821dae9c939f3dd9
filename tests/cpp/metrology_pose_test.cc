// Circle pose from a conic with known radius
// (docs/algorithms.md#circle-pose-from-a-conic-and-a-radius): exactness on exact conics, the
// ellipse-centre bias, disambiguation cues, input errors and the first-order covariance against a
// Monte Carlo spread.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/metrology/circle_pose.h"

namespace circlemetry {
namespace {

constexpr double kDeg = M_PI / 180.0;

// The paper camera at 1/4 scale: fx = 27890/4.
Eigen::Matrix3d QuarterPaperK() {
  Eigen::Matrix3d K;
  K << 6972.5, 0.0, 1167.375, 0.0, 6972.5, 880.375, 0.0, 0.0, 1.0;
  return K;
}

// A normal tilted by `tilt` from the optical axis towards azimuth `azimuth`, pointing away.
Eigen::Vector3d TiltedNormal(double tilt, double azimuth) {
  return Eigen::Vector3d(std::sin(tilt) * std::cos(azimuth), std::sin(tilt) * std::sin(azimuth),
                         std::cos(tilt));
}

Eigen::Vector2d Project(const Eigen::Matrix3d& K, const Eigen::Vector3d& X) {
  const Eigen::Vector3d p = K * X;
  return p.head<2>() / p.z();
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) / kDeg;
}

// Index of the candidate closest to the true normal.
int TrueCandidate(const CirclePoseResult& r, const Eigen::Vector3d& n) {
  return r.candidates[0].normal.dot(n) > r.candidates[1].normal.dot(n) ? 0 : 1;
}

TEST(CirclePose, ExactConicsRecoverCentreAndOneNormal) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Matrix3d K = QuarterPaperK();
  for (int trial = 0; trial < 200; ++trial) {
    const double tilt = (5.0 + 55.0 * u(rng)) * kDeg, azimuth = 2 * M_PI * u(rng);
    const Eigen::Vector3d C(-60 + 120 * u(rng), -60 + 120 * u(rng), 400 + 400 * u(rng));
    const double r = 20.0 + 80.0 * u(rng);
    const Eigen::Vector3d n = TiltedNormal(tilt, azimuth);
    const CirclePoseResult res = CirclePoseFromConic(ImageOfCircle3d(K, C, n, r), K, r);
    ASSERT_TRUE(res.ok()) << res.message;
    EXPECT_FALSE(res.fronto_parallel);
    const CirclePose& p = res.candidates[TrueCandidate(res, n)];
    EXPECT_LT((p.center_mm - C).norm(), 1e-9) << "trial " << trial;
    EXPECT_LT((p.normal - n).norm(), 1e-9) << "trial " << trial;
    EXPECT_LT((p.center_px - Project(K, C)).norm(), 1e-9);
    EXPECT_NEAR(res.plane_distance_mm, n.dot(C), 1e-9);
    // Both candidates are exact solutions: they reproduce the conic, and face away from the camera.
    for (const CirclePose& c : res.candidates) {
      EXPECT_GT(c.normal.dot(c.center_mm), 0.0);
      EXPECT_NEAR(c.normal.norm(), 1.0, 1e-12);
      const Conic Qc = ImageOfCircle3d(K, c.center_mm, c.normal, r);
      const Conic Qt = ImageOfCircle3d(K, C, n, r);
      EXPECT_LT(std::min((Qc - Qt).norm(), (Qc + Qt).norm()), 1e-9);
    }
  }
}

TEST(CirclePose, ConicScaleAndSignDoNotMatter) {
  const Eigen::Matrix3d K = QuarterPaperK();
  const Eigen::Vector3d C(30, -20, 600), n = TiltedNormal(25 * kDeg, 1.0);
  const Conic Q = ImageOfCircle3d(K, C, n, 94.4);
  for (double s : {1.0, -1.0, 1e-8, -3e5}) {
    const CirclePoseResult res = CirclePoseFromConic(s * Q, K, 94.4);
    ASSERT_TRUE(res.ok());
    EXPECT_LT((res.candidates[TrueCandidate(res, n)].center_mm - C).norm(), 1e-9);
  }
}

// The image of the centre is not the ellipse centre: for a gear addendum circle at the paper's
// scale the difference is several pixels, and the pose reports the true one.
// A gear-sized ellipse at the paper's full scale (a ≈ 3300 px at fx 27890): its pixel conic's
// quadratic part is ~1e-7 of the constant term, which an absolute determinant threshold on the
// normalised conic took for a parabola. The ellipse test must not depend on the size in pixels.
TEST(CirclePose, GearSizedEllipseAtFullScale) {
  Eigen::Matrix3d K;
  K << 27890.0, 0.0, 4607.5, 0.0, 27890.0, 3499.5, 0.0, 0.0, 1.0;
  const double r = 94.4;
  for (double tilt_deg : {0.5, 4.0, 20.0}) {
    const Eigen::Vector3d C(3.0, -2.0, 800.0), n = TiltedNormal(tilt_deg * kDeg, 0.4);
    const Conic Q = ImageOfCircle3d(K, C, n, r);
    const EllipseFromConicResult e = EllipseFromConic(Q);
    ASSERT_TRUE(e.ellipse.has_value()) << e.message;
    EXPECT_GT(e.ellipse->a, 3200.0);
    // The size of the problem: relative to the Frobenius-normalised conic, the 2×2 determinant.
    const Conic Qp = Q / Q.norm();
    EXPECT_LT(Qp(0, 0) * Qp(1, 1) - Qp(0, 1) * Qp(0, 1), 1e-14);
    for (double s : {1.0, -1.0, 1e12}) {
      const CirclePoseResult res = CirclePoseFromConic(s * Q, K, r);
      ASSERT_TRUE(res.ok()) << "tilt " << tilt_deg << ": " << res.message;
      const CirclePose& p = res.candidates[TrueCandidate(res, n)];
      EXPECT_LT((p.center_mm - C).norm(), 1e-7) << "tilt " << tilt_deg;
      EXPECT_LT(AngleDeg(p.normal, n), 1e-7) << "tilt " << tilt_deg;
      EXPECT_LT((p.center_px - Project(K, C)).norm(), 1e-6);
    }
    // And from noisy points directly in raw pixels, with a covariance.
    std::mt19937 rng(3);
    std::normal_distribution<double> g(0.0, 0.05);
    std::vector<Eigen::Vector2d> pts = SampleCircle3dImage(K, C, n, r, 232);
    for (auto& p : pts) p += Eigen::Vector2d(g(rng), g(rng));
    const CirclePoseEstimate est = EstimateCirclePose(pts, K, r);
    ASSERT_TRUE(est.ok()) << est.pose.message;
    const int k = TrueCandidate(est.pose, n);
    const double sd = std::sqrt(est.covariance[k].center_cov_mm2.trace());
    EXPECT_GT(sd, 0.0);
    EXPECT_LT((est.pose.candidates[k].center_mm - C).norm(), 5 * sd + 1e-9) << "sd " << sd;
  }
  // Genuinely non-elliptic conics of gear size are still rejected: a parabola and a hyperbola.
  Conic parabola = Conic::Zero();  // y = x²/6600 − 3000 in pixels
  parabola << 1.0 / 6600, 0, 0, 0, 0, -0.5, 0, -0.5, -3000;
  EXPECT_EQ(CirclePoseFromConic(parabola, K, r).status, CirclePoseStatus::kNotAnEllipse);
  Conic hyperbola = Conic::Zero();
  hyperbola.diagonal() << 1.0 / (3300.0 * 3300.0), -1.0 / (3200.0 * 3200.0), -1.0;
  EXPECT_EQ(CirclePoseFromConic(hyperbola, K, r).status, CirclePoseStatus::kNotAnEllipse);
}

TEST(CirclePose, CentrePixelIsNotTheEllipseCentre) {
  const Eigen::Matrix3d K = QuarterPaperK();
  const Eigen::Vector3d C(40, 30, 600), n = TiltedNormal(30 * kDeg, 0.3);
  const double r = 94.4;  // the paper gear's addendum radius
  const Conic Q = ImageOfCircle3d(K, C, n, r);
  const Eigen::Vector3d e = Q.inverse() * Eigen::Vector3d::UnitZ();  // pole of the line at infinity
  const Eigen::Vector2d ellipse_center = e.head<2>() / e.z();
  const CirclePoseResult res = CirclePoseFromConic(Q, K, r);
  ASSERT_TRUE(res.ok());
  const Eigen::Vector2d truth = Project(K, C);
  for (const CirclePose& p : res.candidates) {
    EXPECT_GT((ellipse_center - p.center_px).norm(), 1.0);  // ≈ f ρ² (…) ≈ 3 px here
  }
  EXPECT_LT((res.candidates[TrueCandidate(res, n)].center_px - truth).norm(), 1e-8);
  // Small-circle formula (docs/algorithms.md#small-circle-eccentricity), to first order:
  // Δ ≈ f ρ² [sin²ω t/Z + n_z n_xy].
  const double rho = r / C.z(), sin2 = 1 - n.z() * n.z();
  const Eigen::Vector2d predicted =
      6972.5 * rho * rho * (sin2 * C.head<2>() / C.z() + n.z() * n.head<2>());
  EXPECT_LT((ellipse_center - truth - predicted).norm(), 0.05 * predicted.norm());
}

TEST(CirclePose, FrontoParallelCandidatesMerge) {
  const Eigen::Matrix3d K = QuarterPaperK();
  const Eigen::Vector3d C(0, 0, 500);
  const CirclePoseResult res =
      CirclePoseFromConic(ImageOfCircle3d(K, C, Eigen::Vector3d::UnitZ(), 50), K, 50);
  ASSERT_TRUE(res.ok());
  EXPECT_TRUE(res.fronto_parallel);
  EXPECT_LT(res.normal_separation_deg, 1e-3);
  for (const CirclePose& p : res.candidates) {
    EXPECT_LT((p.center_mm - C).norm(), 1e-6);
    EXPECT_LT(AngleDeg(p.normal, Eigen::Vector3d::UnitZ()), 1e-3);
  }
  // A cue on merged candidates takes either without ambiguity.
  const CandidateChoice c = ChooseByPriorNormal(res, Eigen::Vector3d(0.3, 0, 1));
  EXPECT_FALSE(c.ambiguous);
  EXPECT_EQ(c.cue, "merged");
}

TEST(CirclePose, BadInputs) {
  const Eigen::Matrix3d K = QuarterPaperK();
  Conic hyperbola = Conic::Zero();
  hyperbola.diagonal() << 1.0, -1.0, -100.0;
  EXPECT_EQ(CirclePoseFromConic(hyperbola, K, 10).status, CirclePoseStatus::kNotAnEllipse);
  EXPECT_EQ(CirclePoseFromConic(Conic::Identity(), K, 10).status, CirclePoseStatus::kBadCone);
  Conic nan = Conic::Identity();
  nan(0, 1) = NAN;
  EXPECT_EQ(CirclePoseFromConic(nan, K, 10).status, CirclePoseStatus::kNonFinite);
  EXPECT_EQ(CirclePoseFromConic(Conic::Zero(), K, 10).status, CirclePoseStatus::kNotAnEllipse);
  const Conic Q = ImageOfCircle3d(K, {0, 0, 500}, TiltedNormal(0.3, 0.2), 20);
  EXPECT_THROW(CirclePoseFromConic(Q, K, -1.0), InputError);
  EXPECT_THROW(CirclePoseFromConic(Q, K, NAN), InputError);
  Eigen::Matrix3d badK = K;
  badK(2, 2) = 0.0;
  EXPECT_THROW(CirclePoseFromConic(Q, badK, 20), InputError);
  EXPECT_FALSE(CirclePoseFromConic(hyperbola, K, 10).message.empty());
  EXPECT_THROW(EstimateCirclePose({{0, 0}, {1, 0}, {0, 1}}, K, 20), InputError);
}

TEST(CirclePoseDisambiguation, PriorNormal) {
  const Eigen::Matrix3d K = QuarterPaperK();
  const Eigen::Vector3d C(20, 10, 600), n = TiltedNormal(20 * kDeg, 2.0);
  const CirclePoseResult res = CirclePoseFromConic(ImageOfCircle3d(K, C, n, 94.4), K, 94.4);
  ASSERT_TRUE(res.ok());
  const int truth = TrueCandidate(res, n);
  // A prior 5° off the truth (sign-insensitive) still picks it.
  const Eigen::Vector3d prior = -TiltedNormal(22 * kDeg, 2.1);
  const CandidateChoice c = ChooseByPriorNormal(res, prior);
  EXPECT_FALSE(c.ambiguous) << c.reason;
  EXPECT_EQ(c.index, truth);
  // A prior along the bisector does not separate them.
  const Eigen::Vector3d bisector = res.candidates[0].normal + res.candidates[1].normal;
  const CandidateChoice b = ChooseByPriorNormal(res, bisector);
  EXPECT_TRUE(b.ambiguous);
  EXPECT_EQ(b.index, -1);
  EXPECT_THROW(ChooseByPriorNormal(res, Eigen::Vector3d::Zero()), InputError);
}

TEST(CirclePoseDisambiguation, ConcentricCircleRootAndBossRim) {
  const Eigen::Matrix3d K = QuarterPaperK();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int resolved = 0;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector3d C(-50 + 100 * u(rng), -50 + 100 * u(rng), 450 + 300 * u(rng));
    const Eigen::Vector3d n = TiltedNormal((10 + 40 * u(rng)) * kDeg, 2 * M_PI * u(rng));
    const double r = 94.4;
    const CirclePoseResult res = CirclePoseFromConic(ImageOfCircle3d(K, C, n, r), K, r);
    ASSERT_TRUE(res.ok());
    const int truth = TrueCandidate(res, n);
    // Boss top rim: radius 50, 15 mm towards the camera.
    ConcentricCircleCue boss{ImageOfCircle3d(K, C - 15.0 * n, n, 50.0), 50.0, -15.0};
    const CandidateChoice c = ChooseByConcentricCircle(res, K, boss);
    ASSERT_FALSE(c.ambiguous) << c.reason;
    EXPECT_EQ(c.index, truth) << c.reason;
    EXPECT_LT(c.cost[truth], 1e-6);
    // Root circle on the same plane.
    ConcentricCircleCue root{ImageOfCircle3d(K, C, n, 0.9 * r), 0.9 * r, 0.0};
    const CandidateChoice d = ChooseByConcentricCircle(res, K, root);
    if (!d.ambiguous) {
      EXPECT_EQ(d.index, truth) << d.reason;
      ++resolved;
    }
  }
  // A coplanar concentric circle resolves the ambiguity in exact data too (weaker than the boss).
  EXPECT_GT(resolved, 40);
}

TEST(CirclePoseDisambiguation, BossOcclusionAtLargeTilt) {
  const Eigen::Matrix3d K = QuarterPaperK();
  const double r = 94.4, boss_r = 60.0, boss_h = 40.0;
  for (double azimuth : {0.0, 1.0, 2.5, 4.0}) {
    // tan(tilt) ≥ (94.4 − 60)/40 needs tilt > 41°: at 55° a good arc of the rim is hidden.
    const Eigen::Vector3d C(10, -5, 650), n = TiltedNormal(55 * kDeg, azimuth);
    const CirclePoseResult res = CirclePoseFromConic(ImageOfCircle3d(K, C, n, r), K, r);
    ASSERT_TRUE(res.ok());
    const int truth = TrueCandidate(res, n);
    BossOcclusionCue cue;
    cue.rim_radius_mm = r;
    cue.boss_radius_mm = boss_r;
    cue.boss_height_mm = boss_h;
    CirclePose true_pose{C, n, Project(K, C)};
    const Eigen::Vector3d e1 = n.cross(Eigen::Vector3d::UnitX()).normalized(), e2 = n.cross(e1);
    int hidden = 0;
    for (int k = 0; k < 116; ++k) {
      const double a = 2 * M_PI * k / 116;
      const Eigen::Vector3d X = C + r * (std::cos(a) * e1 + std::sin(a) * e2);
      cue.rim_points_ideal_px.push_back(Project(K, X));
      cue.visible.push_back(!BossHidesPoint(true_pose, boss_r, boss_h, X));
      hidden += cue.visible.back() ? 0 : 1;
    }
    EXPECT_GT(hidden, 10);
    EXPECT_LT(hidden, 58);
    const CandidateChoice c = ChooseByBossOcclusion(res, K, cue);
    ASSERT_FALSE(c.ambiguous) << c.reason;
    EXPECT_EQ(c.index, truth) << c.reason;
    EXPECT_EQ(c.cost[truth], 0.0);
  }
}

TEST(CirclePoseDisambiguation, BossHidesOnlyTheFarSide) {
  // Geometry check of the occlusion model: camera looks along +z; gear tilted about the x axis so
  // that +y recedes. The far rim point (+y) is hidden, the near one (−y) never.
  const double tilt = 50 * kDeg;
  const Eigen::Vector3d n(0, std::sin(tilt), std::cos(tilt));
  const CirclePose pose{{0, 0, 600}, n, {0, 0}};
  const Eigen::Vector3d in_plane_y = Eigen::Vector3d(0, std::cos(tilt), -std::sin(tilt));
  const Eigen::Vector3d far = pose.center_mm - 94.4 * in_plane_y;  // larger z: recedes
  const Eigen::Vector3d near = pose.center_mm + 94.4 * in_plane_y;
  ASSERT_GT(far.z(), near.z());
  EXPECT_TRUE(BossHidesPoint(pose, 60, 40, far));
  EXPECT_FALSE(BossHidesPoint(pose, 60, 40, near));
  EXPECT_FALSE(BossHidesPoint(pose, 60, 20, far));  // a low boss hides nothing at this tilt
}

// First-order covariance vs the Monte Carlo spread of HyperLS → pose on noisy points.
TEST(CirclePoseCovariance, MatchesMonteCarloSpread) {
  const Eigen::Matrix3d K = QuarterPaperK();
  const Eigen::Vector3d C(30, -20, 600), n = TiltedNormal(30 * kDeg, 0.7);
  const double r = 94.4, sigma = 0.3;
  const std::vector<Eigen::Vector2d> exact = SampleCircle3dImage(K, C, n, r, 232);
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, sigma);
  auto noisy = [&] {
    std::vector<Eigen::Vector2d> p = exact;
    for (auto& x : p) x += Eigen::Vector2d(g(rng), g(rng));
    return p;
  };
  const CirclePoseEstimate est = EstimateCirclePose(noisy(), K, r);
  ASSERT_TRUE(est.ok()) << est.pose.message;
  EXPECT_TRUE(est.sigma_estimated);
  EXPECT_NEAR(est.sigma_px, sigma, 0.15 * sigma);
  const int truth = TrueCandidate(est.pose, n);
  // The predicted covariance at the known σ, evaluated at the exact points.
  const CirclePoseEstimate ref = EstimateCirclePose(exact, K, r, sigma);
  ASSERT_TRUE(ref.ok());
  const CirclePoseCovariance& cov = ref.covariance[TrueCandidate(ref.pose, n)];

  const int kTrials = 400;
  std::vector<Eigen::Vector3d> centers, normals;
  for (int i = 0; i < kTrials; ++i) {
    const EllipseFitResult fit = FitEllipse(noisy());
    ASSERT_TRUE(fit.ok());
    const CirclePoseResult res = CirclePoseFromConic(fit.conic, K, r);
    ASSERT_TRUE(res.ok());
    centers.push_back(res.candidates[TrueCandidate(res, n)].center_mm);
    normals.push_back(res.candidates[TrueCandidate(res, n)].normal);
  }
  auto sample_cov = [](const std::vector<Eigen::Vector3d>& v) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& x : v) mean += x;
    mean /= v.size();
    Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
    for (const auto& x : v) S += (x - mean) * (x - mean).transpose();
    return Eigen::Matrix3d(S / (v.size() - 1));
  };
  const Eigen::Matrix3d mc_c = sample_cov(centers), mc_n = sample_cov(normals);
  // Total standard deviations (√trace) agree within 30 %, and so does the dominant (depth) one.
  EXPECT_NEAR(std::sqrt(mc_c.trace()), std::sqrt(cov.center_cov_mm2.trace()),
              0.3 * std::sqrt(cov.center_cov_mm2.trace()));
  EXPECT_NEAR(std::sqrt(mc_c(2, 2)), std::sqrt(cov.center_cov_mm2(2, 2)),
              0.3 * std::sqrt(cov.center_cov_mm2(2, 2)));
  EXPECT_NEAR(std::sqrt(mc_n.trace()), std::sqrt(cov.normal_cov.trace()),
              0.3 * std::sqrt(cov.normal_cov.trace()));
  // The per-frame estimate (σ from the residuals) is consistent with the reference.
  EXPECT_NEAR(std::sqrt(est.covariance[truth].center_cov_mm2.trace()),
              std::sqrt(cov.center_cov_mm2.trace()), 0.3 * std::sqrt(cov.center_cov_mm2.trace()));
  // And the normal covariance is rank 2: no variance along the normal itself.
  EXPECT_LT(n.dot(cov.normal_cov * n), 1e-6 * cov.normal_cov.trace());
  RecordProperty("center_sd_mm", std::to_string(std::sqrt(cov.center_cov_mm2.trace())));
  RecordProperty("normal_sd_deg", std::to_string(std::sqrt(cov.normal_cov.trace()) / kDeg));
}

}  // namespace
}  // namespace circlemetry
