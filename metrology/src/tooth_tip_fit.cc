#include "circlemetry/metrology/tooth_tip_fit.h"

#include <ceres/jet.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry {
namespace {

constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;

// The 10-point Gauss–Legendre rule on [−1, 1], by its five positive nodes (±x) and their weights:
// the quadrature of every Φ₂ integral below.
constexpr double kGl10X[5] = {0.1488743389816312, 0.4333953941292472, 0.6794095682990244,
                              0.8650633666889845, 0.9739065285171717};
constexpr double kGl10W[5] = {0.2955242247147529, 0.2692667193099963, 0.2190863625159820,
                              0.1494513491505806, 0.0666713443086881};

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

// Parameters: h, x_L, x_R, β_L, β_R, a, b, s (σ of the PSF's isotropic part).
using Params = Eigen::Matrix<double, 8, 1>;
// The model's gradient: the eight above and the frame's W (q, r), for its joint estimate.
using Grad = Eigen::Matrix<double, 10, 1>;
using Jet = ceres::Jet<double, 10>;
constexpr double kFootprintVar = 1.0 / 12.0;
// The smallest PSF variance in any direction (px²) the fit lets W and σ make: it keeps Σ positive
// definite (the footprint alone is 1/12).
constexpr double kMinVar = 0.01;
constexpr double kMaxRho = 0.9995;

// One tooth's pixels in its local frame (x along the land, y outwards).
struct Patch {
  Eigen::Vector2d origin, ex, ey;
  double kappa = 0;
  Eigen::Vector2d l0, h0;  // the starting corners, local
  // W's two unit directions q = [[1, 0], [0, −1]] and r = [[0, 1], [1, 0]] (image axes) in the
  // local frame: W_local = q·Eq + r·Er.
  Eigen::Matrix2d Eq, Er;
  std::vector<Sample> samples;
};

// The distances to the three edges over their blur and the wedges' correlations, for one pixel:
// everything of the model that depends on the geometry and the PSF. T is double (the cost) or a
// Jet over (h, x_L, x_R, β_L, β_R, –, –, s, q, r) for the gradient, so that the anisotropic
// chain rule through σ_g = √(gᵀΣg) and ρ is exact without hand-written terms.
template <typename T>
void Geometry(const T& h, const T& xl, const T& xr, const T& bl, const T& br, const T& s,
              const T& q, const T& r, const Patch& patch, double x, double y, T* u0, T* u1, T* u2,
              T* r1, T* r2) {
  using std::cos;
  using std::sin;
  using std::sqrt;
  const double kappa = patch.kappa;
  const T ycl = h - 0.5 * kappa * xl * xl, ycr = h - 0.5 * kappa * xr * xr;
  const T cl = cos(bl), sl = sin(bl), cr = cos(br), sr = sin(br);
  const T d0 = h - 0.5 * kappa * x * x - y;
  const T d1 = cl * (x - xl) - sl * (y - ycl);
  const T d2 = -cr * (x - xr) - sr * (y - ycr);
  // The edges' normals. The land's is taken radial over the whole patch: its tilt κx is
  // ≤ 0.03 rad there, which changes σ_g by < 0.05 %, and keeps the isotropic model as it was.
  const double g0x = 0.0, g0y = -1.0;
  const T g1x = cl, g1y = -sl, g2x = -cr, g2y = -sr;
  const T v = s * s + kFootprintVar;
  const T sxx = v + q * patch.Eq(0, 0) + r * patch.Er(0, 0);
  const T sxy = q * patch.Eq(0, 1) + r * patch.Er(0, 1);
  const T syy = v + q * patch.Eq(1, 1) + r * patch.Er(1, 1);
  const T s0 = sqrt(g0x * g0x * sxx + 2.0 * g0x * g0y * sxy + g0y * g0y * syy);
  const T s1 = sqrt(g1x * g1x * sxx + 2.0 * g1x * g1y * sxy + g1y * g1y * syy);
  const T s2 = sqrt(g2x * g2x * sxx + 2.0 * g2x * g2y * sxy + g2y * g2y * syy);
  const T c01 = g0x * g1x * sxx + (g0x * g1y + g0y * g1x) * sxy + g0y * g1y * syy;
  const T c02 = g0x * g2x * sxx + (g0x * g2y + g0y * g2x) * sxy + g0y * g2y * syy;
  *u0 = d0 / s0;
  *u1 = -d1 / s1;
  *u2 = -d2 / s2;
  *r1 = -c01 / (s0 * s1);
  *r2 = -c02 / (s0 * s2);
}

double Rho(double r) { return std::clamp(r, -kMaxRho, kMaxRho); }

// Model value, and its gradient over Grad's ten parameters when `grad` is given.
double Model(const Params& p, const Eigen::Vector2d& qr, const Patch& patch, const Sample& smp,
             Grad* grad) {
  const double a = p(5), b = p(6);
  if (!grad) {
    double u0, u1, u2, r1, r2;
    Geometry<double>(p(0), p(1), p(2), p(3), p(4), p(7), qr(0), qr(1), patch, smp.x, smp.y, &u0,
                     &u1, &u2, &r1, &r2);
    r1 = Rho(r1);
    r2 = Rho(r2);
    return a + b * (Cdf(u0) - BivariateNormalCdf(u0, u1, r1) - BivariateNormalCdf(u0, u2, r2));
  }
  auto jet = [](double value, int i) { return Jet(value, i); };
  Jet u0, u1, u2, r1, r2;
  Geometry<Jet>(jet(p(0), 0), jet(p(1), 1), jet(p(2), 2), jet(p(3), 3), jet(p(4), 4), jet(p(7), 7),
                jet(qr(0), 8), jet(qr(1), 9), patch, smp.x, smp.y, &u0, &u1, &u2, &r1, &r2);
  const double v0 = u0.a, v1 = u1.a, v2 = u2.a, p1 = Rho(r1.a), p2 = Rho(r2.a);
  const double B1 = BivariateNormalCdf(v0, v1, p1), B2 = BivariateNormalCdf(v0, v2, p2);
  const double P = Cdf(v0) - B1 - B2;
  const double q1 = std::sqrt(1 - p1 * p1), q2 = std::sqrt(1 - p2 * p2);
  // ∂Φ₂(h, k; ρ)/∂h = φ(h)Φ((k − ρh)/√(1−ρ²)), symmetrically in k; ∂Φ₂/∂ρ = φ₂.
  const double P_u0 =
      Pdf(v0) - Pdf(v0) * Cdf((v1 - p1 * v0) / q1) - Pdf(v0) * Cdf((v2 - p2 * v0) / q2);
  const double P_u1 = -Pdf(v1) * Cdf((v0 - p1 * v1) / q1);
  const double P_u2 = -Pdf(v2) * Cdf((v0 - p2 * v2) / q2);
  // A clamped correlation does not move with the parameters.
  const double P_r1 = std::abs(r1.a) < kMaxRho ? -Density2(v0, v1, p1) : 0.0;
  const double P_r2 = std::abs(r2.a) < kMaxRho ? -Density2(v0, v2, p2) : 0.0;
  *grad = b * (P_u0 * u0.v + P_u1 * u1.v + P_u2 * u2.v + P_r1 * r1.v + P_r2 * r2.v);
  (*grad)(5) = 1.0;
  (*grad)(6) = P;
  return a + b * P;
}

// Gauss–Legendre nodes on [−1, 1] and weights normalised to sum 1, for n ≤ kMaxNodes points.
constexpr int kMaxNodes = 64;
struct Nodes {
  std::vector<double> x, w;
};
const Nodes& GaussLegendre(int n) {
  static const std::vector<Nodes> table = [] {
    std::vector<Nodes> t(kMaxNodes + 1);
    for (int m = 1; m <= kMaxNodes; ++m) {
      for (int i = 1; i <= m; ++i) {
        double x = std::cos(kPi * (i - 0.25) / (m + 0.5)), dp = 1;
        for (int iter = 0; iter < 100; ++iter) {
          double p0 = 1, p1 = x;
          for (int k = 2; k <= m; ++k) {
            const double p2 = ((2 * k - 1) * x * p1 - (k - 1) * p0) / k;
            p0 = p1;
            p1 = p2;
          }
          dp = m * (x * p1 - p0) / (x * x - 1);
          const double dx = p1 / dp;
          x -= dx;
          if (std::abs(dx) < 1e-15) break;
        }
        t[m].x.push_back(x);
        t[m].w.push_back(1 / ((1 - x * x) * dp * dp));  // 2/((1−x²)p'²), halved: mean, not sum
      }
    }
    return t;
  }();
  return table[std::clamp(n, 1, kMaxNodes)];
}

// Nodes along a smear of length L for a Gaussian part of σe (footprint included). The worst
// integrand is a step whose normal lies along the smear, a Φ of width σe across the L-long
// interval; the n-point rule reaches 1e-4 of the contrast on it from n = 0.75·L/σe + 2 (checked
// for L/σe = 2–40, as the mean of Φ((t − c)/σe) against its closed form, worst over c).
int SmearNodeCount(double length_px, double sigma_e) {
  return std::clamp(static_cast<int>(std::ceil(0.75 * length_px / sigma_e)) + 2, 2, kMaxNodes);
}

// The PSF the teeth are seen through besides their own isotropic σ: the frame's traceless
// Gaussian excess W, or a linear smear — a segment of `length` along `theta` (rad, image axes)
// — whose convolution is the mean of the Gaussian model over `nodes` points along it.
struct Psf {
  Eigen::Vector2d qr = Eigen::Vector2d::Zero();
  bool smear = false;
  double length = 0.0, theta = 0.0;
  int nodes = 0;
};

// Φ₂(h, k; ρ) and its derivatives for one ρ (|ρ| ≤ 0.95) at many (h, k): the smear model
// evaluates a wedge at every node of every pixel with the correlation fixed by the tooth's
// leans, so the quadrature's angles are computed once. Where h or k is beyond ±8 the wedge is
// 0, Φ(h) or Φ(k) to 1e-15, which spares most nodes of a patch (its part and background).
class FixedRhoBvn {
 public:
  explicit FixedRhoBvn(double rho)
      : rho_(rho), q_(std::sqrt(1 - rho * rho)), direct_(std::abs(rho) > 0.95) {
    const double top = std::asin(rho);
    int j = 0;
    for (int i = 0; i < 5; ++i)
      for (int sign : {-1, 1}) {
        const double t = 0.5 * top * (1 + sign * kGl10X[i]);
        const double st = std::sin(t);
        st_[j] = st;
        inv2c_[j] = 1 / (2 * (1 - st * st));
        wt_[j] = kGl10W[i] * 0.5 * top / (2 * kPi);
        ++j;
      }
  }
  // Value; with `d` also ∂/∂h, ∂/∂k, ∂/∂ρ.
  double operator()(double h, double k, double phi_h, double cdf_h, double phi_k, double cdf_k,
                    Eigen::Vector3d* d) const {
    if (h < -kFar || k < -kFar) {
      if (d) d->setZero();
      return 0.0;
    }
    if (k > kFar) {
      if (d) *d = Eigen::Vector3d(phi_h, 0, 0);
      return cdf_h;
    }
    if (h > kFar) {
      if (d) *d = Eigen::Vector3d(0, phi_k, 0);
      return cdf_k;
    }
    if (direct_) {  // a lean beyond the fit's clamps (a caller's start): the general Φ₂
      if (d)
        *d = Eigen::Vector3d(phi_h * Cdf((k - rho_ * h) / q_), phi_k * Cdf((h - rho_ * k) / q_),
                             Density2(h, k, rho_));
      return BivariateNormalCdf(h, k, rho_);
    }
    const double hh = h * h + k * k, hk = 2 * h * k;
    double sum = 0;
    for (int j = 0; j < 10; ++j) sum += wt_[j] * std::exp(-(hh - hk * st_[j]) * inv2c_[j]);
    if (d)
      *d = Eigen::Vector3d(phi_h * Cdf((k - rho_ * h) / q_), phi_k * Cdf((h - rho_ * k) / q_),
                           std::exp(-(hh - rho_ * hk) / (2 * q_ * q_)) / (2 * kPi * q_));
    return cdf_h * cdf_k + sum;
  }

