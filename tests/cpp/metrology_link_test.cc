// Sphere targets (docs/algorithms.md#sphere-targets), absolute orientation, matching, PnP
// (docs/algorithms.md#pnp-with-three-points) and the whole tracker link on a rendered image of
// sphere targets.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/metrology/absolute_orientation.h"
#include "circlemetry/metrology/circle_pose.h"
#include "circlemetry/metrology/sphere_target.h"
#include "circlemetry/metrology/tracker_link.h"
#include "test_support.h"

namespace circlemetry {
namespace {

constexpr double kDeg = M_PI / 180.0;

Eigen::Matrix3d TestK() {
  Eigen::Matrix3d K;
  K << 4000.0, 0.0, 611.5, 0.0, 4010.0, 447.25, 0.0, 0.0, 1.0;
  return K;
}

Eigen::Matrix3d Cross(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// The tangent cone of a sphere, built from its definition: rays d at angle β to the centre C with
// sin β = R/|C|, i.e. |d × C|² = R² |d|²; mapped to pixels by K⁻ᵀ (·) K⁻¹.
Conic SphereConeInPixels(const Eigen::Matrix3d& K, const Eigen::Vector3d& C, double R) {
  const Eigen::Matrix3d M = Cross(C).transpose() * Cross(C) - R * R * Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d Ki = K.inverse();
  return Ki.transpose() * M * Ki;
}

Eigen::Vector2d Project(const Eigen::Matrix3d& K, const Eigen::Vector3d& X) {
  const Eigen::Vector3d p = K * X;
  return p.head<2>() / p.z();
}

RigidTransform SomeTrackerFromCamera() {
  return RigidTransform::FromRvecT({0.4, -1.1, 2.0}, {1500.0, -2200.0, 800.0});
}

TEST(SphereTarget, CentreFromExactConeIsExact) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Matrix3d K = TestK();
  double worst_ratio = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d C(-150 + 300 * u(rng), -150 + 300 * u(rng), 300 + 1500 * u(rng));
    const double R = 5.0 + 20.0 * u(rng);
    // The cone's information about the distance is its thin half-angle: tan²β = R²/(D² − R²) is
    // carried by matrix entries of size 1, so double rounding alone limits the relative distance
    // error to ~ε/tan²β (1e-12 for an SMR at 1 m). The test's own conic has that error too.
    const double tan2 = R * R / (C.squaredNorm() - R * R);
    const double tolerance = std::max(1e-9, 10.0 * 2.2e-16 / tan2 * C.norm());
    const Conic Q = (u(rng) < 0.5 ? -1.0 : 1.0) * SphereConeInPixels(K, C, R);
    const SphereCenterResult s = SphereCenterFromConic(Q, K, R);
    ASSERT_TRUE(s.ok()) << s.message;
    EXPECT_LT((s.center_mm - C).norm(), tolerance) << "trial " << trial;
    worst_ratio = std::max(worst_ratio, (s.center_mm - C).norm() / tolerance);
    if (C.norm() < 1000.0 && R > 12.0) {
      EXPECT_LT((s.center_mm - C).norm(), 1e-9);
    }
    EXPECT_LT((s.center_px - Project(K, C)).norm(), 1e-9);
    EXPECT_NEAR(std::sin(s.half_angle_rad), R / C.norm(), 1e-12);
    EXPECT_LT(s.cone_asymmetry, 1e-9);
    // The library's own forward model agrees with the test's.
    const Conic Ql = ImageOfSphere(K, C, R);
    const Conic Qt = Q / Q.norm();
    EXPECT_LT(std::min((Ql - Qt).norm(), (Ql + Qt).norm()), 1e-9);
  }
  RecordProperty("worst_error_over_tolerance", std::to_string(worst_ratio));
}

// The ellipse centre is pushed outwards from the image of the sphere centre
// (docs/algorithms.md#centre-from-the-tangent-cone).
TEST(SphereTarget, EllipseCentreIsEccentric) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = 2000.0;
  const double R = 19.05, D = 1000.0, alpha = 20 * kDeg;
  const Eigen::Vector3d C = D * Eigen::Vector3d(std::sin(alpha), 0, std::cos(alpha));
  const Conic Q = ImageOfSphere(K, C, R);
  const Eigen::Vector3d e = Q.inverse() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector2d ellipse_center = e.head<2>() / e.z();
  const SphereCenterResult s = SphereCenterFromConic(Q, K, R);
  ASSERT_TRUE(s.ok());
  const double shift = ellipse_center.x() - s.center_px.x();
  const double predicted =
      2000.0 * (R / D) * (R / D) * std::tan(alpha) / std::pow(std::cos(alpha), 2);
  EXPECT_NEAR(shift, predicted, 0.01 * predicted);  // 0.30 px, outwards (+x)
  EXPECT_GT(shift, 0.29);
}

