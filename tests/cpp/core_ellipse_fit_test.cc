// Ellipse fitters: exact recovery, bias ordering and KCR efficiency in a quick Monte Carlo, a
// per-point reference implementation of HyperLS (checks the one-pass moment algebra), OpenCV's AMS
// (= Taubin) on the same points, and every bad-input status.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <random>

#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/errors.h"

namespace circlemetry {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

const EllipseFitMethod kAllMethods[] = {EllipseFitMethod::kLeastSquares, EllipseFitMethod::kTaubin,
                                        EllipseFitMethod::kHyperLS, EllipseFitMethod::kFitzgibbon,
                                        EllipseFitMethod::kHyperRenormalization};

Eigen::Vector2d PointOnEllipse(const EllipseParams& e, double t) {
  const double c = std::cos(e.angle_rad), s = std::sin(e.angle_rad);
  const double x = e.a * std::cos(t), y = e.b * std::sin(t);
  return {e.cx + c * x - s * y, e.cy + s * x + c * y};
}

std::vector<Eigen::Vector2d> Arc(const EllipseParams& e, int n, double t0, double t1) {
  std::vector<Eigen::Vector2d> p(n);
  for (int k = 0; k < n; ++k) p[k] = PointOnEllipse(e, t0 + (t1 - t0) * k / (n - 1));
  return p;
}

EllipseFitResult Fit(const std::vector<Eigen::Vector2d>& p, EllipseFitMethod m) {
  EllipseFitOptions o;
  o.method = m;
  return FitEllipse(p, o);
}

// θ in the convention of docs/algorithms.md#accuracy-of-the-fitters (f0 = 600, the caller's
// origin), unit norm.
Vec6 ThetaF0(const Conic& Q, double f0 = 600.0) {
  Vec6 th;
  th << Q(0, 0), Q(0, 1), Q(1, 1), Q(0, 2) / f0, Q(1, 2) / f0, Q(2, 2) / (f0 * f0);
  return th.normalized();
}

TEST(EllipseFit, MethodNamesRoundTrip) {
  for (auto m : kAllMethods) EXPECT_EQ(EllipseFitMethodFromString(ToString(m)), m);
  EXPECT_THROW(EllipseFitMethodFromString("hyperls"), InputError);
  EXPECT_EQ(ToString(EllipseFitStatus::kNotAnEllipse), "not_an_ellipse");
}

TEST(EllipseFit, EveryMethodRecoversExactEllipses) {
  const std::vector<EllipseParams> ellipses = {
      {4608.3, 3499.7, 3300.0, 3100.0, 0.2},  // the gear addendum on a 64 Mpx frame
      {120.0, -40.0, 100.0, 50.0, -1.1},
      {2000.0, 1500.0, 12.0, 4.0, 1.5},  // a small, thin board-circle image far from 0
      {0.0, 0.0, 7.0, 7.0, 0.0}};
  for (const auto& e : ellipses) {
    for (const auto& [n, arc] :
         std::vector<std::pair<int, double>>{{5, 2 * kPi}, {31, kPi}, {400, 2 * kPi}, {50, 1.5}}) {
      const auto pts = Arc(e, n, 0.3, 0.3 + arc * (n == 5 || arc == 2 * kPi ? (n - 1.0) / n : 1.0));
      const Conic truth = ConicFromEllipse(e);
      for (auto m : kAllMethods) {
        const EllipseFitResult r = Fit(pts, m);
        SCOPED_TRACE(ToString(m) + " n=" + std::to_string(n) + " a=" + std::to_string(e.a));
        ASSERT_TRUE(r.ok()) << r.message;
        EXPECT_EQ(r.num_points, n);
        EXPECT_NEAR(r.conic.norm(), 1.0, 1e-14);
        EXPECT_LT(ConicAngle(r.conic, truth), 1e-10);
        EXPECT_LT(r.rms_residual_px, 1e-7 * e.a);
        EXPECT_NEAR(r.ellipse.cx, e.cx, 1e-8 * e.a);
        EXPECT_NEAR(r.ellipse.cy, e.cy, 1e-8 * e.a);
        EXPECT_NEAR(r.ellipse.a, e.a, 1e-8 * e.a);
        EXPECT_NEAR(r.ellipse.b, e.b, 1e-8 * e.a);
      }
    }
  }
}

// HyperLS written out per point exactly as docs/algorithms.md#hyperls states it (raw sums, the
// Cholesky-based generalized eigenproblem of docs/algorithms.md#solving-the-eigenproblem), in the
// same normalised coordinates as the library.
Conic ReferenceHyperLS(const std::vector<Eigen::Vector2d>& pts) {
  const double n = pts.size();
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& p : pts) c += p;
  c /= n;
  double ms = 0;
  for (const auto& p : pts) ms += (p - c).squaredNorm();
  const double s = std::sqrt(ms / n);
  std::vector<Vec6> xi;
  std::vector<Mat6> V0;
  for (const auto& p : pts) {
    const double x = (p.x() - c.x()) / s, y = (p.y() - c.y()) / s;
    xi.push_back((Vec6() << x * x, 2 * x * y, y * y, 2 * x, 2 * y, 1).finished());
    Mat6 V;
    V << x * x, x * y, 0, x, 0, 0, x * y, x * x + y * y, x * y, y, x, 0, 0, x * y, y * y, 0, y, 0,
        x, y, 0, 1, 0, 0, 0, x, y, 0, 1, 0, 0, 0, 0, 0, 0, 0;
    V0.push_back(4 * V);
  }
  Mat6 M = Mat6::Zero();
  for (const auto& v : xi) M += v * v.transpose() / n;
  Eigen::SelfAdjointEigenSolver<Mat6> eig(M);
  Mat6 M5 = Mat6::Zero();
  for (int k = 1; k < 6; ++k)
    M5 += eig.eigenvectors().col(k) * eig.eigenvectors().col(k).transpose() / eig.eigenvalues()(k);
  const Vec6 e = (Vec6() << 1, 0, 1, 0, 0, 0).finished();
  Mat6 N = Mat6::Zero();
  for (size_t a = 0; a < xi.size(); ++a) {
    N += (V0[a] + xi[a] * e.transpose() + e * xi[a].transpose()) / n;
    const Mat6 T = V0[a] * M5 * xi[a] * xi[a].transpose();
    N -= (xi[a].dot(M5 * xi[a]) * V0[a] + T + T.transpose()) / (n * n);
  }
  Eigen::GeneralizedSelfAdjointEigenSolver<Mat6> ges(N, M);
  const int k = std::abs(ges.eigenvalues()(5)) > std::abs(ges.eigenvalues()(0)) ? 5 : 0;
  const Vec6 th = ges.eigenvectors().col(k);
  Conic Qn;
  Qn << th(0), th(1), th(3), th(1), th(2), th(4), th(3), th(4), th(5);
  Eigen::Matrix3d Tn = Eigen::Matrix3d::Identity() / s;
  Tn(2, 2) = 1;
  Tn(0, 2) = -c.x() / s;
  Tn(1, 2) = -c.y() / s;
  return Tn.transpose() * Qn * Tn;
}