 private:
  static constexpr double kFar = 8.0;
  double rho_, q_;
  bool direct_;
  double st_[10], inv2c_[10], wt_[10];
};

// One tooth's model at fixed parameters, pixel by pixel: the Gaussian-W model as Model() has it,
// or the smear model, P_smear(x) = mean over t ∈ [−L/2, L/2] of P(x − t·u) under the tooth's
// isotropic Gaussian (σ² + 1/12: its ρ are −sin β and every edge is blurred alike), with what
// does not depend on the pixel computed once. The gradient is over Grad's slots, with (L, θ) in
// those of (q, r).
class ToothModel {
 public:
  ToothModel(const Params& p, const Psf& psf, const Patch& patch)
      : p_(p),
        psf_(psf),
        patch_(patch),
        b1_(psf.smear ? -std::sin(p(3)) : 0.0),
        b2_(psf.smear ? -std::sin(p(4)) : 0.0) {
    if (!psf.smear) return;
    const double kappa = patch.kappa;
    cl_ = std::cos(p(3));
    sl_ = std::sin(p(3));
    cr_ = std::cos(p(4));
    sr_ = std::sin(p(4));
    ycl_ = p(0) - 0.5 * kappa * p(1) * p(1);
    ycr_ = p(0) - 0.5 * kappa * p(2) * p(2);
    ve_ = p(7) * p(7) + kFootprintVar;
    inv_ = 1 / std::sqrt(ve_);
    const Eigen::Vector2d u(std::cos(psf.theta), std::sin(psf.theta));
    const Eigen::Vector2d du(-u.y(), u.x());
    u_ = Eigen::Vector2d(u.dot(patch.ex), u.dot(patch.ey));
    du_ = Eigen::Vector2d(du.dot(patch.ex), du.dot(patch.ey));
    nodes_ = &GaussLegendre(psf.nodes);
  }