TEST(SphereTarget, BadInputs) {
  const Eigen::Matrix3d K = TestK();
  Conic hyperbola = Conic::Zero();
  hyperbola.diagonal() << 1.0, -1.0, -100.0;
  EXPECT_FALSE(SphereCenterFromConic(hyperbola, K, 10).ok());
  EXPECT_FALSE(SphereCenterFromConic(Conic::Identity(), K, 10).ok());
  EXPECT_FALSE(SphereCenterFromConic(Conic::Zero(), K, 10).message.empty());
  EXPECT_THROW(SphereCenterFromConic(SphereConeInPixels(K, {0, 0, 500}, 10), K, 0.0), InputError);
  EXPECT_THROW(ImageOfSphere(K, {0, 0, 5}, 10), InputError);
  EXPECT_THROW(EstimateSphereCenter({{0, 0}, {1, 1}}, K, 10), InputError);
  // Each failure has its own status.
  EXPECT_EQ(SphereCenterFromConic(Conic::Zero(), K, 10).status, SphereCenterStatus::kBadConic);
  EXPECT_EQ(SphereCenterFromConic(hyperbola, K, 10).status, SphereCenterStatus::kNotAnEllipse);
}

TEST(TrackerLink, OptionsAreValidatedBeforeAnyWork) {
  const Eigen::Matrix3d K = TestK();
  const std::vector<TrackerTarget> targets = {
      {"a", 19.05, {0, 0, 0}}, {"b", 19.05, {100, 0, 0}}, {"c", 19.05, {0, 100, 0}}};
  auto message = [&](const std::function<void(LinkTrackerOptions&)>& set) -> std::string {
    LinkTrackerOptions o;
    set(o);
    try {
      LinkTrackerFromSilhouettes({}, K, targets, o);
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  };
  EXPECT_EQ(message([](LinkTrackerOptions& o) { o.detector.min_radius_px = -1; }),
            "sphere detector options: min_radius_px must be a positive number, got -1");
  EXPECT_EQ(message([](LinkTrackerOptions& o) { o.matching.min_rms_ratio = 0.5; }),
            "point match options: min_rms_ratio must be in [1, 1e+09], got 0.5");
  EXPECT_EQ(message([](LinkTrackerOptions& o) { o.tracker_sigma_mm = std::nan(""); }),
            "tracker link options: tracker_sigma_mm must be a number ≥ 0, got nan");
  // Valid options reach the data: no silhouettes is a status, not an exception.
  LinkTrackerOptions valid;
  const LinkTrackerResult r = LinkTrackerFromSilhouettes({}, K, targets, valid);
  EXPECT_EQ(r.status, LinkTrackerStatus::kTooFewSpheres) << r.message;
  EXPECT_FALSE(r.ok());
}

TEST(AbsoluteOrientation, ThreeSpheresGiveTheUniqueExactTransform) {
  const RigidTransform truth = SomeTrackerFromCamera();
  const std::vector<Eigen::Vector3d> cam = {{-120, -80, 520}, {130, -70, 560}, {-30, 110, 610}};
  std::vector<Eigen::Vector3d> trk;
  for (const auto& p : cam) trk.push_back(truth * p);
  const AbsoluteOrientationSummary s = FitAbsoluteOrientation(cam, trk);
  EXPECT_LT((s.to_from_from.R - truth.R).norm(), 1e-12);
  EXPECT_LT((s.to_from_from.t - truth.t).norm(), 1e-9);
  EXPECT_LT(s.rms_mm, 1e-9);
  // Unique: of the 6 ways to pair the points, only the right one is rigid.
  const PointMatch m = MatchPointsToTargets(3, trk, [&](int d, int) { return cam[d]; });
  EXPECT_FALSE(m.ambiguous) << m.message;
  EXPECT_EQ(m.target_of_detection, (std::vector<int>{0, 1, 2}));
  EXPECT_GT(m.second_best_rms_mm, 1.0);
  // Whereas P3P on the same three points, seen as pixels, has several exact solutions
  // (docs/algorithms.md#pnp-with-three-points).
  const Eigen::Matrix3d K = TestK();
  const RigidTransform cam_from_trk = truth.Inverse();
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t i = 0; i < 3; ++i) {
    obj.emplace_back(trk[i].x(), trk[i].y(), trk[i].z());
    const Eigen::Vector2d px = Project(K, cam_from_trk * trk[i]);
    img.emplace_back(px.x(), px.y());
  }
  cv::Mat Kcv = (cv::Mat_<double>(3, 3) << K(0, 0), 0, K(0, 2), 0, K(1, 1), K(1, 2), 0, 0, 1);
  std::vector<cv::Mat> rvecs, tvecs;
  const int n = cv::solveP3P(obj, img, Kcv, cv::noArray(), rvecs, tvecs, cv::SOLVEPNP_P3P);
  EXPECT_GE(n, 2) << "P3P was expected to be ambiguous for this configuration";
  // ...and PnP refuses three points with a message that says why.
  std::vector<Eigen::Vector2d> px3;
  for (const auto& p : img) px3.emplace_back(p.x, p.y);
  try {
    SolvePnPRefined(trk, px3, K);
    ADD_FAILURE() << "PnP with 3 points must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("absolute orientation"), std::string::npos) << e.what();
  }
}

