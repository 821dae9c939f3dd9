#include "circlemetry/metrology/tooth_tip_fit.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry {
namespace {

constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;

double Cdf(double z) { return 0.5 * std::erfc(-z * kInvSqrt2); }
double Pdf(double z) { return kInvSqrt2Pi * std::exp(-0.5 * z * z); }

// φ₂(h, k; ρ): the bivariate normal density, ∂Φ₂/∂ρ.
double Density2(double h, double k, double rho) {
  const double q = 1.0 - rho * rho;
  return std::exp(-(h * h - 2 * rho * h * k + k * k) / (2 * q)) / (2 * kPi * std::sqrt(q));
}

double PixelValue(const cv::Mat& image, int x, int y) {
  return image.depth() == CV_16U ? image.at<uint16_t>(y, x) : image.at<uchar>(y, x);
}

struct Sample {
  double x, y, value;  // local frame
};

// Parameters: h, x_L, x_R, β_L, β_R, a, b, s (σ of the PSF).
using Params = Eigen::Matrix<double, 8, 1>;
constexpr double kFootprintVar = 1.0 / 12.0;

// Model value and gradient at a local point.
double Model(const Params& p, double kappa, double x, double y, Eigen::Matrix<double, 8, 1>* grad) {
  const double h = p(0), xl = p(1), xr = p(2), bl = p(3), br = p(4), a = p(5), b = p(6), s = p(7);
  const double se = std::sqrt(s * s + kFootprintVar);
  const double ycl = h - 0.5 * kappa * xl * xl, ycr = h - 0.5 * kappa * xr * xr;
  const double cl = std::cos(bl), sl = std::sin(bl), cr = std::cos(br), sr = std::sin(br);
  const double d0 = h - 0.5 * kappa * x * x - y;
  const double d1 = cl * (x - xl) - sl * (y - ycl);
  const double d2 = -cr * (x - xr) - sr * (y - ycr);
  const double u0 = d0 / se, u1 = -d1 / se, u2 = -d2 / se;
  const double r1 = -sl, r2 = -sr;
  const double B1 = BivariateNormalCdf(u0, u1, r1), B2 = BivariateNormalCdf(u0, u2, r2);
  const double P = Cdf(u0) - B1 - B2;
  if (grad) {
    const double q1 = std::sqrt(1 - r1 * r1), q2 = std::sqrt(1 - r2 * r2);
    // ∂Φ₂(h, k; ρ)/∂h = φ(h)Φ((k − ρh)/√(1−ρ²)), and symmetrically in k.
    const double B1_u0 = Pdf(u0) * Cdf((u1 - r1 * u0) / q1), B1_u1 = Pdf(u1) * Cdf((u0 - r1 * u1) / q1);
    const double B2_u0 = Pdf(u0) * Cdf((u2 - r2 * u0) / q2), B2_u2 = Pdf(u2) * Cdf((u0 - r2 * u2) / q2);
    const double P_u0 = Pdf(u0) - B1_u0 - B2_u0;
    const double P_u1 = -B1_u1, P_u2 = -B2_u2;
    const double P_r1 = -Density2(u0, u1, r1), P_r2 = -Density2(u0, u2, r2);
    // Through the distances (u0 = d0/σe, u1 = −d1/σe, u2 = −d2/σe).
    const double P_d0 = P_u0 / se, P_d1 = -P_u1 / se, P_d2 = -P_u2 / se;
    const double d1_h = sl, d1_xl = -cl - sl * kappa * xl, d1_bl = -sl * (x - xl) - cl * (y - ycl);
    const double d2_h = sr, d2_xr = cr - sr * kappa * xr, d2_br = sr * (x - xr) - cr * (y - ycr);
    const double P_h = P_d0 + P_d1 * d1_h + P_d2 * d2_h;
    const double P_se = -(u0 * P_u0 + u1 * P_u1 + u2 * P_u2) / se;
    (*grad)(0) = b * P_h;
    (*grad)(1) = b * P_d1 * d1_xl;
    (*grad)(2) = b * P_d2 * d2_xr;
    (*grad)(3) = b * (P_d1 * d1_bl + P_r1 * (-cl));
    (*grad)(4) = b * (P_d2 * d2_br + P_r2 * (-cr));
    (*grad)(5) = 1.0;
    (*grad)(6) = P;
    (*grad)(7) = b * P_se * s / se;
  }
  return a + b * P;
}

}  // namespace

