// The bundle's hand-derived Jacobians (projection chained with the angle-axis rotation and the
// board warp) against Ceres' AutoDiff of the same residual, for every lens model in the registry,
// at poses from the first-order branch of the rotation (θ² ≤ ε) to large tilts.
#include <ceres/cost_function.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "../../calib/src/calibrate_bundle.h"
#include "circlemetry/core/camera_models.h"

namespace circlemetry {
namespace {

std::vector<double> ModelParams(const LensModelInfo& info) {
  std::vector<double> p = {1743.1, 1743.8, 1151.6, 874.9};
  const std::vector<double> distortion = {-0.2, 0.05, 1e-3, -2e-3, 0.01, 0.02, 0.003, 0.004};
  for (int k = 0; k < info.num_distortion; ++k) p.push_back(distortion[k]);
  return p;
}

// Largest |analytic − autodiff| over every Jacobian entry of one evaluation, relative to the
// largest autodiff entry of its row block; the residuals must agree to rounding.
double WorstRelativeDifference(const ceres::CostFunction& analytic,
                               const ceres::CostFunction& autodiff,
                               const std::vector<const double*>& blocks) {
  const std::vector<int32_t>& sizes = analytic.parameter_block_sizes();
  EXPECT_EQ(sizes, autodiff.parameter_block_sizes());
  std::vector<std::vector<double>> ja(sizes.size()), jb(sizes.size());
  std::vector<double*> pa, pb;
  for (size_t b = 0; b < sizes.size(); ++b) {
    ja[b].assign(2 * sizes[b], 0.0);
    jb[b].assign(2 * sizes[b], 0.0);
    pa.push_back(ja[b].data());
    pb.push_back(jb[b].data());
  }
  double ra[2], rb[2];
  EXPECT_TRUE(analytic.Evaluate(blocks.data(), ra, pa.data()));
  EXPECT_TRUE(autodiff.Evaluate(blocks.data(), rb, pb.data()));
  for (int r = 0; r < 2; ++r) EXPECT_NEAR(ra[r], rb[r], 1e-9);
  double worst = 0.0;
  for (size_t b = 0; b < sizes.size(); ++b) {
    for (int r = 0; r < 2; ++r) {
      double scale = 0.0;
      for (int c = 0; c < sizes[b]; ++c) scale = std::max(scale, std::abs(jb[b][r * sizes[b] + c]));
      for (int c = 0; c < sizes[b]; ++c) {
        const double d = std::abs(ja[b][r * sizes[b] + c] - jb[b][r * sizes[b] + c]);
        worst = std::max(worst, scale > 0.0 ? d / scale : d);
      }
    }
  }
  return worst;
}

TEST(BundleJacobian, AnalyticMatchesAutodiffForEveryLensModel) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // Rotation vectors: zero and 1e-9 (the first-order branch), 1e-5, then board-like tilts.
  const std::vector<double> angles = {0.0, 1e-9, 1e-5, 0.3, 0.9, 2.5};
  for (const LensModelInfo& info : AllLensModels()) {
    const std::vector<double> params = ModelParams(info);
    double worst = 0.0;
    for (double angle : angles) {
      for (int n = 0; n < 20; ++n) {
        Eigen::Vector3d axis(u(rng), u(rng), u(rng));
        axis.normalize();
        double pose[6];
        for (int k = 0; k < 3; ++k) pose[k] = angle * axis(k);
        pose[3] = 20.0 * u(rng) - 60.0;
        pose[4] = 20.0 * u(rng) - 45.0;
        pose[5] = 600.0 + 100.0 * u(rng);
        // A point in front of the camera whatever the rotation: near the board's origin.
        const Eigen::Vector3d X(30.0 * u(rng), 30.0 * u(rng), 0.0);
        const Eigen::Vector2d observed(1000.0 + 300.0 * u(rng), 800.0 + 300.0 * u(rng));
        const double weight = 0.5 + 0.5 * (u(rng) + 1.0);
        const Eigen::Vector2d basis(0.5 + 0.5 * u(rng), 0.5 + 0.5 * u(rng));
        const double warp[2] = {0.3 * u(rng), -0.2 * u(rng)};
        for (const bool with_warp : {false, true}) {
          const Eigen::Vector2d* b = with_warp ? &basis : nullptr;
          const auto analytic = internal::MakePointCost(info.id, X, observed, weight, b, false);
          const auto autodiff = internal::MakePointCost(info.id, X, observed, weight, b, true);
          std::vector<const double*> blocks = {params.data(), pose};
          if (with_warp) blocks.push_back(warp);
          worst = std::max(worst, WorstRelativeDifference(*analytic, *autodiff, blocks));
        }
      }
    }
    EXPECT_LE(worst, 1e-9) << info.name;
  }
}

TEST(BundleJacobian, BehindTheCameraFailsLikeAutodiff) {
  for (const LensModelInfo& info : AllLensModels()) {
    const std::vector<double> params = ModelParams(info);
    const double pose[6] = {0.0, 0.0, 0.0, 0.0, 0.0, -10.0};
    const auto analytic = internal::MakePointCost(info.id, Eigen::Vector3d(1.0, 2.0, 0.0),
                                                  Eigen::Vector2d(0.0, 0.0), 1.0, nullptr, false);
    const double* blocks[2] = {params.data(), pose};
    double r[2];
    EXPECT_FALSE(analytic->Evaluate(blocks, r, nullptr)) << info.name;
  }
}

}  // namespace
}  // namespace circlemetry