TEST(EllipseFit, OnePassHyperLSEqualsPerPointFormula) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0.0, 1.0);
  const EllipseParams e{812.0, 433.0, 150.0, 60.0, 0.7};
  for (double arc : {kPi, 2 * kPi, 1.2}) {
    auto pts = Arc(e, 60, 0.0, arc);
    for (auto& p : pts) p += Eigen::Vector2d(g(rng), g(rng));
    const EllipseFitResult r = Fit(pts, EllipseFitMethod::kHyperLS);
    EXPECT_LT(ConicAngle(r.conic, ReferenceHyperLS(pts)), 1e-10) << "arc " << arc;
  }
}

TEST(EllipseFit, TaubinMatchesOpenCVFitEllipseAMS) {
  // AMS minimises the same Rayleigh quotient as Taubin (docs/algorithms.md#other-fitters); OpenCV
  // returns floats.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 0.7);
  const EllipseParams e{640.0, 480.0, 180.0, 95.0, -0.4};
  for (double arc : {2 * kPi, 0.75 * 2 * kPi}) {
    std::vector<cv::Point2f> cv_pts;
    std::vector<Eigen::Vector2d> pts;
    for (const auto& p : Arc(e, 80, 0.1, 0.1 + arc)) {
      cv_pts.emplace_back(float(p.x() + g(rng)), float(p.y() + g(rng)));
      pts.emplace_back(cv_pts.back().x, cv_pts.back().y);  // identical data for both
    }
    const cv::RotatedRect ams = cv::fitEllipseAMS(cv_pts);
    const EllipseFitResult taubin = Fit(pts, EllipseFitMethod::kTaubin);
    ASSERT_TRUE(taubin.ok());
    EXPECT_NEAR(taubin.ellipse.cx, ams.center.x, 2e-4);
    EXPECT_NEAR(taubin.ellipse.cy, ams.center.y, 2e-4);
    const double a_cv = std::max(ams.size.width, ams.size.height) / 2.0;
    const double b_cv = std::min(ams.size.width, ams.size.height) / 2.0;
    EXPECT_NEAR(taubin.ellipse.a, a_cv, 2e-4);
    EXPECT_NEAR(taubin.ellipse.b, b_cv, 2e-4);
  }
}

