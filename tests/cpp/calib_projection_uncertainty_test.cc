// Projection uncertainty by mrcal's rule (uncertainty.h): the block-structured covariance against a
// dense inverse of a Jacobian built here by finite differences, the laws it must obey (linear in
// the noise, 1/√N in the views), and a small Monte Carlo run. 1/4-scale camera, board 9×12.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/calib/uncertainty.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"
#include "synthetic_board_scene.h"

namespace circlemetry {
namespace {

using Vector6 = Eigen::Matrix<double, 6, 1>;

using Scene = SyntheticBoardScene;
Scene MakeScene(int views, uint64_t seed) { return MakeSyntheticBoardScene(views, seed); }

// Projected circle centres (the model of zhang and mrcal) plus Gaussian noise; `repeat` observes
// every pose that many times with independent noise. Noise is drawn as unit normals and scaled, so
// two calls that differ only in noise_px see the same draws.
std::vector<ViewObservations> Observe(const Scene& s, double noise_px, uint64_t seed,
                                      int repeat = 1) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<ViewObservations> views;
  for (int r = 0; r < repeat; ++r) {
    for (size_t v = 0; v < s.poses.size(); ++v) {
      ViewObservations obs;
      obs.source = "view" + std::to_string(v) + "_" + std::to_string(r);
      obs.image_width = s.camera.width();
      obs.image_height = s.camera.height();
      const auto centers = s.board.CircleCenters();
      for (int i = 0; i < s.board.NumCircles(); ++i) {
        CircleObservation c;
        c.index = i;
        c.center_px = *s.camera.Project(s.poses[v] * centers[i]);
        c.center_px += noise_px * Eigen::Vector2d(normal(rng), normal(rng));
        obs.circles.push_back(c);
      }
      views.push_back(obs);
    }
  }
  return views;
}

CalibrationResult Solve(const Scene& s, const std::vector<ViewObservations>& views,
                        CalibrationMethod method = CalibrationMethod::kMrcal) {
  CalibrationOptions o;
  o.method = method;
  CalibrationResult r = Calibrate(o, s.board, views, {s.camera.width(), s.camera.height()});
  EXPECT_TRUE(r.ok()) << r.message;
  EXPECT_TRUE(r.uncertainty.ok()) << r.uncertainty.message;
  return r;
}

std::vector<Vector6> UsedPoses(const CalibrationResult& r) {
  std::vector<Vector6> poses;
  for (const ViewResult& v : r.views) {
    if (!v.used) continue;
    Vector6 p;
    p << v.rvec, v.tvec;
    poses.push_back(p);
  }
  return poses;
}

synth::RigidPose PoseOf(const Vector6& p) {
  return synth::RigidPose::FromRvecTvec(p.head<3>(), p.tail<3>());
}

// b = (intrinsics, 6 per view) → every residual (observed − projected), for finite differences.
Eigen::VectorXd Residuals(const Scene& s, const std::vector<ViewObservations>& views,
                          const Eigen::VectorXd& b, int num_params) {
  const Camera cam(s.camera.model(), s.camera.width(), s.camera.height(),
                   std::vector<double>(b.data(), b.data() + num_params));
  const auto centers = s.board.CircleCenters();
  Eigen::VectorXd r(2 * views.size() * centers.size());
  int row = 0;
  for (size_t v = 0; v < views.size(); ++v) {
    const synth::RigidPose T = PoseOf(b.segment<6>(num_params + 6 * v));
    for (const CircleObservation& c : views[v].circles) {
      r.segment<2>(row) = c.center_px - *cam.Project(T * centers[c.index]);
      row += 2;
    }
  }
  return r;
}

// mrcal's mapping of the camera-frame point p: through each board frame of the solution `b0`,
// back with the poses of `b`, averaged, projected with the intrinsics of `b`.
Eigen::Vector2d MeanFrameProjection(const Scene& s, const Eigen::VectorXd& b0,
                                    const Eigen::VectorXd& b, int num_params, int num_views,
                                    const Eigen::Vector3d& p) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int v = 0; v < num_views; ++v) {
    const Eigen::Vector3d x = PoseOf(b0.segment<6>(num_params + 6 * v)).Inverse() * p;
    mean += PoseOf(b.segment<6>(num_params + 6 * v)) * x / num_views;
  }
  const Camera cam(s.camera.model(), s.camera.width(), s.camera.height(),
                   std::vector<double>(b.data(), b.data() + num_params));
  return *cam.Project(mean);
}