TEST(AbsoluteOrientation, BadInputs) {
  const std::vector<Eigen::Vector3d> two = {{0, 0, 0}, {1, 0, 0}};
  EXPECT_THROW(SolveAbsoluteOrientation(two, two), InputError);
  const std::vector<Eigen::Vector3d> line = {{0, 0, 0}, {1, 1, 1}, {2, 2, 2}, {5, 5, 5}};
  EXPECT_THROW(SolveAbsoluteOrientation(line, line), InputError);
  const std::vector<Eigen::Vector3d> tri = {{0, 0, 0}, {100, 0, 0}, {0, 50, 0}};
  EXPECT_THROW(SolveAbsoluteOrientation(tri, line), InputError);
  std::vector<Eigen::Vector3d> bad = tri;
  bad[1].x() = NAN;
  EXPECT_THROW(SolveAbsoluteOrientation(bad, tri), InputError);
  AbsoluteOrientationOptions o;
  o.from_covariance = {Eigen::Matrix3d::Identity()};
  EXPECT_THROW(FitAbsoluteOrientation(tri, tri, o), InputError);
}

// The 6-dof covariance (inverse Fisher information with known point covariances) against the
// spread of refits on noisy tracker coordinates.
TEST(AbsoluteOrientation, CovarianceMatchesMonteCarlo) {
  const RigidTransform truth = SomeTrackerFromCamera();
  const std::vector<Eigen::Vector3d> cam = {
      {-120, -80, 520}, {130, -70, 560}, {-30, 110, 610}, {90, 120, 500}};
  const double sigma = 0.05;
  AbsoluteOrientationOptions o;
  o.to_covariance.assign(cam.size(), sigma * sigma * Eigen::Matrix3d::Identity());
  std::mt19937 rng(2);
  std::normal_distribution<double> g(0.0, sigma);
  Eigen::Matrix<double, 6, 6> predicted;
  std::vector<Eigen::Matrix<double, 6, 1>> samples;
  for (int trial = 0; trial < 400; ++trial) {
    std::vector<Eigen::Vector3d> trk;
    for (const auto& p : cam) trk.push_back(truth * p + Eigen::Vector3d(g(rng), g(rng), g(rng)));
    const AbsoluteOrientationSummary s = FitAbsoluteOrientation(cam, trk, o);
    ASSERT_TRUE(s.covariance_ok) << s.message;
    if (trial == 0) predicted = s.covariance;
    Eigen::Matrix<double, 6, 1> x;
    x << s.to_from_from.rvec(), s.to_from_from.t;
    samples.push_back(x);
  }
  Eigen::Matrix<double, 6, 1> mean = Eigen::Matrix<double, 6, 1>::Zero();
  for (const auto& x : samples) mean += x;
  mean /= samples.size();
  Eigen::Matrix<double, 6, 6> mc = Eigen::Matrix<double, 6, 6>::Zero();
  for (const auto& x : samples) mc += (x - mean) * (x - mean).transpose();
  mc /= samples.size() - 1;
  for (int k = 0; k < 6; ++k) {
    EXPECT_NEAR(std::sqrt(mc(k, k)), std::sqrt(predicted(k, k)), 0.3 * std::sqrt(predicted(k, k)))
        << "parameter " << k;
  }
}