double BivariateNormalCdf(double h, double k, double rho) {
  // Φ₂ = Φ(h)Φ(k) + (1/2π) ∫₀^{asin ρ} exp(−(h² + k² − 2hk sin θ) / (2 cos² θ)) dθ, by 10-point
  // Gauss–Legendre (|ρ| ≤ 0.95 keeps the integrand smooth: error < 1e-9).
  static const double x[5] = {0.1488743389816312, 0.4333953941292472, 0.6794095682990244,
                              0.8650633666889845, 0.9739065285171717};
  static const double w[5] = {0.2955242247147529, 0.2692667193099963, 0.2190863625159820,
                              0.1494513491505806, 0.0666713443086881};
  rho = std::clamp(rho, -0.95, 0.95);
  const double top = std::asin(rho);
  double sum = 0;
  for (int i = 0; i < 5; ++i) {
    for (int sign : {-1, 1}) {
      const double t = 0.5 * top * (1 + sign * x[i]);
      const double st = std::sin(t), ct2 = 1 - st * st;
      sum += w[i] * std::exp(-(h * h + k * k - 2 * h * k * st) / (2 * ct2));
    }
  }
  return Cdf(h) * Cdf(k) + 0.5 * top * sum / (2 * kPi);
}

ToothTipFit FitToothTip(const cv::Mat& image, const Eigen::Vector2d& low,
                        const Eigen::Vector2d& high, const Eigen::Vector2d& outward,
                        double curvature, double initial_sigma_px,
                        const ToothTipFitOptions& options) {
  ToothTipFit fit;
  const Eigen::Vector2d ey = outward.normalized();
  Eigen::Vector2d ex(ey.y(), -ey.x());
  if ((high - low).dot(ex) < 0) ex = -ex;
  const Eigen::Vector2d origin = 0.5 * (low + high);
  auto local = [&](const Eigen::Vector2d& q) {
    return Eigen::Vector2d((q - origin).dot(ex), (q - origin).dot(ey));
  };
  const Eigen::Vector2d l0 = local(low), h0 = local(high);
  const double kappa = curvature;
  Params p;
  p << 0.5 * (l0.y() + 0.5 * kappa * l0.x() * l0.x() + h0.y() + 0.5 * kappa * h0.x() * h0.x()),
      l0.x(), h0.x(), options.initial_lean_rad, options.initial_lean_rad, 0, 0,
      std::max(0.3, initial_sigma_px);
  // The patch: the tip land and the upper flanks, with the blur's reach around them.
  const double band = 3.0 * std::sqrt(p(7) * p(7) + kFootprintVar) + 2.0;
  const double L = options.flank_length_px;
  const double reach = L * std::sin(options.initial_lean_rad) + band + 2.0;
  std::vector<Sample> samples;
  {
    const double xs[2] = {l0.x() - reach, h0.x() + reach}, ys[2] = {p(0) - L, p(0) + band};
    Eigen::Vector2d lo(1e30, 1e30), hi(-1e30, -1e30);
    for (double xv : xs)
      for (double yv : ys) {
        const Eigen::Vector2d q = origin + xv * ex + yv * ey;
        lo = lo.cwiseMin(q);
        hi = hi.cwiseMax(q);
      }
    const int x0 = std::max(0, static_cast<int>(std::floor(lo.x())));
    const int y0 = std::max(0, static_cast<int>(std::floor(lo.y())));
    const int x1 = std::min(image.cols - 1, static_cast<int>(std::ceil(hi.x())));
    const int y1 = std::min(image.rows - 1, static_cast<int>(std::ceil(hi.y())));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d q = local(Eigen::Vector2d(x, y));
        if (q.x() < xs[0] || q.x() > xs[1] || q.y() < ys[0] || q.y() > ys[1]) continue;
        samples.push_back({q.x(), q.y(), PixelValue(image, x, y)});
      }
  }
  if (samples.size() < 40) {
    fit.reason = "too few pixels around the tooth tip";
    return fit;
  }
  // Levels: above the land is background, deep inside between the corners is part.
  double bg = 0, part = 0;
  int nbg = 0, npart = 0;
  for (const Sample& q : samples) {
    if (q.y > p(0) + 0.6 * band) bg += q.value, ++nbg;
    if (q.y < p(0) - 0.6 * band && q.x > l0.x() && q.x < h0.x()) part += q.value, ++npart;
  }
  if (nbg < 3 || npart < 3) {
    fit.reason = "no clear background and part levels around the tooth tip";
    return fit;
  }
  p(5) = bg / nbg;
  p(6) = part / npart - p(5);
  if (std::abs(p(6)) < options.min_contrast) {
    fit.reason = "too little contrast at the tooth tip";
    return fit;
  }
  auto cost_of = [&](const Params& q) {
    double c = 0;
    for (const Sample& s : samples) {
      const double r = s.value - Model(q, kappa, s.x, s.y, nullptr);
      c += r * r;
    }
    return c;
  };
  double cost = cost_of(p), lambda = 1e-3;
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::Matrix<double, 8, 8> JtJ = Eigen::Matrix<double, 8, 8>::Zero();
    Eigen::Matrix<double, 8, 1> Jtr = Eigen::Matrix<double, 8, 1>::Zero();
    for (const Sample& s : samples) {
      Eigen::Matrix<double, 8, 1> g;
      const double r = s.value - Model(p, kappa, s.x, s.y, &g);
      JtJ.noalias() += g * g.transpose();
      Jtr.noalias() += g * r;
    }
    bool improved = false;
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      Eigen::Matrix<double, 8, 8> A = JtJ;
      for (int i = 0; i < 8; ++i) A(i, i) *= 1 + lambda;
      const Params delta = A.ldlt().solve(Jtr);
      if (!delta.allFinite()) break;
      Params next = p + delta;
      next(3) = std::clamp(next(3), -0.6, 1.2);
      next(4) = std::clamp(next(4), -0.6, 1.2);
      next(7) = std::clamp(next(7), 0.05, 10.0);
      const double c = cost_of(next);
      if (c < cost) {
        const double step = std::max({std::abs(delta(0)), std::abs(delta(1)), std::abs(delta(2))});
        p = next;
        cost = c;
        lambda = std::max(1e-7, lambda / 10);
        improved = true;
        if (step < 1e-5) it = options.max_iterations;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;
  }
  {
    Eigen::Matrix<double, 8, 8> JtJ = Eigen::Matrix<double, 8, 8>::Zero();
    for (const Sample& s : samples) {
      Eigen::Matrix<double, 8, 1> g;
      Model(p, kappa, s.x, s.y, &g);
      JtJ.noalias() += g * g.transpose();
    }
    const Eigen::Matrix<double, 8, 8> C = JtJ.ldlt().solve(Eigen::Matrix<double, 8, 8>::Identity());
    fit.radial_sigma_px = std::sqrt(std::max(0.0, C(0, 0)) * cost / std::max<size_t>(1, samples.size() - 8));
  }
  auto corner = [&](double xc) {
    return Eigen::Vector2d(origin + xc * ex + (p(0) - 0.5 * kappa * xc * xc) * ey);
  };
  fit.low_corner = corner(p(1));
  fit.high_corner = corner(p(2));
  fit.sigma_px = p(7);
  fit.contrast = p(6);
  fit.rms = std::sqrt(cost / samples.size());
  fit.pixels = static_cast<int>(samples.size());
  if (!(fit.low_corner - low).allFinite() || (fit.low_corner - low).norm() > options.max_corner_shift_px ||
      (fit.high_corner - high).norm() > options.max_corner_shift_px) {
    fit.reason = "the tooth-tip model moved a corner too far";
    return fit;
  }
  if (!(p(2) > p(1))) {
    fit.reason = "the fitted tip land has no width";
    return fit;
  }
  fit.ok = true;
  return fit;
}