TEST(EllipseFit, IsCovariantUnderTranslationAndScale) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 0.5);
  auto pts = Arc({50, 30, 40, 25, 0.3}, 40, 0.0, 4.0);
  for (auto& p : pts) p += Eigen::Vector2d(g(rng), g(rng));
  std::vector<Eigen::Vector2d> moved;
  for (const auto& p : pts) moved.push_back(3.0 * p + Eigen::Vector2d(5000, 3500));
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity() * 3.0;
  S(2, 2) = 1;
  S(0, 2) = 5000;
  S(1, 2) = 3500;
  for (auto m : kAllMethods) {
    const Conic q = Fit(pts, m).conic, q_moved = Fit(moved, m).conic;
    EXPECT_LT(ConicAngle(TransformConic(q, S), q_moved), 1e-9) << ToString(m);
  }
}

struct McStats {
  double rms = 0, bias = 0, center_rms = 0;
};

// The reference case of docs/algorithms.md#accuracy-of-the-fitters (semi-axes 100 and 50, 31
// points on a half ellipse), fixed seed.
std::vector<McStats> MonteCarlo(double sigma, int trials, const std::vector<EllipseFitMethod>& ms,
                                KcrBound* kcr) {
  const EllipseParams truth{0, 0, 100, 50, 0};
  const auto true_pts = Arc(truth, 31, 0.0, kPi);
  *kcr = ComputeKcrBound(truth, true_pts, sigma);
  const Vec6 th_true = ThetaF0(ConicFromEllipse(truth));
  const Mat6 P = Mat6::Identity() - th_true * th_true.transpose();
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> g(0.0, sigma);
  std::vector<Vec6> sum(ms.size(), Vec6::Zero());
  std::vector<McStats> st(ms.size());
  for (int t = 0; t < trials; ++t) {
    auto pts = true_pts;
    for (auto& p : pts) p += Eigen::Vector2d(g(rng), g(rng));
    for (size_t m = 0; m < ms.size(); ++m) {
      const auto r = Fit(pts, ms[m]);
      Vec6 th = ThetaF0(r.conic);
      if (th.dot(th_true) < 0) th = -th;
      sum[m] += P * th;
      st[m].rms += (P * th).squaredNorm();
      st[m].center_rms += (ConicCenter(r.conic) - truth.center()).squaredNorm();
    }
  }
  for (size_t m = 0; m < ms.size(); ++m) {
    st[m].rms = std::sqrt(st[m].rms / trials);
    st[m].center_rms = std::sqrt(st[m].center_rms / trials);
    st[m].bias = (sum[m] / trials).norm();
  }
  return st;
}