TEST(TargetMatching, ShuffledDetectionsAndAnExtraTarget) {
  const RigidTransform truth = SomeTrackerFromCamera();
  const std::vector<Eigen::Vector3d> cam = {
      {-120, -80, 520}, {130, -70, 560}, {-30, 110, 610}, {90, 120, 500}};
  std::vector<Eigen::Vector3d> trk;
  for (const auto& p : cam) trk.push_back(truth * p);
  trk.push_back(truth * Eigen::Vector3d(0, 0, 900));  // listed but not seen
  const std::vector<int> order = {2, 0, 3, 1};        // detection d is target order[d]
  const PointMatch m = MatchPointsToTargets(4, trk, [&](int d, int) { return cam[order[d]]; });
  EXPECT_FALSE(m.ambiguous) << m.message;
  EXPECT_EQ(m.target_of_detection, order);
  EXPECT_LT(m.rms_mm, 1e-9);
  EXPECT_THROW(MatchPointsToTargets(2, trk, [&](int d, int) { return cam[d]; }), InputError);
  EXPECT_THROW(
      MatchPointsToTargets(4, {trk[0], trk[1], trk[2]}, [&](int d, int) { return cam[d]; }),
      InputError);
}

TEST(TargetMatching, EquilateralLayoutIsAmbiguous) {
  std::vector<Eigen::Vector3d> cam;
  for (int k = 0; k < 3; ++k) {
    const double a = 2 * M_PI * k / 3;
    cam.emplace_back(100 * std::cos(a), 100 * std::sin(a), 600);
  }
  std::vector<Eigen::Vector3d> trk;
  for (const auto& p : cam) trk.push_back(SomeTrackerFromCamera() * p);
  const PointMatch m = MatchPointsToTargets(3, trk, [&](int d, int) { return cam[d]; });
  EXPECT_TRUE(m.ambiguous);
  EXPECT_NE(m.message.find("symmetric"), std::string::npos) << m.message;
}