std::vector<TipCorner> RefineTipCornersByToothModel(const cv::Mat& image,
                                                    const std::vector<TipCorner>& corners,
                                                    const EllipseParams& tip, double tip_land_px,
                                                    double sigma_px,
                                                    const ToothTipFitOptions& options) {
  // Under heavy blur CSS often finds one corner per tooth (the two ends of a short land merge),
  // so teeth are found from each corner's guess of its tooth centre — half a land along the land
  // from it — and corners whose guesses agree are one tooth.
  auto tangent_ccw = [&](const Eigen::Vector2d& p) {
    double rho, theta;
    EllipticalCoordinates(tip, p, &rho, &theta);
    return Eigen::Vector2d(
        (EllipsePoint(tip, rho, theta + 1e-3) - EllipsePoint(tip, rho, theta - 1e-3)).normalized());
  };
  std::vector<Eigen::Vector2d> centres;
  for (const TipCorner& c : corners)
    centres.push_back(c.position + c.side * 0.5 * tip_land_px * tangent_ccw(c.position));
  struct Tooth {
    Eigen::Vector2d centre;
    size_t first;  // the tooth's first corner
  };
  std::vector<Tooth> teeth;
  for (size_t i = 0; i < corners.size();) {
    Eigen::Vector2d sum = centres[i];
    size_t j = i + 1;
    while (j < corners.size() && (centres[j] - centres[i]).norm() < 0.5 * tip_land_px) sum += centres[j++];
    teeth.push_back({sum / static_cast<double>(j - i), i});
    i = j;
  }
  // The teeth's fits are independent: each writes its own slot and the corners are gathered in
  // tooth order below, so they are the serial loop's, bit for bit, whatever the thread count.
  std::vector<ToothTipFit> fits(teeth.size());
  ParallelFor(0, static_cast<int>(teeth.size()), [&](int k) {
    const Eigen::Vector2d& centre = teeth[k].centre;
    const Eigen::Vector2d t = tangent_ccw(centre);
    const Eigen::Vector2d low = centre - 0.5 * tip_land_px * t, high = centre + 0.5 * tip_land_px * t;
    const Eigen::Vector2d outward = RadialDirection(tip, centre);
    const double kappa = EllipseCurvatureAt(tip, centre);
    fits[k] = FitToothTip(image, low, high, outward, kappa, sigma_px, options);
  }, options.threads);
  std::vector<TipCorner> out;
  for (size_t k = 0; k < teeth.size(); ++k) {
    const ToothTipFit& fit = fits[k];
    if (!fit.ok) continue;
    for (const auto& [side, pos] : {std::pair<int, Eigen::Vector2d>{+1, fit.low_corner},
                                    {-1, fit.high_corner}}) {
      TipCorner c = corners[teeth[k].first];
      c.position = pos;
      c.side = side;
      double r, th;
      EllipticalCoordinates(tip, pos, &r, &th);
      c.theta = th;
      c.edge_width_px = fit.sigma_px;
      c.edge_contrast = std::abs(fit.contrast);
      c.predicted_sigma_px = fit.radial_sigma_px;
      out.push_back(c);
    }
  }
  return out;
}

}  // namespace circlemetry