TEST(EllipseFit, NoisyBiasOrderingAndKcrEfficiency) {
  const std::vector<EllipseFitMethod> ms = {
      EllipseFitMethod::kLeastSquares, EllipseFitMethod::kHyperLS,
      EllipseFitMethod::kHyperRenormalization, EllipseFitMethod::kFitzgibbon};
  KcrBound kcr;
  const auto st = MonteCarlo(1.0, 400, ms, &kcr);
  const McStats &ls = st[0], &hyper = st[1], &renorm = st[2], &fitz = st[3];
  // Bias: LS ≫ Fitzgibbon ≫ HyperLS (whose bias is at the Monte Carlo floor rms/√400).
  EXPECT_GT(ls.bias, 8.0 * hyper.bias);
  EXPECT_GT(fitz.bias, 3.0 * hyper.bias);
  EXPECT_LT(hyper.bias, 3.0 * hyper.rms / std::sqrt(400.0));
  // Accuracy: every method is above the bound, hyper-renormalisation reaches it.
  EXPECT_NEAR(kcr.theta_rms, 0.01469, 0.00002);  // docs/algorithms.md#accuracy-of-the-fitters
  EXPECT_GT(hyper.rms, 0.97 * kcr.theta_rms);
  EXPECT_LT(hyper.rms, 1.12 * kcr.theta_rms);
  EXPECT_LT(renorm.rms, 1.05 * kcr.theta_rms);
  EXPECT_GT(ls.rms, 1.2 * kcr.theta_rms);
  EXPECT_LT(hyper.center_rms, 1.12 * kcr.center_rms_px);
  EXPECT_GT(hyper.center_rms, 0.9 * kcr.center_rms_px);
}

TEST(EllipseFit, HyperLSNearKcrAtSmallSigma) {
  // HyperLS shares LS's first-order covariance, a few % above the bound on this arc; the
  // hyper-renormalisation reaches it. Monte Carlo noise with 400 trials: ≈ 3.5%.
  KcrBound kcr;
  const auto st = MonteCarlo(
      0.2, 400, {EllipseFitMethod::kHyperLS, EllipseFitMethod::kHyperRenormalization}, &kcr);
  EXPECT_NEAR(st[0].rms / kcr.theta_rms, 1.0, 0.12);
  EXPECT_NEAR(st[0].center_rms / kcr.center_rms_px, 1.0, 0.15);
  EXPECT_NEAR(st[1].rms / kcr.theta_rms, 1.0, 0.06);
  EXPECT_NEAR(st[1].center_rms / kcr.center_rms_px, 1.0, 0.08);
}

TEST(EllipseFit, KcrBoundScalesAndRejectsBadInput) {
  const EllipseParams truth{0, 0, 100, 50, 0};
  const auto pts = Arc(truth, 31, 0.0, kPi);
  const KcrBound a = ComputeKcrBound(truth, pts, 0.5), b = ComputeKcrBound(truth, pts, 1.0);
  EXPECT_NEAR(b.theta_rms, 2 * a.theta_rms, 1e-15);
  EXPECT_NEAR(b.center_rms_px, 2 * a.center_rms_px, 1e-12);
  EXPECT_NEAR(a.theta_rms, 0.00735, 0.00001);  // docs/algorithms.md#accuracy-of-the-fitters
  // More points on the full ellipse: a tighter, nearly isotropic centre bound ≈ σ·√(2/N)... order.
  const KcrBound full = ComputeKcrBound(truth, Arc(truth, 400, 0.0, 2 * kPi * 399 / 400), 1.0);
  EXPECT_LT(full.center_rms_px, 0.15);
  EXPECT_THROW(ComputeKcrBound(truth, {pts.begin(), pts.begin() + 4}, 1.0), std::invalid_argument);
  EXPECT_THROW(ComputeKcrBound(truth, pts, -1.0), std::invalid_argument);
}

TEST(EllipseFit, SampsonDistanceAndResidual) {
  // Circle of radius R: Sampson distance of a point at radius ρ is |ρ² − R²| / (2ρ).
  const Conic Q = ConicFromEllipse({10, 20, 50, 50, 0});
  for (double rho : {45.0, 50.5, 80.0}) {
    const double d = SampsonDistance(Q, {10 + rho * 0.6, 20 + rho * 0.8});
    EXPECT_NEAR(d, std::abs(rho * rho - 2500) / (2 * rho), 1e-9);
  }
  EXPECT_EQ(SampsonDistance(Q, {60, 20}), 0.0);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0.0, 0.3);
  auto pts = Arc({0, 0, 200, 150, 0.1}, 2000, 0, 2 * kPi * 1999 / 2000);
  for (auto& p : pts) p += Eigen::Vector2d(g(rng), g(rng));
  EXPECT_NEAR(FitEllipse(pts).rms_residual_px, 0.3, 0.015);
}