TEST(Pnp, SixPointsRecoverThePose) {
  const Eigen::Matrix3d K = TestK();
  const RigidTransform cam_from_obj = SomeTrackerFromCamera().Inverse();
  const RigidTransform trk_from_cam = SomeTrackerFromCamera();
  const std::vector<Eigen::Vector3d> cam = {{-120, -80, 520}, {130, -70, 560}, {-30, 110, 610},
                                            {90, 120, 500},   {10, -20, 700},  {-140, 60, 540}};
  std::vector<Eigen::Vector3d> obj;
  std::vector<Eigen::Vector2d> px;
  for (const auto& p : cam) {
    obj.push_back(trk_from_cam * p);
    px.push_back(Project(K, p));
  }
  const PnpSummary s = SolvePnPRefined(obj, px, K);
  EXPECT_LT((s.camera_from_object.R - cam_from_obj.R).norm(), 1e-9);
  EXPECT_LT((s.camera_from_object.t - cam_from_obj.t).norm(), 1e-6);
  EXPECT_LT(s.rms_px, 1e-8);
  EXPECT_THROW(SolvePnPRefined({obj[0], obj[1]}, {px[0], px[1]}, K), InputError);
  EXPECT_THROW(SolvePnPRefined(obj, {px[0]}, K), InputError);
}