  double operator()(const Sample& smp, Grad* grad) const {
    if (!psf_.smear) return Model(p_, psf_.qr, patch_, smp, grad);
    const double kappa = patch_.kappa, xl = p_(1), xr = p_(2), s = p_(7);
    const double half = 0.5 * psf_.length;
    double P = 0;
    // ∂P/∂ of h, x_L, x_R, β_L, β_R, s, L, θ.
    Eigen::Matrix<double, 8, 1> dP = Eigen::Matrix<double, 8, 1>::Zero();
    for (size_t i = 0; i < nodes_->x.size(); ++i) {
      const double xi = nodes_->x[i], w = nodes_->w[i], tau = half * xi;
      const double x = smp.x - tau * u_.x(), y = smp.y - tau * u_.y();
      const double d0 = p_(0) - 0.5 * kappa * x * x - y;
      const double d1 = cl_ * (x - xl) - sl_ * (y - ycl_);
      const double d2 = -cr_ * (x - xr) - sr_ * (y - ycr_);
      const double u0 = d0 * inv_, u1 = -d1 * inv_, u2 = -d2 * inv_;
      const double c0 = Cdf(u0), c1 = Cdf(u1), c2 = Cdf(u2);
      if (!grad) {
        P += w * (c0 - b1_(u0, u1, 0, c0, 0, c1, nullptr) - b2_(u0, u2, 0, c0, 0, c2, nullptr));
        continue;
      }
      const double f0 = Pdf(u0), f1 = Pdf(u1), f2 = Pdf(u2);
      Eigen::Vector3d e1, e2;
      P += w * (c0 - b1_(u0, u1, f0, c0, f1, c1, &e1) - b2_(u0, u2, f0, c0, f2, c2, &e2));
      const double P_u0 = f0 - e1(0) - e2(0), P_u1 = -e1(1), P_u2 = -e2(1);
      const double P_r1 = -e1(2), P_r2 = -e2(2);
      // The pixel's shifted position enters through all three distances.
      const double gx = (-P_u0 * kappa * x - P_u1 * cl_ + P_u2 * cr_) * inv_;
      const double gy = (-P_u0 + P_u1 * sl_ + P_u2 * sr_) * inv_;
      dP(0) += w * (P_u0 - P_u1 * sl_ - P_u2 * sr_) * inv_;
      dP(1) += w * P_u1 * (cl_ + sl_ * kappa * xl) * inv_;
      dP(2) += w * -P_u2 * (cr_ - sr_ * kappa * xr) * inv_;
      dP(3) += w * (P_u1 * (sl_ * (x - xl) + cl_ * (y - ycl_)) * inv_ - P_r1 * cl_);
      dP(4) += w * (-P_u2 * (sr_ * (x - xr) - cr_ * (y - ycr_)) * inv_ - P_r2 * cr_);
      dP(5) += w * -(s / ve_) * (P_u0 * u0 + P_u1 * u1 + P_u2 * u2);
      dP(6) += w * -0.5 * xi * (gx * u_.x() + gy * u_.y());
      dP(7) += w * -tau * (gx * du_.x() + gy * du_.y());
    }
    const double b = p_(6);
    if (grad) {
      *grad << b * dP.head<5>(), 1.0, P, b * dP.tail<3>();
    }
    return p_(5) + b * P;
  }