// Fourth-order central differences: JᵀJ is ill-conditioned (k1, k2, k3 nearly collinear), so the
// dense inverse amplifies a Jacobian's relative error by ~1e4 and second-order steps are not
// accurate enough for a 1e-6 comparison.
template <typename F>
Eigen::MatrixXd Derivative(const F& f, const Eigen::VectorXd& b0, int num_params) {
  const Eigen::VectorXd f0 = f(b0);
  Eigen::MatrixXd D(f0.size(), b0.size());
  for (int k = 0; k < b0.size(); ++k) {
    double h;
    if (k < 2) {
      h = 1e-5 * std::abs(b0(k));  // focal lengths
    } else if (k < 4) {
      h = 1e-2;  // principal point, px
    } else if (k < num_params) {
      h = 1e-5;  // distortion
    } else {
      h = (k - num_params) % 6 < 3 ? 1e-5 : 1e-3;  // rad, mm
    }
    auto at = [&](double step) {
      Eigen::VectorXd b = b0;
      b(k) += step;
      return f(b);
    };
    D.col(k) = (8.0 * (at(h) - at(-h)) - (at(2 * h) - at(-2 * h))) / (12.0 * h);
  }
  return D;
}

// The Schur-complement covariance and the projection rule against the textbook computation:
// a dense Jacobian by central differences of the residuals and of the mean-frame mapping,
// Σ_b = σ² (JᵀJ)⁻¹ inverted densely, Var(q) = (∂q/∂b) Σ_b (∂q/∂b)ᵀ.
TEST(ProjectionUncertainty, BlockCovarianceAndMrcalRuleEqualTheDenseComputation) {
  const Scene s = MakeScene(6, 3);
  const auto views = Observe(s, 0.1, 7);
  const CalibrationResult r = Solve(s, views);
  ASSERT_TRUE(r.uncertainty.ok());
  const int n = r.camera.info().num_params, V = 6, N = n + 6 * V;
  Eigen::VectorXd b0(N);
  for (int k = 0; k < n; ++k) b0(k) = r.camera.params()[k];
  const std::vector<Vector6> poses = UsedPoses(r);
  for (int v = 0; v < V; ++v) b0.segment<6>(n + 6 * v) = poses[v];

  const Eigen::VectorXd r0 = Residuals(s, views, b0, n);
  const Eigen::MatrixXd J =
      Derivative([&](const Eigen::VectorXd& b) { return Residuals(s, views, b, n); }, b0, n);
  const double sigma2 = r0.squaredNorm() / (r0.size() - N);
  EXPECT_NEAR(std::sqrt(sigma2), r.uncertainty.sigma_px, 1e-9);
  // Column scaling keeps the dense inverse accurate (fx ~ 1e3 next to k3 ~ 1e-1).
  const Eigen::VectorXd d = J.colwise().norm().cwiseInverse();
  const Eigen::MatrixXd Js = J * d.asDiagonal();
  const Eigen::MatrixXd dense =
      sigma2 * d.asDiagonal() * (Js.transpose() * Js).inverse() * d.asDiagonal();

  const Eigen::MatrixXd blocks = FullParameterCovariance(r.uncertainty);
  ASSERT_EQ(blocks.rows(), N);
  double worst = 0.0;  // in units of the standard deviations
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      const double scale = std::sqrt(dense(i, i) * dense(j, j));
      worst = std::max(worst, std::abs(blocks(i, j) - dense(i, j)) / scale);
    }
  }
  EXPECT_LT(worst, 1e-5);  // what the differences resolve; a wrong block is off by O(1)
  // The coupling is real: the poses' covariance with the intrinsics is far from zero.
  EXPECT_GT(std::abs(dense(0, n + 5)) / std::sqrt(dense(0, 0) * dense(n + 5, n + 5)), 0.3);

  const double depth = r.mean_board_distance_mm();
  const auto where = ImageCentreAndCorners(r.camera);
  std::vector<Eigen::Vector2d> pixels;
  for (const auto& w : where) pixels.push_back(w.second);
  const auto ours = ProjectionUncertaintyAtPixels(r, pixels, depth);
  ASSERT_EQ(ours.size(), 5u);
  for (size_t i = 0; i < pixels.size(); ++i) {
    ASSERT_TRUE(ours[i].ok()) << ours[i].message;
    const Eigen::Vector2d ray = r.camera.Unproject(pixels[i]).normalized;
    const Eigen::Vector3d p(ray.x() * depth, ray.y() * depth, depth);
    const Eigen::MatrixXd G = Derivative(
        [&](const Eigen::VectorXd& b) -> Eigen::VectorXd {
          return MeanFrameProjection(s, b0, b, n, V, p);
        },
        b0, n);
    const Eigen::Matrix2d expected = G * dense * G.transpose();
    EXPECT_LT((ours[i].covariance - expected).norm(), 1e-5 * expected.norm()) << where[i].first;
    const Eigen::Matrix2d intrinsics_only =
        G.leftCols(n) * dense.topLeftCorner(n, n) * G.leftCols(n).transpose();
    EXPECT_LT((ours[i].intrinsics_only_covariance - intrinsics_only).norm(),
              1e-5 * intrinsics_only.norm())
        << where[i].first;
    // The centre's uncertainty is mostly a shift the poses absorb: counting them shrinks it.
    if (i == 0) {
      EXPECT_LT(ours[i].rms_stddev_px, 0.8 * ours[i].intrinsics_only_rms_stddev_px);
    }
  }
}