TEST(TrackerLinkFiles, TargetsAndLinkRoundTrip) {
  const std::string dir = testing::ScratchDir("link_files");
  const std::vector<TrackerTarget> targets = {
      {"A", 19.05, {1, 2, 3}}, {"B", 19.05, {100, 2, 3}}, {"C", 6.35, {1, 80, 3}}};
  WriteTargetsJson(dir + "/targets.json", targets);
  const auto back = ReadTargetsJson(dir + "/targets.json");
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(back[2].name, "C");
  EXPECT_DOUBLE_EQ(back[2].radius_mm, 6.35);
  EXPECT_EQ(back[1].tracker_mm, targets[1].tracker_mm);

  TrackerLink link;
  link.tracker_from_camera = SomeTrackerFromCamera();
  link.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-6;
  link.covariance_ok = true;
  link.rms_mm = 0.004;
  link.targets.push_back(
      {"A", 19.05, {1, 2, 3}, {4, 5, 600}, {10, 20}, {0.001, 0, 0}, Eigen::Matrix3d::Identity()});
  WriteLinkJson(dir + "/link.json", link);
  const TrackerLink l2 = ReadLinkJson(dir + "/link.json");
  EXPECT_LT((l2.tracker_from_camera.R - link.tracker_from_camera.R).norm(), 1e-12);
  EXPECT_LT((l2.tracker_from_camera.t - link.tracker_from_camera.t).norm(), 1e-9);
  EXPECT_TRUE(l2.covariance_ok);
  EXPECT_DOUBLE_EQ(l2.covariance(3, 3), 1e-6);
  ASSERT_EQ(l2.targets.size(), 1u);
  EXPECT_EQ(l2.targets[0].camera_mm, link.targets[0].camera_mm);

  EXPECT_THROW(ParseTargetsJson("{\"format\": \"x\", \"targets\": []}"), InputError);
  EXPECT_THROW(ParseTargetsJson("not json"), InputError);
  EXPECT_THROW(ParseTargetsJson(R"({"format": "circlemetry.targets/1", "targets": [
      {"name": "A", "radius_mm": 19.05, "tracker_mm": [0, 0, 0]},
      {"name": "A", "radius_mm": 19.05, "tracker_mm": [1, 0, 0]},
      {"name": "B", "radius_mm": 19.05, "tracker_mm": [0, 1, 0]}]})"),
               InputError);  // duplicate name
  EXPECT_THROW(ParseTargetsJson(R"({"format": "circlemetry.targets/1", "targets": [
      {"name": "A", "radius_mm": -1, "tracker_mm": [0, 0, 0]}]})"),
               InputError);
  try {
    ParseTargetsJson(R"({"format": "circlemetry.targets/1", "targets": [{"name": "A"}]})",
                     "t.json");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("t.json: targets[0]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadLinkJson(dir + "/missing.json"), InputError);
}

// --- Image level ------------------------------------------------------------------------------

struct Sphere {
  Eigen::Vector3d center;
  double radius;
};

// Renders bright spheres on a dark background through the camera (distortion included): every
// pixel is the mean of 8×8 sub-samples near the silhouette, then a Gaussian blur.
cv::Mat RenderSpheres(const Camera& camera, const std::vector<Sphere>& spheres, double blur_px) {
  cv::Mat img(camera.height(), camera.width(), CV_64F, cv::Scalar(40.0));
  const Eigen::Matrix3d K = camera.K();
  for (const Sphere& s : spheres) {
    const Conic Q = ImageOfSphere(K, s.center, s.radius);  // inside: xᵀQx < 0
    const Eigen::Vector2d c = camera.DistortPixel(Project(K, s.center));
    const double rho = K(0, 0) * s.radius / s.center.z() * 1.3 + 4;
    auto inside = [&](double u, double v) {
      const Eigen::Vector2d p = camera.UndistortPixel({u, v});
      return p.homogeneous().dot(Q * p.homogeneous()) < 0.0;
    };
    for (int v = std::max(0, int(c.y() - rho)); v < std::min(img.rows, int(c.y() + rho)); ++v) {
      for (int u = std::max(0, int(c.x() - rho)); u < std::min(img.cols, int(c.x() + rho)); ++u) {
        const Eigen::Vector2d ideal = camera.UndistortPixel({double(u), double(v)});
        const Eigen::Vector3d x = ideal.homogeneous();
        const Eigen::Vector3d gq = Q * x;
        const double dist = x.dot(gq) / (2 * std::hypot(gq.x(), gq.y()));
        if (dist < -1.5) {
          img.at<double>(v, u) = 200.0;
        } else if (dist < 1.5) {
          int in = 0;
          for (int j = 0; j < 8; ++j) {
            for (int i = 0; i < 8; ++i)
              in += inside(u + (i + 0.5) / 8 - 0.5, v + (j + 0.5) / 8 - 0.5);
          }
          img.at<double>(v, u) = 40.0 + 160.0 * in / 64.0;
        }
      }
    }
  }
  cv::GaussianBlur(img, img, cv::Size(0, 0), blur_px);
  cv::Mat out;
  img.convertTo(out, CV_16U, 100.0);  // keep sub-DN levels: 16-bit with 1/100 DN steps
  return out;
}

Camera TestCamera() {
  return Camera(LensModelId::kOpenCV5, 1224, 896,
                {4000.0, 4010.0, 611.5, 447.25, -0.08, 0.05, 0.0002, -0.0001, 0.0});
}

TEST(SphereDetection, FindsRenderedSpheresAndRecoversCentres) {
  const Camera camera = TestCamera();
  const std::vector<Sphere> spheres = {
      {{-60, -40, 520}, 12.7}, {{70, -35, 560}, 12.7}, {{-15, 55, 610}, 12.7}};
  const cv::Mat img = RenderSpheres(camera, spheres, 0.8);
  // Signed distance error (mm) of every found sphere, with and without the blur-curvature
  // correction of the edge points.
  auto depth_errors = [&](bool correct) {
    SphereDetectorOptions o;
    o.correct_blur_curvature = correct;
    const std::vector<DetectedSphere> found = DetectSpheres(img, camera, o);
    EXPECT_EQ(found.size(), 3u);
    std::vector<double> errors;
    for (const DetectedSphere& d : found) {
      EXPECT_LT(d.fit.rms_residual_px, 0.05);  // the 8×8 supersampling's quantisation
      if (correct) {
        EXPECT_NEAR(d.blur_sigma_px, std::sqrt(0.8 * 0.8 + 1.0 / 12.0), 0.15);
      }
      const SphereCenterEstimate e = EstimateSphereCenter(d.edge_ideal_px, camera.K(), 12.7);
      EXPECT_TRUE(e.ok()) << e.center.message;
      const Sphere* nearest = &spheres[0];
      for (const Sphere& s : spheres) {
        if ((e.center.center_mm - s.center).norm() <
            (e.center.center_mm - nearest->center).norm()) {
          nearest = &s;
        }
      }
      const Eigen::Vector3d err = e.center.center_mm - nearest->center;
      EXPECT_LT(err.norm(), correct ? 0.03 : 0.1);
      // Lateral error is far smaller than depth error.
      EXPECT_LT((err - err.dot(nearest->center.normalized()) * nearest->center.normalized()).norm(),
                0.005);
      errors.push_back(err.dot(nearest->center.normalized()));
    }
    return errors;
  };
  const std::vector<double> corrected = depth_errors(true), raw = depth_errors(false);
  double mean_corrected = 0.0, mean_raw = 0.0;
  for (size_t i = 0; i < raw.size(); ++i) {
    mean_corrected += corrected[i] / raw.size();
    mean_raw += raw[i] / raw.size();
  }
  // Without the correction the silhouette is too small, so every sphere comes out too far.
  for (double e : raw) EXPECT_GT(e, 0.0);
  EXPECT_LT(std::abs(mean_corrected), 0.5 * mean_raw);
  RecordProperty("mean_depth_error_corrected_mm", std::to_string(mean_corrected));
  RecordProperty("mean_depth_error_raw_mm", std::to_string(mean_raw));
  EXPECT_THROW(DetectSpheres(cv::Mat(), camera), InputError);
  EXPECT_THROW(DetectSpheres(cv::Mat(10, 10, CV_8U, cv::Scalar(0)), camera), InputError);
}

// Acceptance (issue 4): the link from a rendered target image, exact tracker coordinates; a gear
// pose measured in the camera is mapped to the tracker frame within 0.01 mm and 0.01°.
TEST(TrackerLinkAcceptance, GearPoseInTrackerFrameFromRenderedSpheres) {
  const Camera camera = TestCamera();
  const RigidTransform truth = SomeTrackerFromCamera();
  const std::vector<Sphere> spheres = {
      {{-55, -30, 540}, 19.05}, {{60, -28, 580}, 19.05}, {{-20, 45, 620}, 19.05}};
  std::vector<TrackerTarget> targets;
  for (size_t i = 0; i < spheres.size(); ++i) {
    targets.push_back(
        {std::string(1, char('A' + i)), spheres[i].radius, truth * spheres[i].center});
  }
  const cv::Mat img = RenderSpheres(camera, spheres, 0.8);
  const LinkTrackerResult r = LinkTrackerFromImage(img, camera, targets);
  ASSERT_TRUE(r.ok()) << r.message;
  EXPECT_EQ(r.link.targets.size(), 3u);
  for (size_t i = 0; i < r.link.targets.size(); ++i) {
    const auto& t = r.link.targets[i];
    const Sphere& s = spheres[t.name[0] - 'A'];
    EXPECT_LT((t.camera_mm - s.center).norm(), 0.05) << t.name;
    EXPECT_LT((t.center_px - camera.DistortPixel(Project(camera.K(), s.center))).norm(), 0.02);
  }
  EXPECT_TRUE(r.link.covariance_ok);

  // A gear between the spheres, its pose from the exact conic.
  const Eigen::Vector3d C(5, 0, 580), n = Eigen::Vector3d(0.2, -0.25, 1).normalized();
  const CirclePoseResult pose =
      CirclePoseFromConic(ImageOfCircle3d(camera.K(), C, n, 40), camera.K(), 40);
  ASSERT_TRUE(pose.ok());
  const CirclePose& p =
      pose.candidates[pose.candidates[0].normal.dot(n) > pose.candidates[1].normal.dot(n) ? 0 : 1];
  const TrackerCirclePose tp = TransformCirclePoseToTracker(r.link, p);
  const double center_err = (tp.center_mm - truth * C).norm();
  const double normal_err_deg = std::acos(std::min(1.0, tp.normal.dot(truth.R * n))) / kDeg;
  RecordProperty("tracker_center_err_mm", std::to_string(center_err));
  RecordProperty("tracker_normal_err_deg", std::to_string(normal_err_deg));
  EXPECT_LT(center_err, 0.01);
  EXPECT_LT(normal_err_deg, 0.01);
  // The propagated uncertainty is of the size of the error (not zero, not absurd).
  EXPECT_GT(tp.center_cov_mm2.trace(), 0.0);
  EXPECT_LT(std::sqrt(tp.center_cov_mm2.trace()), 0.1);
}

// The CLI end to end: files in, link.json out; and a clear failure on a bad targets file.
TEST(TrackerLinkCli, WritesLinkJson) {
  const std::string dir = testing::ScratchDir("link_cli");
  const Camera camera = TestCamera();
  const RigidTransform truth = SomeTrackerFromCamera();
  const std::vector<Sphere> spheres = {
      {{-55, -30, 540}, 19.05}, {{60, -28, 580}, 19.05}, {{-20, 45, 620}, 19.05}};
  std::vector<TrackerTarget> targets;
  for (size_t i = 0; i < spheres.size(); ++i) {
    targets.push_back({"T" + std::to_string(i), spheres[i].radius, truth * spheres[i].center});
  }
  CameraFile cf;
  cf.camera = camera;
  WriteCameraJson(dir + "/camera.json", cf);
  WriteTargetsJson(dir + "/targets.json", targets);
  ASSERT_TRUE(cv::imwrite(dir + "/targets.png", RenderSpheres(camera, spheres, 0.8)));
  const std::string tool = std::string(CIRCLEMETRY_BINARY_DIR) + "/bin/link_tracker";
  const std::string cmd = tool + " --camera " + dir + "/camera.json --targets " + dir +
                          "/targets.json --out " + dir + "/link.json " + dir + "/targets.png > " +
                          dir + "/log.txt 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const TrackerLink link = ReadLinkJson(dir + "/link.json");
  EXPECT_LT((link.tracker_from_camera.t - truth.t).norm(), 0.05);
  EXPECT_LT((link.tracker_from_camera.R - truth.R).norm(), 1e-4);
  EXPECT_EQ(link.targets.size(), 3u);
  EXPECT_TRUE(link.covariance_ok);
  // Two targets only: the tool refuses with a message naming the file, exit code 2.
  WriteFileAtomic(dir + "/two.json", R"({"format": "circlemetry.targets/1", "targets": [
      {"name": "A", "radius_mm": 19.05, "tracker_mm": [0, 0, 0]},
      {"name": "B", "radius_mm": 19.05, "tracker_mm": [1, 0, 0]}]})");
  const std::string bad = tool + " --camera " + dir + "/camera.json --targets " + dir +
                          "/two.json --out " + dir + "/link2.json " + dir + "/targets.png > " +
                          dir + "/log2.txt 2>&1";
  const int rc = std::system(bad.c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 2);
  EXPECT_NE(ReadTextFile(dir + "/log2.txt").find("two.json"), std::string::npos);
}

