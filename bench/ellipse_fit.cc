// Monte Carlo accuracy of the ellipse fitters against the KCR bound
// (docs/algorithms.md#accuracy-of-the-fitters, docs/algorithms.md#kcr-bound), with
// OpenCV's fitEllipse / fitEllipseAMS / fitEllipseDirect as baselines on the same noisy points, and
// the throughput of HyperLS on a dense contour (the 64 Mpx frame use case).
//
//   bench_ellipse_fit [--trials 10000] [--seed 1]
// 10000 trials by default: at σ = 0.5 the HyperLS bias is below the Monte Carlo floor of 1000
// trials (≈ RMS/√trials), so a 1000-trial bias ratio is mostly noise and flips with the seed.
//
// Error measure (docs/algorithms.md#accuracy-of-the-fitters): θ in the f0 = 600 convention of the
// bench's coordinates (origin at the true centre), Δ⊥θ = (I − θ̄θ̄ᵀ)θ̂, RMS = √mean‖Δ⊥θ‖²,
// bias = ‖mean Δ⊥θ‖; centre RMS in px.
#include "circlemetry/core/ellipse_fit.h"

#include <Eigen/Dense>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"

namespace {

using circlemetry::Conic;
using circlemetry::EllipseParams;
using Vec6 = Eigen::Matrix<double, 6, 1>;
constexpr double kPi = 3.14159265358979323846;
constexpr double kF0 = 600.0;

Vec6 ThetaF0(const Conic& Q) {
  Vec6 th;
  th << Q(0, 0), Q(0, 1), Q(1, 1), Q(0, 2) / kF0, Q(1, 2) / kF0, Q(2, 2) / (kF0 * kF0);
  return th.normalized();
}

// OpenCV's RotatedRect (full axes, angle in degrees of `width`) → conic.
Conic ConicFromRotatedRect(const cv::RotatedRect& r) {
  EllipseParams e;
  e.cx = r.center.x;
  e.cy = r.center.y;
  double w = r.size.width / 2.0, h = r.size.height / 2.0, ang = r.angle * kPi / 180.0;
  if (h > w) {
    std::swap(w, h);
    ang += kPi / 2;
  }
  e.a = w;
  e.b = h;
  e.angle_rad = ang;
  if (!(e.b > 0.0) || !std::isfinite(e.a) || !std::isfinite(e.cx) || !std::isfinite(e.cy))
    return Conic::Zero();
  return circlemetry::ConicFromEllipse(e);
}

struct Method {
  std::string name;
  // Returns false when the fit gave no conic at all.
  std::function<bool(const std::vector<Eigen::Vector2d>&, Conic*)> fit;
};

std::vector<Method> Methods() {
  using circlemetry::EllipseFitMethod;
  std::vector<Method> m;
  // Ours in the library's default convention (centroid + unit RMS scale), then in the reference
  // case's (the points' origin = true centre, f0 = 600) to compare with the table of
  // docs/algorithms.md#accuracy-of-the-fitters.
  for (double f0 : {0.0, kF0})
    for (auto id :
         {EllipseFitMethod::kLeastSquares, EllipseFitMethod::kTaubin, EllipseFitMethod::kHyperLS,
          EllipseFitMethod::kFitzgibbon, EllipseFitMethod::kHyperRenormalization}) {
      const std::string name = circlemetry::ToString(id) + (f0 > 0 ? " [ref conv]" : "");
      m.push_back({name, [id, f0](const std::vector<Eigen::Vector2d>& p, Conic* Q) {
                     circlemetry::EllipseFitOptions o;
                     o.method = id;
                     o.f0 = f0;
                     const auto r = circlemetry::FitEllipse(p, o);
                     *Q = r.conic;
                     // Keep hyperbolas etc. in the statistics (their θ is well defined), like the
                     // reference.
                     return r.conic.norm() > 0.0 &&
                            r.status != circlemetry::EllipseFitStatus::kDegenerate;
                   }});
    }
  using CvFit = cv::RotatedRect (*)(cv::InputArray);
  const std::pair<const char*, CvFit> cv_fits[] = {
      {"cv::fitEllipse", [](cv::InputArray a) { return cv::fitEllipse(a); }},
      {"cv::fitEllipseAMS", [](cv::InputArray a) { return cv::fitEllipseAMS(a); }},
      {"cv::fitEllipseDirect", [](cv::InputArray a) { return cv::fitEllipseDirect(a); }}};
  for (const auto& [name, fn] : cv_fits) {
    m.push_back({name, [fn = fn](const std::vector<Eigen::Vector2d>& p, Conic* Q) {
                   std::vector<cv::Point2d> pts;
                   for (const auto& q : p) pts.emplace_back(q.x(), q.y());
                   cv::Mat mat(pts, false);
                   mat = mat.reshape(2);
                   cv::Mat matf;
                   mat.convertTo(matf, CV_32FC2);
                   *Q = ConicFromRotatedRect(fn(matf));
                   return Q->norm() > 0.0;
                 }});
  }
  return m;
}

struct Stats {
  Vec6 sum = Vec6::Zero();
  double sum2 = 0.0;
  double center_sum2 = 0.0;
  int n = 0, center_n = 0, fails = 0;
};

void RunCase(const char* title, double arc_deg, int trials, unsigned seed, bool check) {
  const EllipseParams truth{0.0, 0.0, 100.0, 50.0, 0.0};
  const int N = 31;
  std::vector<Eigen::Vector2d> true_pts(N);
  for (int k = 0; k < N; ++k) {
    const double t = arc_deg * kPi / 180.0 * k / (N - 1);
    true_pts[k] = {truth.a * std::cos(t), truth.b * std::sin(t)};
  }
  const Vec6 th_true = ThetaF0(circlemetry::ConicFromEllipse(truth));
  const Eigen::Matrix<double, 6, 6> P =
      Eigen::Matrix<double, 6, 6>::Identity() - th_true * th_true.transpose();
  const std::vector<Method> methods = Methods();

  std::printf("\n== %s: semi-axes 100, 50; N = %d over 0-%.0f deg; f0 = %.0f; %d trials ==\n",
              title, N, arc_deg, kF0, trials);
  std::printf("%-5s %-23s %9s %9s %8s %9s %9s %10s %8s %5s\n", "sigma", "method", "RMS", "bias",
              "RMS/KCR", "bias/LS", "ctr RMS", "ctr/KCRc", "MCfloor", "fail");
  for (double sigma : {0.5, 1.0, 1.5}) {
    const circlemetry::KcrBound kcr = circlemetry::ComputeKcrBound(truth, true_pts, sigma, kF0);
    std::mt19937_64 rng(seed + static_cast<unsigned>(sigma * 1000));
    std::normal_distribution<double> gauss(0.0, sigma);
    std::vector<Stats> st(methods.size());
    std::vector<Eigen::Vector2d> pts(N);
    for (int trial = 0; trial < trials; ++trial) {
      for (int k = 0; k < N; ++k) pts[k] = true_pts[k] + Eigen::Vector2d(gauss(rng), gauss(rng));
      for (size_t m = 0; m < methods.size(); ++m) {
        Conic Q;
        if (!methods[m].fit(pts, &Q) || !Q.allFinite()) {
          ++st[m].fails;
          continue;
        }
        Vec6 th = ThetaF0(Q);
        if (th.dot(th_true) < 0) th = -th;
        const Vec6 d = P * th;
        st[m].sum += d;
        st[m].sum2 += d.squaredNorm();
        ++st[m].n;
        if (circlemetry::IsEllipse(Q)) {
          st[m].center_sum2 += (circlemetry::ConicCenter(Q) - truth.center()).squaredNorm();
          ++st[m].center_n;
        } else {
          ++st[m].fails;  // counted: not an ellipse (θ still in RMS/bias, as in the reference)
        }
      }
    }
    std::printf("%-5.1f %-23s %9.5f %9s %8s %9s %9s %10.4f %8s %5s\n", sigma, "KCR bound",
                kcr.theta_rms, "", "1.000", "", "", kcr.center_rms_px, "", "");
    const double ls_bias = (st[0].sum / st[0].n).norm();
    for (size_t m = 0; m < methods.size(); ++m) {
      const Stats& s = st[m];
      const double rms = std::sqrt(s.sum2 / s.n);
      const double bias = (s.sum / s.n).norm();
      const double crms = s.center_n ? std::sqrt(s.center_sum2 / s.center_n) : NAN;
      std::printf("%-5.1f %-23s %9.5f %9.5f %8.3f %9.3f %9.4f %10.3f %8.5f %5d\n", sigma,
                  methods[m].name.c_str(), rms, bias, rms / kcr.theta_rms, bias / ls_bias, crms,
                  crms / kcr.center_rms_px, rms / std::sqrt(double(s.n)), s.fails);
      if (check && methods[m].name == "hyper" && sigma <= 1.0) {
        const bool ok_rms = rms <= 1.10 * kcr.theta_rms, ok_bias = bias <= 0.1 * ls_bias;
        std::printf(
            "      acceptance (sigma %.1f): HyperLS RMS/KCR = %.3f <= 1.10 %s; "
            "bias/LS bias = %.3f <= 0.10 %s\n",
            sigma, rms / kcr.theta_rms, ok_rms ? "PASS" : "FAIL", bias / ls_bias,
            ok_bias ? "PASS" : "FAIL");
      }
    }
  }
}

void Throughput(unsigned seed) {
  // A dense contour like an addendum circle on a 64 Mpx frame: 2·10⁶ points, σ = 0.3 px.
  const int n = 2000000;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 0.3);
  std::vector<Eigen::Vector2d> pts(n);
  std::vector<cv::Point2f> cvpts(n);
  for (int k = 0; k < n; ++k) {
    const double t = 2 * kPi * k / n;
    pts[k] = {4608 + 3300 * std::cos(t) + g(rng), 3500 + 3100 * std::sin(t) + g(rng)};
    cvpts[k] = cv::Point2f(float(pts[k].x()), float(pts[k].y()));
  }
  auto time_it = [](auto&& f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  };
  circlemetry::EllipseFitResult r;
  const double t_hyper = time_it([&] { r = circlemetry::FitEllipse(pts); });
  cv::RotatedRect rr;
  const double t_ams = time_it([&] { rr = cv::fitEllipseAMS(cvpts); });
  const double t_fit = time_it([&] { rr = cv::fitEllipse(cvpts); });
  std::printf("\n== throughput: %d contour points ==\n", n);
  std::printf("HyperLS (ours)      %8.1f ms  (status %s, centre err %.2e px)\n", t_hyper,
              circlemetry::ToString(r.status).c_str(),
              (r.ellipse.center() - Eigen::Vector2d(4608, 3500)).norm());
  std::printf("cv::fitEllipseAMS   %8.1f ms  ratio ours/cv = %.2f\n", t_ams, t_hyper / t_ams);
  std::printf("cv::fitEllipse      %8.1f ms  ratio ours/cv = %.2f\n", t_fit, t_hyper / t_fit);
}

}  // namespace