double CentreRms(const CalibrationResult& r) {
  EXPECT_EQ(r.uncertainty.projection.size(), 5u);
  EXPECT_EQ(r.uncertainty.projection.at(0).where, "center");
  return r.uncertainty.projection.at(0).rms_stddev_px;
}

double CornerRms(const CalibrationResult& r) {
  return r.uncertainty.projection.at(4).rms_stddev_px;
}

// Both laws hold for the linearisation at a fixed solution; between two solves the Jacobian moves
// with the noise, and the corners (extrapolated by k1..k3, nearly collinear) feel it most: at
// 0.1 px the ratios below stray by ~5 %, at the 0.005–0.02 px used here by ≤ 1.3 %.
TEST(ProjectionUncertainty, ScalesLinearlyWithTheObservationNoise) {
  const Scene s = MakeScene(10, 5);
  const CalibrationResult low = Solve(s, Observe(s, 0.005, 11));
  const CalibrationResult high = Solve(s, Observe(s, 0.02, 11));  // the same draws, ×4
  EXPECT_NEAR(high.uncertainty.sigma_px / low.uncertainty.sigma_px, 4.0, 0.02);
  EXPECT_NEAR(CentreRms(high) / CentreRms(low), 4.0, 0.04);
  EXPECT_NEAR(CornerRms(high) / CornerRms(low), 4.0, 0.04);
}

TEST(ProjectionUncertainty, ShrinksAsOneOverTheRootOfTheViews) {
  const Scene s = MakeScene(8, 9);
  const CalibrationResult once = Solve(s, Observe(s, 0.02, 21, 1));
  const CalibrationResult four_times = Solve(s, Observe(s, 0.02, 22, 4));
  ASSERT_EQ(four_times.views_used(), 32);
  // Same poses four times over: JᵀJ ×4 at the same geometry, so σ_q / σ halves (σ itself is
  // estimated from different draws in the two runs, so it is divided out).
  const double s1 = once.uncertainty.sigma_px, s4 = four_times.uncertainty.sigma_px;
  EXPECT_NEAR((CentreRms(once) / s1) / (CentreRms(four_times) / s4), 2.0, 0.04);
  EXPECT_NEAR((CornerRms(once) / s1) / (CornerRms(four_times) / s4), 2.0, 0.04);
}