TEST(TrackerLink, ExactLinkMapsPoseExactly) {
  TrackerLink link;
  link.tracker_from_camera = SomeTrackerFromCamera();
  const CirclePose p{{10, 20, 600}, Eigen::Vector3d(0.1, 0.2, 1).normalized(), {0, 0}};
  CirclePoseCovariance cov;
  cov.center_cov_mm2 = Eigen::Vector3d(1e-4, 1e-4, 4e-3).asDiagonal();
  const TrackerCirclePose t = TransformCirclePoseToTracker(link, p, cov);
  EXPECT_LT((t.center_mm - link.tracker_from_camera * p.center_mm).norm(), 1e-12);
  EXPECT_LT((t.normal - link.tracker_from_camera.R * p.normal).norm(), 1e-12);
  EXPECT_NEAR(t.center_cov_mm2.trace(), cov.center_cov_mm2.trace(), 1e-15);
  // With a link covariance the mapped uncertainty grows.
  link.covariance = Eigen::Matrix<double, 6, 6>::Identity() * 1e-8;
  link.covariance_ok = true;
  EXPECT_GT(TransformCirclePoseToTracker(link, p, cov).center_cov_mm2.trace(),
            cov.center_cov_mm2.trace());
}

}  // namespace
}  // namespace circlemetry