 private:
  const Params& p_;
  const Psf& psf_;
  const Patch& patch_;
  FixedRhoBvn b1_, b2_;
  double cl_ = 0, sl_ = 0, cr_ = 0, sr_ = 0, ycl_ = 0, ycr_ = 0, ve_ = 0, inv_ = 0;
  Eigen::Vector2d u_, du_;
  const Nodes* nodes_ = nullptr;
};

double Cost(const Params& p, const Psf& psf, const Patch& patch) {
  const ToothModel model(p, psf, patch);
  double c = 0;
  for (const Sample& smp : patch.samples) {
    const double r = smp.value - model(smp, nullptr);
    c += r * r;
  }
  return c;
}

// σ of the isotropic part may not fall below what keeps Σ's minor variance at kMinVar.
double MinSigma(const Eigen::Vector2d& qr) {
  return std::sqrt(std::max(0.05 * 0.05, qr.norm() - kFootprintVar + kMinVar));
}

// The range a step may take a tooth into: flank leans the fit can follow, σ from `s_min` (the
// PSF's floor) to 10 px.
void ClampToFittedRange(double s_min, Params* p) {
  (*p)(3) = std::clamp((*p)(3), -0.6, 1.2);
  (*p)(4) = std::clamp((*p)(4), -0.6, 1.2);
  (*p)(7) = std::clamp((*p)(7), s_min, 10.0);
}

// Levenberg–Marquardt over a tooth's eight parameters with W fixed, from `p`. Returns the cost.
double FitPatch(const Patch& patch, const Psf& psf, const ToothTipFitOptions& options, Params* pp) {
  Params& p = *pp;
  const double s_min = MinSigma(psf.qr);
  p(7) = std::clamp(p(7), s_min, 10.0);
  double cost = Cost(p, psf, patch), lambda = 1e-3;
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::Matrix<double, 8, 8> JtJ = Eigen::Matrix<double, 8, 8>::Zero();
    Eigen::Matrix<double, 8, 1> Jtr = Eigen::Matrix<double, 8, 1>::Zero();
    const ToothModel model(p, psf, patch);
    for (const Sample& smp : patch.samples) {
      Grad g10;
      const double r = smp.value - model(smp, &g10);
      const Eigen::Matrix<double, 8, 1> g = g10.head<8>();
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
      ClampToFittedRange(s_min, &next);
      const double c = Cost(next, psf, patch);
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
  return cost;
}

// W's normal equations from one tooth at its fitted parameters, the tooth's own eight
// eliminated: S = C − BᵀA⁻¹B, t = g_W − BᵀA⁻¹g_θ (A, B, C the blocks of JᵀJ, g = Jᵀr).
void ReducedNormalEquations(const Patch& patch, const Params& p, const Psf& psf, Eigen::Matrix2d* S,
                            Eigen::Vector2d* t) {
  Eigen::Matrix<double, 10, 10> JtJ = Eigen::Matrix<double, 10, 10>::Zero();
  Grad Jtr = Grad::Zero();
  const ToothModel model(p, psf, patch);
  for (const Sample& smp : patch.samples) {
    Grad g;
    const double r = smp.value - model(smp, &g);
    JtJ.noalias() += g * g.transpose();
    Jtr.noalias() += g * r;
  }
  const Eigen::Matrix<double, 8, 8> A = JtJ.topLeftCorner<8, 8>();
  const Eigen::Matrix<double, 8, 2> B = JtJ.topRightCorner<8, 2>();
  const Eigen::LDLT<Eigen::Matrix<double, 8, 8>> ldlt(A);
  const Eigen::Matrix<double, 8, 2> AiB = ldlt.solve(B);
  *S = JtJ.bottomRightCorner<2, 2>() - B.transpose() * AiB;
  *t = Jtr.tail<2>() - AiB.transpose() * Jtr.head<8>();
}

// The patch (the tip land and the upper flanks with the blur's reach around them) and the start.
std::string BuildPatch(const cv::Mat& image, const Eigen::Vector2d& low,
                       const Eigen::Vector2d& high, const Eigen::Vector2d& outward,
                       double curvature, double initial_sigma_px, double reach_sigma_px,
                       const ToothTipFitOptions& options, Patch* patch, Params* start) {
  Patch& pa = *patch;
  pa.ey = outward.normalized();
  pa.ex = Eigen::Vector2d(pa.ey.y(), -pa.ey.x());
  if ((high - low).dot(pa.ex) < 0) pa.ex = -pa.ex;
  pa.origin = 0.5 * (low + high);
  auto local = [&](const Eigen::Vector2d& q) {
    return Eigen::Vector2d((q - pa.origin).dot(pa.ex), (q - pa.origin).dot(pa.ey));
  };
  Eigen::Matrix2d R;
  R.row(0) = pa.ex.transpose();
  R.row(1) = pa.ey.transpose();
  pa.Eq = R * Eigen::Vector2d(1, -1).asDiagonal() * R.transpose();
  Eigen::Matrix2d er;
  er << 0, 1, 1, 0;
  pa.Er = R * er * R.transpose();
  pa.l0 = local(low);
  pa.h0 = local(high);
  pa.kappa = curvature;
  const double kappa = curvature;
  const Eigen::Vector2d &l0 = pa.l0, &h0 = pa.h0;
  Params& p = *start;
  p << 0.5 * (l0.y() + 0.5 * kappa * l0.x() * l0.x() + h0.y() + 0.5 * kappa * h0.x() * h0.x()),
      l0.x(), h0.x(), options.initial_lean_rad, options.initial_lean_rad, 0, 0,
      std::max(0.3, initial_sigma_px);
  const double rs = std::max(0.3, reach_sigma_px);
  const double band = 3.0 * std::sqrt(rs * rs + kFootprintVar) + 2.0;
  const double L = options.flank_length_px;
  const double reach = L * std::sin(options.initial_lean_rad) + band + 2.0;
  std::vector<Sample>& samples = pa.samples;
  {
    const double xs[2] = {l0.x() - reach, h0.x() + reach}, ys[2] = {p(0) - L, p(0) + band};
    Eigen::Vector2d lo(1e30, 1e30), hi(-1e30, -1e30);
    for (double xv : xs)
      for (double yv : ys) {
        const Eigen::Vector2d q = pa.origin + xv * pa.ex + yv * pa.ey;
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
  if (samples.size() < 40) return "too few pixels around the tooth tip";
  // Levels: above the land is background, deep inside between the corners is part.
  double bg = 0, part = 0;
  int nbg = 0, npart = 0;
  for (const Sample& q : samples) {
    if (q.y > p(0) + 0.6 * band) bg += q.value, ++nbg;
    if (q.y < p(0) - 0.6 * band && q.x > l0.x() && q.x < h0.x()) part += q.value, ++npart;
  }
  if (nbg < 3 || npart < 3) return "no clear background and part levels around the tooth tip";
  p(5) = bg / nbg;
  p(6) = part / npart - p(5);
  if (std::abs(p(6)) < options.min_contrast) return "too little contrast at the tooth tip";
  return "";
}

ToothTipFit PatchUnusable(const std::string& why) {
  ToothTipFit fit;
  fit.status = ToothTipFitStatus::kPatchUnusable;
  fit.message = why;
  return fit;
}

// The result of a fitted patch: corners, σ, the predicted radial σ from rms²·(JᵀJ)⁻¹ (W fixed:
// its error is common to all teeth and moves the conic, not one corner against the others).
ToothTipFit Finish(const Patch& patch, const Params& p, const Psf& psf, double cost,
                   const Eigen::Vector2d& low, const Eigen::Vector2d& high,
                   const ToothTipFitOptions& options) {
  ToothTipFit fit;
  {
    Eigen::Matrix<double, 8, 8> JtJ = Eigen::Matrix<double, 8, 8>::Zero();
    const ToothModel model(p, psf, patch);
    for (const Sample& smp : patch.samples) {
      Grad g10;
      model(smp, &g10);
      const Eigen::Matrix<double, 8, 1> g = g10.head<8>();
      JtJ.noalias() += g * g.transpose();
    }
    const Eigen::Matrix<double, 8, 8> C = JtJ.ldlt().solve(Eigen::Matrix<double, 8, 8>::Identity());
    fit.radial_sigma_px =
        std::sqrt(std::max(0.0, C(0, 0)) * cost / std::max<size_t>(1, patch.samples.size() - 8));
  }
  const double kappa = patch.kappa;
  auto corner = [&](double xc) {
    return Eigen::Vector2d(patch.origin + xc * patch.ex +
                           (p(0) - 0.5 * kappa * xc * xc) * patch.ey);
  };
  fit.low_corner = corner(p(1));
  fit.high_corner = corner(p(2));
  fit.sigma_px = p(7);
  fit.contrast = p(6);
  fit.rms = std::sqrt(cost / patch.samples.size());
  fit.pixels = static_cast<int>(patch.samples.size());
  if (!(fit.low_corner - low).allFinite() ||
      (fit.low_corner - low).norm() > options.max_corner_shift_px ||
      (fit.high_corner - high).norm() > options.max_corner_shift_px) {
    fit.status = ToothTipFitStatus::kMovedTooFar;
    fit.message = "the tooth-tip model moved a corner too far";
    return fit;
  }
  if (!(p(2) > p(1))) {
    fit.status = ToothTipFitStatus::kNoLandWidth;
    fit.message = "the fitted tip land has no width";
    return fit;
  }
  fit.status = ToothTipFitStatus::kOk;
  return fit;
}

// Levenberg–Marquardt over the smear's length and direction and the listed teeth's own eight
// parameters together, teeth weighted by 1/var. The normal equations are an arrowhead (each tooth
// couples only to the smear), so a step solves the smear's 2×2 system with every tooth
// eliminated (Schur complement, as for W) and back-substitutes each tooth's step: one gradient
// pass per step, where refitting every tooth after each step of the smear (W's way) costs a whole
// LM fit of each, and the smear model costs `nodes` Gaussian models per pixel. Returns the
// weighted cost at the end; `costs` are the teeth's own.
double FitSmear(const std::vector<Patch>& patches, const std::vector<int>& used,
                const std::vector<double>& var, const ToothTipFitOptions& options, Psf* psf_io,
                std::vector<Params>* params_io, std::vector<double>* costs) {
  Psf& psf = *psf_io;
  std::vector<Params>& params = *params_io;
  const int m = static_cast<int>(used.size());
  const double s_floor = MinSigma(Eigen::Vector2d::Zero());
  // Enough nodes for the narrowest tooth's Gaussian; only ever more, so that the cost the steps
  // are judged by does not drop with a coarser rule.
  auto grow_nodes = [&]() {
    double s_min = 10.0;
    for (int k : used) s_min = std::min(s_min, params[k](7));
    const int n = SmearNodeCount(psf.length, std::sqrt(s_min * s_min + kFootprintVar));
    if (n <= psf.nodes) return false;
    psf.nodes = n;
    return true;
  };
  auto total_cost = [&](const Psf& f, const std::vector<Params>& ps, std::vector<double>* c) {
    ParallelFor(
        0, m, [&](int i) { (*c)[used[i]] = Cost(ps[used[i]], f, patches[used[i]]); },
        options.threads);
    double t = 0;
    for (int k : used) t += (*c)[k] / var[k];
    return t;
  };
  grow_nodes();
  double total = total_cost(psf, params, costs);
  const size_t n = patches.size();
  std::vector<Eigen::Matrix<double, 10, 10>> H(n);
  std::vector<Grad> g(n);
  std::vector<Eigen::Matrix<double, 8, 2>> AiB(n);
  std::vector<Params> Aig(n), next = params;
  std::vector<double> next_costs = *costs;
  double lambda = 1e-3;
  for (int it = 0; it < options.smear_iterations; ++it) {
    ParallelFor(
        0, m,
        [&](int i) {
          const int k = used[i];
          H[k].setZero();
          g[k].setZero();
          const ToothModel model(params[k], psf, patches[k]);
          for (const Sample& smp : patches[k].samples) {
            Grad j;
            const double r = smp.value - model(smp, &j);
            H[k].noalias() += j * j.transpose();
            g[k].noalias() += j * r;
          }
        },
        options.threads);
    bool improved = false, converged = false;
    for (int attempt = 0; attempt < 8 && !improved; ++attempt) {
      Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
      Eigen::Vector2d t = Eigen::Vector2d::Zero();
      for (int k : used) {
        Eigen::Matrix<double, 8, 8> A = H[k].topLeftCorner<8, 8>();
        for (int i = 0; i < 8; ++i) A(i, i) *= 1 + lambda;
        Eigen::Matrix2d C = H[k].bottomRightCorner<2, 2>();
        for (int i = 0; i < 2; ++i) C(i, i) *= 1 + lambda;
        const Eigen::Matrix<double, 8, 2> B = H[k].topRightCorner<8, 2>();
        const Eigen::LDLT<Eigen::Matrix<double, 8, 8>> ldlt(A);
        AiB[k] = ldlt.solve(B);
        Aig[k] = ldlt.solve(g[k].head<8>());
        S += (C - B.transpose() * AiB[k]) / var[k];
        t += (g[k].tail<2>() - AiB[k].transpose() * g[k].head<8>()) / var[k];
      }
      const Eigen::Vector2d d = S.ldlt().solve(t);
      if (!d.allFinite()) break;
      Psf trial = psf;
      trial.length = std::max(0.5, psf.length + d(0));
      trial.theta = psf.theta + d(1);
      // The step in pixels: the length's, the segment ends' turn, the teeth's land and corners.
      double step = std::max(std::abs(d(0)), 0.5 * psf.length * std::abs(d(1)));
      for (int k : used) {
        const Params delta = Aig[k] - AiB[k] * d;
        next[k] = params[k] + delta;
        ClampToFittedRange(s_floor, &next[k]);
        step = std::max({step, std::abs(delta(0)), std::abs(delta(1)), std::abs(delta(2))});
      }
      const double c = total_cost(trial, next, &next_costs);
      if (c < total) {
        psf = trial;
        for (int k : used) {
          params[k] = next[k];
          (*costs)[k] = next_costs[k];
        }
        total = c;
        lambda = std::max(1e-7, lambda / 10);
        improved = true;
        converged = step < 1e-4;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) converged = true;  // no step lowers the cost: the minimum at this precision
    if (converged) {
      if (!grow_nodes()) break;
      total = total_cost(psf, params, costs);
    }
  }
  return total;
}

double WrapDegrees180(double rad) {
  double deg = std::fmod(rad * 180.0 / kPi, 180.0);
  if (deg < 0) deg += 180.0;
  return deg;
}

// Φ₂ for ρ > 0.95 from the other end of Plackett's integral: Φ₂(h, k; ρ) = Φ(min(h, k)) −
// ∫_ρ^1 φ₂ dr. With c = √(1 − r²) the integrand is exp(−a²/2c²)·G(c), a = |h − k|,
// G = exp(−hk/(1 + √(1−c²)))/√(1−c²): a boundary layer of width ~a at c = 0 that quadrature
// misses when a ≪ √(1 − ρ²). Its G(0) part has a closed form, ∫₀^{c0} exp(−a²/2c²) dc =
// c0·exp(−a²/2c0²) − a√(2π)Φ(−a/c0); the remainder vanishes like c² at the layer and is smooth.
double BivariateNormalCdfNearOne(double h, double k, double rho) {
  const double c0 = std::sqrt((1 - rho) * (1 + rho));
  const double a = std::abs(h - k), W = a / c0, hk = h * k;
  // Φ(−W)/φ(W), by its asymptotic series where erfc would underflow.
  double mills;
  if (W < 30) {
    mills = 0.5 * std::erfc(W * kInvSqrt2) / (kInvSqrt2Pi * std::exp(-0.5 * W * W));
  } else {
    const double i2 = 1 / (W * W);
    mills = (1 - i2 * (1 - 3 * i2 * (1 - 5 * i2))) / W;
  }
  // Exponents combined before exp: every one is ≤ 0 (the quadratic form is positive), while
  // exp(−hk/2) alone overflows for far pixels under a thin PSF.
  const double layer = std::exp(-0.5 * hk - 0.5 * W * W) * (c0 - a * mills);
  double rest = 0;
  for (int i = 0; i < 5; ++i) {
    for (int sign : {-1, 1}) {
      const double c = 0.5 * c0 * (1 + sign * kGl10X[i]);
      const double sq = std::sqrt(1 - c * c), e = -0.5 * a * a / (c * c);
      rest += kGl10W[i] * (std::exp(e - hk / (1 + sq)) / sq - std::exp(e - 0.5 * hk));
    }
  }
  rest *= 0.5 * c0;
  return Cdf(std::min(h, k)) - (layer + rest) / (2 * kPi);
}

}  // namespace

double BivariateNormalCdf(double h, double k, double rho) {
  // Φ₂ = Φ(h)Φ(k) + (1/2π) ∫₀^{asin ρ} exp(−(h² + k² − 2hk sin θ) / (2 cos² θ)) dθ, by 10-point
  // Gauss–Legendre (|ρ| ≤ 0.95 keeps the integrand smooth: error < 1e-8); beyond, from ρ = 1.
  if (rho > 0.95) return BivariateNormalCdfNearOne(h, k, std::min(rho, kMaxRho));
  if (rho < -0.95) return Cdf(h) - BivariateNormalCdfNearOne(h, -k, std::min(-rho, kMaxRho));
  const double top = std::asin(rho);
  double sum = 0;
  for (int i = 0; i < 5; ++i) {
    for (int sign : {-1, 1}) {
      const double t = 0.5 * top * (1 + sign * kGl10X[i]);
      const double st = std::sin(t), ct2 = 1 - st * st;
      sum += kGl10W[i] * std::exp(-(h * h + k * k - 2 * h * k * st) / (2 * ct2));
    }
  }
  return Cdf(h) * Cdf(k) + 0.5 * top * sum / (2 * kPi);
}

ToothTipFit FitToothTip(const cv::Mat& image, const Eigen::Vector2d& low,
                        const Eigen::Vector2d& high, const Eigen::Vector2d& outward,
                        double curvature, double initial_sigma_px,
                        const ToothTipFitOptions& options, const Eigen::Vector2d& excess_qr) {
  options.Validate();
  Patch patch;
  Params p;
  // The patch must hold the blur's reach along its widest direction.
  const double reach_sigma = std::sqrt(initial_sigma_px * initial_sigma_px + excess_qr.norm());
  const std::string why = BuildPatch(image, low, high, outward, curvature, initial_sigma_px,
                                     reach_sigma, options, &patch, &p);
  if (!why.empty()) return PatchUnusable(why);
  Psf psf;
  psf.qr = excess_qr;
  const double cost = FitPatch(patch, psf, options, &p);
  return Finish(patch, p, psf, cost, low, high, options);
}

ToothTipFit FitToothTipUnderSmear(const cv::Mat& image, const Eigen::Vector2d& low,
                                  const Eigen::Vector2d& high, const Eigen::Vector2d& outward,
                                  double curvature, double initial_sigma_px,
                                  const ToothTipSmear& smear, const ToothTipFitOptions& options,
                                  ToothTipSmear* fitted_smear) {
  options.Validate();
  if (!(smear.length_px > 0) || !std::isfinite(smear.length_px) ||
      !std::isfinite(smear.direction_deg))
    throw InputError("smear: length_px must be positive and finite, direction_deg finite");
  std::vector<Patch> patch(1);
  std::vector<Params> p(1);
  // The patch must hold the smear's reach (its half length) besides the Gaussian's.
  const double L = smear.length_px;
  const double reach_sigma = std::sqrt(initial_sigma_px * initial_sigma_px + L * L / 12.0);
  const std::string why = BuildPatch(image, low, high, outward, curvature, initial_sigma_px,
                                     reach_sigma, options, &patch[0], &p[0]);
  if (!why.empty()) return PatchUnusable(why);
  Psf psf;
  psf.smear = true;
  psf.length = L;
  psf.theta = smear.direction_deg * kPi / 180.0;
  // The tooth's σ is not known before the fit: nodes for the narrowest it may take.
  const double s_floor = MinSigma(Eigen::Vector2d::Zero());
  psf.nodes = SmearNodeCount(L, std::sqrt(s_floor * s_floor + kFootprintVar));
  std::vector<double> cost{FitPatch(patch[0], psf, options, &p[0])};
  if (fitted_smear) {
    FitSmear(patch, {0}, {1.0}, options, &psf, &p, &cost);
    fitted_smear->length_px = psf.length;
    fitted_smear->direction_deg = WrapDegrees180(psf.theta);
  }
  return Finish(patch[0], p[0], psf, cost[0], low, high, options);
}

namespace {

struct ToothSeed {
  Eigen::Vector2d centre;
  size_t first;           // the tooth's first corner (for an inferred tooth, its neighbour's)
  bool inferred = false;  // no corner pointed to it: FillToothGaps placed it
};

// Seeds for the teeth between two found teeth a few pitches apart, spaced evenly in the tip
// ellipse's angle. The spacing comes from the found teeth themselves (the gap over the rounded
// number of pitches in it), so a tooth count one off in the spec does not move the seeds, and the
// fit then places each tooth where the image has it.
void FillToothGaps(const EllipseParams& tip, int teeth_count, int max_gap_pitches,
                   std::vector<ToothSeed>* teeth) {
  const size_t n = teeth->size();
  if (n < 2 || max_gap_pitches < 2) return;
  struct Polar {
    double rho, theta;
    size_t index;
  };
  std::vector<Polar> polar(n);
  for (size_t k = 0; k < n; ++k) {
    EllipticalCoordinates(tip, (*teeth)[k].centre, &polar[k].rho, &polar[k].theta);
    polar[k].index = k;
  }
  std::sort(polar.begin(), polar.end(),
            [](const Polar& a, const Polar& b) { return a.theta < b.theta; });
  const double pitch = 2 * kPi / teeth_count;
  std::vector<std::pair<double, ToothSeed>> inferred;  // (angle, seed)
  for (size_t k = 0; k < n; ++k) {
    const Polar& a = polar[k];
    const Polar& b = polar[(k + 1) % n];
    const double gap = k + 1 < n ? b.theta - a.theta : b.theta + 2 * kPi - a.theta;
    const int pitches = static_cast<int>(std::lround(gap / pitch));
    if (pitches < 2 || pitches > max_gap_pitches || std::abs(gap / pitches - pitch) > 0.15 * pitch)
      continue;
    for (int j = 1; j < pitches; ++j) {
      const double f = static_cast<double>(j) / pitches;
      const double theta = a.theta + f * gap;
      inferred.push_back({std::remainder(theta, 2 * kPi),
                          {EllipsePoint(tip, a.rho + f * (b.rho - a.rho), theta),
                           (*teeth)[f < 0.5 ? a.index : b.index].first, true}});
    }
  }
  if (inferred.empty()) return;
  // In angle order, as the corners came: consecutive corners are neighbours downstream.
  std::vector<std::pair<double, ToothSeed>> sorted;
  for (const Polar& p : polar) sorted.push_back({p.theta, (*teeth)[p.index]});
  sorted.insert(sorted.end(), inferred.begin(), inferred.end());
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  teeth->resize(sorted.size());
  for (size_t k = 0; k < sorted.size(); ++k) (*teeth)[k] = sorted[k].second;
}

}  // namespace

std::vector<TipCorner> RefineTipCornersByToothModel(const cv::Mat& image,
                                                    const std::vector<TipCorner>& corners,
                                                    const EllipseParams& tip, double tip_land_px,
                                                    double sigma_px,
                                                    const ToothTipFitOptions& options,
                                                    ToothTipBlur* blur_out) {
  options.Validate();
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
  std::vector<ToothSeed> teeth;
  for (size_t i = 0; i < corners.size();) {
    Eigen::Vector2d sum = centres[i];
    size_t j = i + 1;
    while (j < corners.size() && (centres[j] - centres[i]).norm() < 0.5 * tip_land_px)
      sum += centres[j++];
    teeth.push_back({sum / static_cast<double>(j - i), i, false});
    i = j;
  }
  if (options.teeth > 0) FillToothGaps(tip, options.teeth, options.max_gap_fill_pitches, &teeth);
  // The teeth's fits are independent: each writes its own slot and everything summed over teeth
  // is summed in tooth order below, so the result is the serial loop's, bit for bit, whatever
  // the thread count.
  const int n = static_cast<int>(teeth.size());
  std::vector<Patch> patches(n);
  std::vector<Params> params(n);
  std::vector<double> costs(n, 0.0);
  std::vector<Eigen::Vector2d> lows(n), highs(n);
  std::vector<ToothTipFit> fits(n);
  ParallelFor(
      0, n,
      [&](int k) {
        const Eigen::Vector2d& centre = teeth[k].centre;
        const Eigen::Vector2d t = tangent_ccw(centre);
        lows[k] = centre - 0.5 * tip_land_px * t;
        highs[k] = centre + 0.5 * tip_land_px * t;
        const Eigen::Vector2d outward = RadialDirection(tip, centre);
        const double kappa = EllipseCurvatureAt(tip, centre);
        const std::string why = BuildPatch(image, lows[k], highs[k], outward, kappa, sigma_px,
                                           sigma_px, options, &patches[k], &params[k]);
        if (!why.empty()) {
          fits[k].status = ToothTipFitStatus::kPatchUnusable;
          fits[k].message = why;
          return;
        }
        costs[k] = FitPatch(patches[k], Psf(), options, &params[k]);
        fits[k] = Finish(patches[k], params[k], Psf(), costs[k], lows[k], highs[k], options);
      },
      options.threads);

  // The frame's W. Teeth enter weighted by their own residual variance (contrast and noise differ
  // around the turn); teeth fitting far worse than the median (a glint, an occluder's edge) stay
  // out, since W is shared and one of them would bend it for all.
  ToothTipBlur blur;
  Eigen::Vector2d qr = Eigen::Vector2d::Zero();
  Psf smear;
  std::vector<double> var(n, 0.0);
  std::vector<int> used;
  {
    std::vector<double> rms;
    for (int k = 0; k < n; ++k)
      if (fits[k].ok()) rms.push_back(fits[k].rms);
    if (!rms.empty()) {
      std::nth_element(rms.begin(), rms.begin() + rms.size() / 2, rms.end());
      const double med = rms[rms.size() / 2];
      for (int k = 0; k < n; ++k)
        if (fits[k].ok() && fits[k].rms <= 2.0 * med) {
          used.push_back(k);
          var[k] = std::max(fits[k].rms * fits[k].rms, 1e-6);
        }
    }
  }
  std::vector<ToothTipFit> iso_fits;
  if (options.fit_anisotropy && used.size() >= 8) {
    iso_fits = fits;
    std::vector<Params> p_iso = params;
    std::vector<Eigen::Matrix2d> Sk(n);
    std::vector<Eigen::Vector2d> tk(n);
    Eigen::Matrix2d S = Eigen::Matrix2d::Zero();
    auto normal_equations = [&]() {
      ParallelFor(
          0, static_cast<int>(used.size()),
          [&](int i) {
            const int k = used[i];
            Psf psf;
            psf.qr = qr;
            ReducedNormalEquations(patches[k], params[k], psf, &Sk[k], &tk[k]);
          },
          options.threads);
      S.setZero();
      Eigen::Vector2d t = Eigen::Vector2d::Zero();
      for (int k : used) {
        S += Sk[k] / var[k];
        t += tk[k] / var[k];
      }
      return t;
    };
    auto median_v = [&]() {
      std::vector<double> v;
      for (int k : used) v.push_back(params[k](7) * params[k](7) + kFootprintVar);
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      return v[v.size() / 2];
    };
    bool converged = false;
    for (int round = 0; round < options.anisotropy_rounds; ++round) {
      const Eigen::Vector2d t = normal_equations();
      if (!(S.determinant() > 0) || !(S.trace() > 0)) break;
      Eigen::Vector2d step = S.ldlt().solve(t);
      // From W = 0 the first step is the estimate itself: where it is neither significant nor
      // sizeable the PSF is isotropic and the refits are not worth their time (a Gaussian frame
      // then costs one normal-equation pass more than the isotropic model alone).
      if (round == 0 && (step.dot(S * step) < options.min_anisotropy_chi2 ||
                         step.norm() < 0.5 * options.min_relative_anisotropy * median_v()))
        break;
      // Gauss–Newton on W is steep near a rank-one Σ (a pure smear: the minor variance is the
      // pixel's 1/12 alone, |W| ≈ 0.98 of the isotropic variance), so the step is capped. W is
      // not capped by the teeth's current σ: the step already counts on their σ growing with it
      // (the Schur complement), and FitPatch holds each σ where Σ stays positive definite.
      const double v = median_v(), cap = 0.5 * v;
      if (step.norm() > cap) step *= cap / step.norm();
      qr += step;
      ParallelFor(
          0, static_cast<int>(used.size()),
          [&](int i) {
            const int k = used[i];
            Psf psf;
            psf.qr = qr;
            costs[k] = FitPatch(patches[k], psf, options, &params[k]);
          },
          options.threads);
      if (step.norm() < 1e-3 * v) {
        converged = true;
        break;
      }
    }
    normal_equations();  // S at the final W: its information, for the significance
    blur.chi2 = qr.dot(S * qr);
    blur.teeth = static_cast<int>(used.size());
    const double v = median_v();
    blur.anisotropic = converged && blur.chi2 > options.min_anisotropy_chi2 &&
                       qr.norm() > options.min_relative_anisotropy * v;
    // Every tooth again under `psf`, the teeth left out of its frame-wide estimate included.
    auto refit_every_tooth = [&](const Psf& psf) {
      ParallelFor(
          0, n,
          [&](int k) {
            if (patches[k].samples.empty() || !iso_fits[k].ok()) return;
            if (std::find(used.begin(), used.end(), k) == used.end())
              costs[k] = FitPatch(patches[k], psf, options, &params[k]);
            fits[k] = Finish(patches[k], params[k], psf, costs[k], lows[k], highs[k], options);
          },
          options.threads);
    };
    if (blur.anisotropic) {
      Psf w_psf;
      w_psf.qr = qr;
      refit_every_tooth(w_psf);
    }
    // A smear is a segment, and the Gaussian W leaves its corners a few hundredths of a pixel off
    // in a pattern that follows the teeth's direction against it. From W's reading (its length
    // ~15 % long, its direction) the segment ⊗ Gaussian model is fitted, and kept where it
    // describes the teeth better than W (an astigmatic lens's PSF is Gaussian: W stays).
    if (blur.anisotropic && options.fit_smear) {
      const double w = qr.norm();
      smear.smear = true;
      smear.length = std::sqrt(24.0 * w);
      smear.theta = 0.5 * std::atan2(qr(1), qr(0));
      // W's minor variance is the Gaussian part's: σ² + 1/12 − |W|.
      std::vector<Params> ps = params;
      const double s_floor = MinSigma(Eigen::Vector2d::Zero());
      for (Params& p : ps) p(7) = std::sqrt(std::max(s_floor * s_floor, p(7) * p(7) - w));
      std::vector<double> smear_costs = costs;
      double w_total = 0;
      for (int k : used) w_total += costs[k] / var[k];
      const double s_total = FitSmear(patches, used, var, options, &smear, &ps, &smear_costs);
      blur.smear_cost_ratio = s_total / w_total;
      if (s_total < w_total) {
        blur.smear = true;
        params = ps;
        costs = smear_costs;
        refit_every_tooth(smear);
      }
    }
    if (!blur.anisotropic) {
      qr.setZero();
      params = p_iso;
      fits = iso_fits;
    }
  }
  {
    std::vector<double> s;
    for (int k = 0; k < n; ++k)
      if (fits[k].ok()) s.push_back(fits[k].sigma_px);
    double sigma = 0;
    if (!s.empty()) {
      std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
      sigma = s[s.size() / 2];
    }
    const double w = qr.norm();
    blur.q = qr(0);
    blur.r = qr(1);
    if (blur.smear) {
      // σ is the Gaussian part's; the segment adds L²/12 along its direction.
      blur.major_px = std::sqrt(sigma * sigma + smear.length * smear.length / 12.0);
      blur.minor_px = sigma;
      blur.direction_deg = WrapDegrees180(smear.theta);
      blur.motion_length_px = smear.length;
    } else {
      blur.major_px = std::sqrt(sigma * sigma + w);
      blur.minor_px = std::sqrt(std::max(0.0, sigma * sigma - w));
      // W = |W|·[[cos 2θ, sin 2θ], [sin 2θ, −cos 2θ]]: its major axis is at θ.
      double dir = w > 0 ? 0.5 * std::atan2(qr(1), qr(0)) * 180.0 / kPi : 0.0;
      if (dir < 0) dir += 180.0;
      blur.direction_deg = dir;
      blur.motion_length_px = std::sqrt(24.0 * w);
    }
  }
  if (blur_out) *blur_out = blur;

  // Under the smear model a tooth's σ is its Gaussian part alone; the corners carry, as with W,
  // the PSF's mean variance less the footprint (trace/2 − 1/12), so that the teeth's widths and
  // their spread keep one meaning for the integrity checks.
  const double smear_var = blur.smear ? smear.length * smear.length / 24.0 : 0.0;
  std::vector<TipCorner> out;
  for (int k = 0; k < n; ++k) {
    const ToothTipFit& fit = fits[k];
    if (!fit.ok()) continue;
    for (const auto& [side, pos] :
         {std::pair<int, Eigen::Vector2d>{+1, fit.low_corner}, {-1, fit.high_corner}}) {
      TipCorner c = corners[teeth[k].first];
      c.position = pos;
      if (teeth[k].inferred) c.pixel = pos;
      c.side = side;
      double r, th;
      EllipticalCoordinates(tip, pos, &r, &th);
      c.theta = th;
      c.edge_width_px =
          blur.smear ? std::sqrt(fit.sigma_px * fit.sigma_px + smear_var) : fit.sigma_px;
      c.edge_contrast = std::abs(fit.contrast);
      c.predicted_sigma_px = fit.radial_sigma_px;
      out.push_back(c);
    }
  }
  return out;
}

void ToothTipFitOptions::Validate() const {
  const OptionChecks check("tooth-tip fit options");
  check.Positive(flank_length_px, "flank_length_px");
  check.Within(initial_lean_rad, -1.5, 1.5, "initial_lean_rad");
  check.AtLeast(max_iterations, 1, "max_iterations");
  check.Positive(max_corner_shift_px, "max_corner_shift_px");
  check.NonNegative(min_contrast, "min_contrast");
  check.IntWithin(threads, 0, 1024, "threads");
  check.NonNegative(teeth, "teeth");
  check.NonNegative(max_gap_fill_pitches, "max_gap_fill_pitches");
  check.AtLeast(anisotropy_rounds, 0, "anisotropy_rounds");
  check.NonNegative(min_anisotropy_chi2, "min_anisotropy_chi2");
  check.NonNegative(min_relative_anisotropy, "min_relative_anisotropy");
  check.AtLeast(smear_iterations, 0, "smear_iterations");
}

}  // namespace circlemetry