TEST(EllipseFit, BadInputsGetAStatusWithReason) {
  const EllipseParams e{100, 100, 40, 20, 0.3};
  auto expect_status = [](const std::vector<Eigen::Vector2d>& p, EllipseFitStatus s,
                          const std::string& word) {
    for (auto m : kAllMethods) {
      const auto r = Fit(p, m);
      EXPECT_EQ(r.status, s) << ToString(m) << ": " << r.message;
      EXPECT_FALSE(r.ok());
      EXPECT_NE(r.message.find(word), std::string::npos) << r.message;
    }
  };
  expect_status({}, EllipseFitStatus::kTooFewPoints, "at least 5");
  expect_status(Arc(e, 4, 0, 3), EllipseFitStatus::kTooFewPoints, "got 4");
  auto nan = Arc(e, 10, 0, 6);
  nan[3].y() = std::nan("");
  expect_status(nan, EllipseFitStatus::kNonFinite, "point 3");
  auto inf = Arc(e, 10, 0, 6);
  inf[7].x() = INFINITY;
  expect_status(inf, EllipseFitStatus::kNonFinite, "point 7");
  // Duplicates: 40 points but only 4 distinct.
  std::vector<Eigen::Vector2d> dup;
  for (int k = 0; k < 40; ++k) dup.push_back(PointOnEllipse(e, k % 4));
  expect_status(dup, EllipseFitStatus::kDegenerate, "4 distinct");
  std::vector<Eigen::Vector2d> line;
  for (int k = 0; k < 30; ++k) line.emplace_back(3.0 + 2.0 * k, 7.0 - 0.5 * k);
  expect_status(line, EllipseFitStatus::kDegenerate, "line");
  // Nearly duplicate: 5 points, two of them 1e-13 apart → no unique conic.
  auto near_dup = Arc(e, 4, 0, 4);
  near_dup.push_back(near_dup[1] + Eigen::Vector2d(1e-13, 0));
  expect_status(near_dup, EllipseFitStatus::kDegenerate, "unique conic");
  // Points on a hyperbola x²/a² − y²/b² = 1.
  std::vector<Eigen::Vector2d> hyp;
  for (int k = -10; k <= 10; ++k)
    hyp.emplace_back(30 * std::cosh(0.1 * k), 20 * std::sinh(0.1 * k));
  for (auto m : {EllipseFitMethod::kLeastSquares, EllipseFitMethod::kTaubin,
                 EllipseFitMethod::kHyperLS, EllipseFitMethod::kHyperRenormalization}) {
    const auto r = Fit(hyp, m);
    EXPECT_EQ(r.status, EllipseFitStatus::kNotAnEllipse) << ToString(m);
    EXPECT_NE(r.message.find("hyperbola"), std::string::npos) << r.message;
  }
  // Fitzgibbon always returns an ellipse, even for hyperbolic data.
  EXPECT_TRUE(Fit(hyp, EllipseFitMethod::kFitzgibbon).ok());
  EllipseFitOptions bad;
  bad.f0 = -1;
  EXPECT_THROW(FitEllipse(Arc(e, 10, 0, 6), bad), InputError);
}

TEST(EllipseFit, HyperRenormalizationConvergesAndReportsIfNot) {
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0.0, 1.0);
  auto pts = Arc({0, 0, 100, 50, 0}, 31, 0, kPi);
  for (auto& p : pts) p += Eigen::Vector2d(g(rng), g(rng));
  EllipseFitOptions o;
  o.method = EllipseFitMethod::kHyperRenormalization;
  EXPECT_TRUE(FitEllipse(pts, o).ok());
  o.max_iterations = 1;
  const auto r = FitEllipse(pts, o);
  EXPECT_EQ(r.status, EllipseFitStatus::kNotConverged);
  EXPECT_NE(r.message.find("did not converge"), std::string::npos);
}

TEST(EllipseFit, HyperLSStaysAccurateOnAMillionPoints) {
  // A 64 Mpx addendum contour: the one-pass moment sums must not lose precision at this size
  // (bench_ellipse_fit times it).
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 0.3);
  const EllipseParams e{4608, 3500, 3300, 3100, 0.1};
  auto pts = Arc(e, 1000000, 0, 2 * kPi * 0.999999);
  for (auto& p : pts) p += Eigen::Vector2d(g(rng), g(rng));
  const auto r = FitEllipse(pts);
  ASSERT_TRUE(r.ok());
  EXPECT_LT((r.ellipse.center() - e.center()).norm(), 2e-3);
}