// Predicted σ against the spread of repeated calibrations, each point mapped through the true
// board frames with the recovered poses and intrinsics (the rule the prediction linearises).
TEST(ProjectionUncertainty, MonteCarloSpreadMatchesThePrediction) {
  const Scene s = MakeScene(8, 13);
  const double noise = 0.2;
  const int trials = 40;
  const auto where = ImageCentreAndCorners(s.camera);
  double mean_depth = 0.0;
  for (const auto& T : s.poses) mean_depth += T.t.z() / s.poses.size();
  std::vector<Eigen::Vector3d> points;
  for (const auto& w : where) {
    const Eigen::Vector2d ray = s.camera.Unproject(w.second).normalized;
    points.emplace_back(ray.x() * mean_depth, ray.y() * mean_depth, mean_depth);
  }
  std::vector<std::vector<Eigen::Vector2d>> q(where.size());
  std::vector<Eigen::Matrix2d> predicted(where.size(), Eigen::Matrix2d::Zero());
  for (int t = 0; t < trials; ++t) {
    const CalibrationResult r = Solve(s, Observe(s, noise, 1000 + t));
    ASSERT_TRUE(r.uncertainty.ok());
    const std::vector<Vector6> poses = UsedPoses(r);
    for (size_t i = 0; i < where.size(); ++i) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (size_t v = 0; v < poses.size(); ++v) {
        mean += PoseOf(poses[v]) * (s.poses[v].Inverse() * points[i]) / poses.size();
      }
      q[i].push_back(*r.camera.Project(mean));
      predicted[i] += r.uncertainty.projection.at(i).covariance / trials;
    }
  }
  for (size_t i = 0; i < where.size(); ++i) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& x : q[i]) mean += x / trials;
    Eigen::Matrix2d observed = Eigen::Matrix2d::Zero();
    for (const auto& x : q[i]) observed += (x - mean) * (x - mean).transpose() / (trials - 1);
    // 40 trials estimate a variance to ~±16 % (1σ, two coordinates pooled).
    const double ratio = std::sqrt(predicted[i].trace() / observed.trace());
    EXPECT_GT(ratio, 0.75) << where[i].first;
    EXPECT_LT(ratio, 1.33) << where[i].first;
  }
}

TEST(ProjectionUncertainty, EveryMethodReportsBothRules) {
  const Scene s = MakeScene(8, 17);
  const auto views = Observe(s, 0.1, 31);
  for (CalibrationMethod m : {CalibrationMethod::kZhang, CalibrationMethod::kIterate,
                              CalibrationMethod::kExact, CalibrationMethod::kMrcal}) {
    const CalibrationResult r = Solve(s, views, m);
    ASSERT_EQ(r.uncertainty.views.size(), 8u) << ToString(m);
    ASSERT_EQ(r.uncertainty.projection.size(), 5u) << ToString(m);
    for (const ProjectionUncertainty& p : r.uncertainty.projection) {
      EXPECT_GT(p.worst_direction_stddev_px, 0.0) << ToString(m) << " " << p.where;
      EXPECT_GE(p.worst_direction_stddev_px, p.rms_stddev_px) << ToString(m) << " " << p.where;
      EXPECT_GT(p.intrinsics_only_worst_direction_stddev_px, 0.0) << ToString(m) << " " << p.where;
    }
  }
}

TEST(ProjectionUncertainty, AtPixelsAgreesWithTheStoredRowsAndRefusesBadInput) {
  const Scene s = MakeScene(6, 19);
  const CalibrationResult r = Solve(s, Observe(s, 0.1, 41));
  std::vector<Eigen::Vector2d> pixels;
  for (const auto& w : ImageCentreAndCorners(r.camera)) pixels.push_back(w.second);
  pixels.emplace_back(-1e6, -1e6);  // far outside: the distortion has no inverse there
  const auto at = ProjectionUncertaintyAtPixels(r, pixels, r.mean_board_distance_mm());
  ASSERT_EQ(at.size(), 6u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_EQ(at[i].covariance, r.uncertainty.projection[i].covariance);
    EXPECT_EQ(at[i].where, "");
  }
  EXPECT_FALSE(at[5].ok());
  EXPECT_FALSE(at[5].message.empty());
  EXPECT_THROW(ProjectionUncertaintyAtPixels(r, pixels, 0.0), InputError);
  CalibrationResult without = r;
  without.uncertainty.views.clear();  // as read back from camera.json
  EXPECT_THROW(ProjectionUncertaintyAtPixels(without, pixels, 500.0), InputError);
  without.uncertainty.status = CalibrationUncertaintyStatus::kNotComputed;
  EXPECT_THROW(ProjectionUncertaintyAtPixels(without, pixels, 500.0), InputError);
}

}  // namespace
}  // namespace circlemetry