int main(int argc, char** argv) {
  int trials = 10000;
  unsigned seed = 1;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--trials") && i + 1 < argc) {
      trials = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) {
      seed = static_cast<unsigned>(std::atoi(argv[++i]));
    } else {
      std::fprintf(stderr, "error: unknown argument '%s'\nusage: %s [--trials N] [--seed S]\n",
                   argv[i], argv[0]);
      return 2;
    }
  }
  if (trials < 10) {
    std::fprintf(stderr, "error: --trials must be >= 10\n");
    return 2;
  }
  std::printf(
      "Reference (docs/algorithms.md#accuracy-of-the-fitters, numpy, 1000 trials), "
      "RMS / bias:\n"
      "  sigma 0.5: KCR 0.00735 LS 0.00868/0.00431 Taubin 0.00767/0.00035 "
      "HyperLS 0.00765/0.00015 HyperRenorm 0.00724/0.00008 Fitzgibbon 0.00766/0.00135\n"
      "  sigma 1.0: KCR 0.01469 LS 0.02279/0.01738 Taubin 0.01639/0.00063 "
      "HyperLS 0.01624/0.00033 HyperRenorm 0.01524/0.00024 Fitzgibbon 0.01631/0.00600\n"
      "  sigma 1.5: KCR 0.02204 LS 0.04101/0.03588 Taubin 0.02550/0.00307 "
      "HyperLS 0.02481/0.00132 HyperRenorm 0.02286/0.00111 Fitzgibbon 0.02402/0.01148\n");
  RunCase("half ellipse", 180.0, trials, seed, true);
  RunCase("quarter arc", 90.0, trials, seed, false);
  Throughput(seed);
  return 0;
}