// HyperLsCenter is FitEllipse's HyperLS centre: on exact ellipses, on noisy arcs (where its power
// iterations converge slowly or fall back to the eigensolver) and anywhere in the image; and no
// centre wherever FitEllipse reports a status other than kOk.
TEST(EllipseFit, HyperLsCenterIsTheHyperLSFitsCentre) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  double max_diff = 0.0, max_diff_noisy = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double a = 3.0 * std::pow(300.0, u01(rng));
    const EllipseParams e{9000 * u01(rng), 7000 * u01(rng), a, a * (0.3 + 0.7 * u01(rng)),
                          kPi * u01(rng)};
    const int n = 5 + static_cast<int>(60 * u01(rng));
    const double arc = trial % 3 == 0 ? 2.0 * kPi * (n - 1) / n : kPi * (0.6 + 1.2 * u01(rng));
    std::vector<Eigen::Vector2d> p = Arc(e, n, 0.3, 0.3 + arc);
    const double sigma = trial % 2 == 0 ? 0.0 : 1e-3 * a * u01(rng);
    std::normal_distribution<double> noise(0.0, sigma > 0.0 ? sigma : 1.0);
    if (sigma > 0.0)
      for (auto& q : p) q += Eigen::Vector2d(noise(rng), noise(rng));
    const EllipseFitResult fit = Fit(p, EllipseFitMethod::kHyperLS);
    const std::optional<Eigen::Vector2d> c = HyperLsCenter(p);
    if (!fit.ok()) {
      EXPECT_FALSE(c.has_value()) << fit.message;
      continue;
    }
    if (!c) continue;  // allowed: FitEllipse then gives the answer
    const double diff = (*c - fit.ellipse.center()).norm();
    // Relative to the size: far from the origin the pixel conic of FitEllipse's own answer
    // rounds at ~1e-16 (centre/size)² of the size; noisy partial arcs fix the centre less well
    // (their fit is worse conditioned), so both answers round more there.
    const bool clean = sigma == 0.0 && trial % 3 == 0;
    double& worst = clean ? max_diff : max_diff_noisy;
    worst = std::max(worst, diff / a);
    const double far = fit.ellipse.center().norm() / a;
    EXPECT_LT(diff, a * ((clean ? 1e-12 : 1e-11) + 1e-15 * far * far)) << "trial " << trial;
  }
  std::printf(
      "HyperLsCenter: max difference %.3g of the semi-major axis (exact closed ellipses), %.3g "
      "(noisy or partial arcs)\n",
      max_diff, max_diff_noisy);

  const EllipseParams e{100, 100, 40, 20, 0.3};
  EXPECT_FALSE(HyperLsCenter({}).has_value());
  EXPECT_FALSE(HyperLsCenter(Arc(e, 4, 0, 3)).has_value());
  auto nan = Arc(e, 10, 0, 6);
  nan[3].y() = std::nan("");
  EXPECT_FALSE(HyperLsCenter(nan).has_value());
  std::vector<Eigen::Vector2d> dup, line, hyp;
  for (int k = 0; k < 40; ++k) dup.push_back(PointOnEllipse(e, k % 4));
  EXPECT_FALSE(HyperLsCenter(dup).has_value());
  for (int k = 0; k < 30; ++k) line.emplace_back(3.0 + 2.0 * k, 7.0 - 0.5 * k);
  EXPECT_FALSE(HyperLsCenter(line).has_value());
  auto near_dup = Arc(e, 4, 0, 4);
  near_dup.push_back(near_dup[1] + Eigen::Vector2d(1e-13, 0));
  EXPECT_FALSE(HyperLsCenter(near_dup).has_value());
  for (int k = -10; k <= 10; ++k)
    hyp.emplace_back(30 * std::cosh(0.1 * k), 20 * std::sinh(0.1 * k));
  EXPECT_FALSE(HyperLsCenter(hyp).has_value());
}

}  // namespace
}  // namespace circlemetry
