#include "circlemetry/metrology/subpixel_corner.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "circlemetry/core/option_checks.h"

namespace circlemetry {
namespace {

double PixelValue(const cv::Mat& image, int x, int y) {
  return image.depth() == CV_16U ? image.at<uint16_t>(y, x) : image.at<uchar>(y, x);
}

Eigen::Vector2d Perp(const Eigen::Vector2d& t) { return {-t.y(), t.x()}; }

// The arm's frame and current edge model.
struct ArmModel {
  Eigen::Vector2d origin, t, n;
  double s0 = 0, s1 = 0;
  bool fixed_c2 = false;
  bool fixed_c1 = false;  // the direction at the vertex is known (arm frame's t)
  EdgeFit fit;
  double U(double s) const { return fit.c0 + fit.c1 * s + fit.c2 * s * s; }
  double Slope(double s) const { return fit.c1 + 2 * fit.c2 * s; }
  Eigen::Vector2d Point(double s) const { return origin + s * t + U(s) * n; }
  Eigen::Vector2d Tangent(double s) const { return t + Slope(s) * n; }
};

struct Sample {
  double s, u, value;
};

constexpr double kInvSqrt2 = 0.70710678118654752440;
constexpr double kInvSqrt2Pi = 0.39894228040143267794;

// Φ and φ from a table with cubic Hermite interpolation (|error| < 1e-9, far below what an 8- or
// 16-bit pixel can resolve): the edge fit evaluates them millions of times per frame.
class NormalTable {
 public:
  static constexpr double kRange = 8.5, kStep = 1.0 / 32;
  NormalTable() {
    const int n = static_cast<int>(2 * kRange / kStep) + 2;
    cdf_.resize(n);
    pdf_.resize(n);
    for (int i = 0; i < n; ++i) {
      const double z = -kRange + i * kStep;
      cdf_[i] = 0.5 * std::erfc(-z * kInvSqrt2);
      pdf_[i] = kInvSqrt2Pi * std::exp(-0.5 * z * z);
    }
  }
  // Φ(z) and φ(z) together.
  void Eval(double z, double* cdf, double* pdf) const {
    if (z <= -kRange) {
      *cdf = 0;
      *pdf = 0;
      return;
    }
    if (z >= kRange) {
      *cdf = 1;
      *pdf = 0;
      return;
    }
    const double x = (z + kRange) / kStep;
    const int i = static_cast<int>(x);
    const double t = x - i, h = kStep;
    // Hermite on Φ with Φ' = φ, and on φ with φ' = −zφ.
    const double h00 = (1 + 2 * t) * (1 - t) * (1 - t), h10 = t * (1 - t) * (1 - t);
    const double h01 = t * t * (3 - 2 * t), h11 = t * t * (t - 1);
    const double z0 = -kRange + i * kStep, z1 = z0 + kStep;
    *cdf = h00 * cdf_[i] + h10 * h * pdf_[i] + h01 * cdf_[i + 1] + h11 * h * pdf_[i + 1];
    *pdf = h00 * pdf_[i] - h10 * h * z0 * pdf_[i] + h01 * pdf_[i + 1] - h11 * h * z1 * pdf_[i + 1];
  }

 private:
  std::vector<double> cdf_, pdf_;
};

const NormalTable& Normal() {
  static const NormalTable table;
  return table;
}
// Edge spread function of a straight step seen by a square pixel: the step blurred by a Gaussian
// of σ = w, integrated over the pixel's footprint, which projects onto the edge normal as the
// convolution of two boxes of widths |n_x| and |n_y|. Without the footprint the model would be
// wrong by a phase-dependent amount, which for an axis-aligned edge (every pixel at the same
// phase) becomes a location bias of a few hundredths of a pixel. The footprint depends on the
// arm's normal alone, so what does not depend on d and w is computed once per arm rather than
// per pixel and iteration.
class PixelEsf {
 public:
  PixelEsf(double c, double s) : table_(Normal()) {
    if (c < s) std::swap(c, s);  // c ≥ s, c ≥ 1/√2
    c_ = c;
    one_box_ = s < 0.02;
    a_ = 0.5 * (c + s);
    b_ = 0.5 * (c - s);
    k2_ = 1.0 / (c * s);
  }
  // The value in [0, 1] at distance d from the edge and its derivatives with respect to d and w.
  void Eval(double d, double w, double* value, double* d_dd, double* d_dw) const {
    if (one_box_) {
      // One box (width c): (w/c)[Ψ1((d + c/2)/w) − Ψ1((d − c/2)/w)].
      const double zp = (d + 0.5 * c_) / w, zm = (d - 0.5 * c_) / w;
      double Pp, Pm, pp, pm;
      table_.Eval(zp, &Pp, &pp);
      table_.Eval(zm, &Pm, &pm);
      const double S1 = (zp * Pp + pp) - (zm * Pm + pm);
      *value = w / c_ * S1;
      *d_dd = (Pp - Pm) / c_;
      *d_dw = (S1 - (zp * Pp - zm * Pm)) / c_;  // ∂/∂w of (w/c)·S1(z(w)), using Ψ1' = Φ
      return;
    }
    const double z[4] = {(d + a_) / w, (d + b_) / w, (d - b_) / w, (d - a_) / w};
    const double sign[4] = {1, -1, -1, 1};
    double S2 = 0, S1 = 0, Z1 = 0;
    for (int k = 0; k < 4; ++k) {
      double P, p;
      table_.Eval(z[k], &P, &p);
      const double psi1 = z[k] * P + p;
      const double psi2 = 0.5 * (z[k] * z[k] + 1) * P + 0.5 * z[k] * p;
      S2 += sign[k] * psi2;
      S1 += sign[k] * psi1;
      Z1 += sign[k] * z[k] * psi1;
    }
    *value = w * w * k2_ * S2;
    *d_dd = w * k2_ * S1;
    *d_dw = k2_ * (2 * w * S2 - w * Z1);  // d/dw of w²·S2(z), dz/dw = −z/w
  }

 private:
  const NormalTable& table_;
  double c_ = 1, a_ = 0, b_ = 0, k2_ = 0;
  bool one_box_ = true;
};

std::vector<Sample> CollectBand(const cv::Mat& image, const ArmModel& arm, double half_width) {
  std::vector<Sample> samples;
  Eigen::Vector2d lo_corner(1e30, 1e30), hi_corner(-1e30, -1e30);
  for (double s : {arm.s0, 0.5 * (arm.s0 + arm.s1), arm.s1}) {
    for (double du : {-half_width - 1, half_width + 1}) {
      const Eigen::Vector2d p = arm.origin + s * arm.t + (arm.U(s) + du) * arm.n;
      lo_corner = lo_corner.cwiseMin(p);
      hi_corner = hi_corner.cwiseMax(p);
    }
  }
  const int x0 = std::max(0, static_cast<int>(std::floor(lo_corner.x())));
  const int y0 = std::max(0, static_cast<int>(std::floor(lo_corner.y())));
  const int x1 = std::min(image.cols - 1, static_cast<int>(std::ceil(hi_corner.x())));
  const int y1 = std::min(image.rows - 1, static_cast<int>(std::ceil(hi_corner.y())));
  // The band covers about (2·half_width + 1) px of each column or row the arm crosses.
  samples.reserve(
      static_cast<size_t>((2 * half_width + 3) * (std::max({x1 - x0, y1 - y0, 0}) + 1)));
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector2d d = Eigen::Vector2d(x, y) - arm.origin;
      const double s = d.dot(arm.t), u = d.dot(arm.n);
      if (s < arm.s0 || s > arm.s1) continue;
      if (std::abs(u - arm.U(s)) > half_width) continue;
      samples.push_back({s, u, PixelValue(image, x, y)});
    }
  }
  return samples;
}

// PixelEsf's edge spread with the pixel footprint taken as a Gaussian of the same variance,
// σ² = w² + (n_x² + n_y²)/12: one table look-up instead of four, and close to it but for the
// footprint's flat top. The first steps from a CSS start, which move the edge by up to a pixel,
// need no more; the exact model then only corrects what this one leaves.
class GaussianPixelEsf {
 public:
  GaussianPixelEsf(double c, double s) : table_(Normal()), footprint_var_((c * c + s * s) / 12) {}
  void Eval(double d, double w, double* value, double* d_dd, double* d_dw) const {
    if (w != w_) {
      w_ = w;
      inv_sigma_ = 1 / std::sqrt(w * w + footprint_var_);
    }
    const double z = d * inv_sigma_;
    double P, p;
    table_.Eval(z, &P, &p);
    *value = P;
    *d_dd = p * inv_sigma_;
    *d_dw = -p * z * w * inv_sigma_ * inv_sigma_;  // dz/dw = −z·w/σ²
  }

 private:
  const NormalTable& table_;
  double footprint_var_;
  mutable double w_ = -1, inv_sigma_ = 0;
};

// Gauss–Newton (lightly damped) fit of the blurred-step model to the band samples: first with
// GaussianPixelEsf while the steps are large, then with PixelEsf to convergence. The two stages
// spare ~30 % of the fit's time (the largest part of the detector's) and converge to the same
// edge, which only the exact model decides.
bool FitArm(const std::vector<Sample>& samples, ArmModel* arm, const EdgeIntersectionOptions& opt) {
  EdgeFit& f = arm->fit;
  if (static_cast<int>(samples.size()) < opt.min_pixels) return false;
  // Plateau levels from the two sides of the current edge.
  double sum_minus = 0, sum_plus = 0;
  int n_minus = 0, n_plus = 0;
  for (const auto& q : samples) {
    const double d = q.u - arm->U(q.s);
    if (d < -1.5) sum_minus += q.value, ++n_minus;
    if (d > 1.5) sum_plus += q.value, ++n_plus;
  }
  if (n_minus < 3 || n_plus < 3) return false;
  f.lo = sum_minus / n_minus;
  f.hi = sum_plus / n_plus;
  if (std::abs(f.hi - f.lo) < opt.min_contrast) return false;
  if (!(f.width > 0.2 && f.width < 5)) f.width = 0.8;

  // Fitted parameters, as indices into (c0, c1, lo, hi, w, c2): a known direction or curvature
  // is held.
  int active[6], np = 0;
  for (int k = 0; k < 6; ++k)
    if (!(k == 1 && arm->fixed_c1) && !(k == 5 && arm->fixed_c2)) active[np++] = k;
  double lambda = 1e-3;
  double prev_cost = std::numeric_limits<double>::infinity();
  const double c = std::abs(arm->n.x()), sn = std::abs(arm->n.y());
  const PixelEsf exact_esf(c, sn);
  const GaussianPixelEsf rough_esf(c, sn);
  // The normal equations in fixed arrays, one triangle accumulated (the products are the same
  // either way round); the solver's storage is reused across iterations.
  Eigen::MatrixXd A(np, np);
  Eigen::VectorXd b(np), solved(np);
  Eigen::LDLT<Eigen::MatrixXd> ldlt(np);
  // One damped Gauss–Newton step with `esf`; false when its normal equations have no finite
  // solution.
  double delta[6];
  double cost = 0;
  auto step = [&](const auto& esf) {
    double JtJ[6][6] = {}, Jtr[6] = {};
    cost = 0;
    const double amp = f.hi - f.lo;
    for (const Sample& q : samples) {
      const double slope = arm->Slope(q.s);
      const double g = std::sqrt(1 + slope * slope);
      const double e = q.u - arm->U(q.s);
      const double d = e / g;
      double F, dF_dd, dF_dw;
      esf.Eval(d, f.width, &F, &dF_dd, &dF_dw);
      const double r = q.value - (f.lo + amp * F);
      cost += r * r;
      const double dm_dd = amp * dF_dd;
      double J[6];
      J[0] = dm_dd * (-1 / g);
      J[1] = dm_dd * (-q.s / g - e * slope / (g * g * g));
      J[2] = 1 - F;
      J[3] = F;
      J[4] = amp * dF_dw;
      J[5] = dm_dd * (-q.s * q.s / g - e * slope * 2 * q.s / (g * g * g));
      double Jv[6];
      for (int k = 0; k < np; ++k) Jv[k] = J[active[k]];
      for (int i = 0; i < np; ++i) {
        for (int j = 0; j <= i; ++j) JtJ[i][j] += Jv[i] * Jv[j];
        Jtr[i] += Jv[i] * r;
      }
    }
    if (cost > prev_cost) lambda *= 10;
    prev_cost = cost;
    for (int i = 0; i < np; ++i) {
      for (int j = 0; j <= i; ++j) A(i, j) = A(j, i) = JtJ[i][j];
      A(i, i) *= 1 + lambda;
      b(i) = Jtr[i];
    }
    solved = ldlt.compute(A).solve(b);
    if (!solved.allFinite()) return false;
    std::fill(delta, delta + 6, 0.0);
    for (int k = 0; k < np; ++k) delta[active[k]] = solved(k);
    f.c0 += delta[0];
    f.c1 += delta[1];
    f.lo += delta[2];
    f.hi += delta[3];
    f.width = std::clamp(f.width + delta[4], 0.1, 5.0);
    f.c2 += delta[5];
    return true;
  };
  // The rough stage ends once its step no longer moves the edge by a fiftieth of a pixel. It
  // takes every sample: on every other one, the fixed band of a smear (a ramp without plateaus,
  // where the fit is barely determined) led the exact stage off to another vertex.
  bool rough_converged = false;
  for (int it = 0; it < opt.max_iterations && !rough_converged; ++it) {
    if (!step(rough_esf)) return false;
    rough_converged = std::abs(delta[0]) < 0.02 && std::abs(delta[4]) < 0.02;
  }
  // Near the solution the damping only slows the steps down: along the direction the band
  // determines least (the edge's offset at the vertex, extrapolated from a band a few pixels
  // away, against its slope) a damping of 1e-3 of the diagonal made the exact stage converge
  // linearly, ~5× per step, instead of in one. It stays where the rough stage did not converge.
  prev_cost = std::numeric_limits<double>::infinity();  // the exact model's costs from here
  if (rough_converged) lambda = 1e-9;
  // Undamped, the steps shrink quadratically: one below a tenth of a pixel's hundredth leaves a
  // next one far below the tolerance, which is not computed (it was a third of the fit's time).
  const double tolerance_c0 = 2e-4, tolerance_c1 = 2e-5;
  for (int it = 0; it < opt.max_iterations; ++it) {
    if (!step(exact_esf)) return false;
    f.rms = std::sqrt(cost / samples.size());
    f.pixels = static_cast<int>(samples.size());
    const double shrink = rough_converged ? 10.0 : 1.0;
    if (std::abs(delta[0]) < shrink * tolerance_c0 && std::abs(delta[1]) < shrink * tolerance_c1)
      break;
  }
  if (!(std::isfinite(f.c0) && std::isfinite(f.c1) && std::isfinite(f.c2))) {
    f.status = EdgeFitStatus::kNonFinite;
  } else {
    f.status = std::abs(f.hi - f.lo) >= opt.min_contrast ? EdgeFitStatus::kOk
                                                         : EdgeFitStatus::kLowContrast;
  }
  return f.ok();
}

// Intersection of the two fitted arm edges by Newton's method on the arm parameters.
bool Intersect(const ArmModel& a, const ArmModel& b, Eigen::Vector2d* point) {
  double sa = 0, sb = 0;
  for (int it = 0; it < 20; ++it) {
    const Eigen::Vector2d F = a.Point(sa) - b.Point(sb);
    Eigen::Matrix2d J;
    J.col(0) = a.Tangent(sa);
    J.col(1) = -b.Tangent(sb);
    if (std::abs(J.determinant()) < 1e-6) return false;  // parallel arms: no vertex
    const Eigen::Vector2d step = J.inverse() * F;
    sa -= step(0);
    sb -= step(1);
    if (step.norm() < 1e-10) break;
  }
  *point = a.Point(sa);
  return point->allFinite();
}

}  // namespace

QuadraticPeak FitQuadraticPeak3x3(const double r[3][3], double max_offset) {
  double s0 = 0, sx = 0, sy = 0, sxy = 0, sxx = 0, syy = 0;
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col) {
      const double x = col - 1, y = row - 1, v = r[row][col];
      s0 += v;
      sx += v * x;
      sy += v * y;
      sxy += v * x * y;
      sxx += v * x * x;
      syy += v * y * y;
    }
  }
  const double b = sx / 6, c = sy / 6, e = sxy / 4;
  const double d = sxx / 2 - s0 / 3, f = syy / 2 - s0 / 3;
  const double det = 4 * d * f - e * e;
  QuadraticPeak peak;
  if (!(d < 0) || !(det > 0)) return peak;  // not a maximum
  peak.offset = {(c * e - 2 * b * f) / det, (b * e - 2 * c * d) / det};
  peak.status = std::abs(peak.offset.x()) <= max_offset && std::abs(peak.offset.y()) <= max_offset
                    ? QuadraticPeakStatus::kOk
                    : QuadraticPeakStatus::kOffsetTooLarge;
  return peak;
}

QuadraticRefineResult RefineCornerQuadratic(const cv::Mat& image, const Eigen::Vector2d& corner_px,
                                            const QuadraticRefineOptions& options) {
  options.Validate();
  QuadraticRefineResult result;
  const int cx = static_cast<int>(std::lround(corner_px.x()));
  const int cy = static_cast<int>(std::lround(corner_px.y()));
  const int half = options.search_radius + options.block_size / 2 + 3;
  if (cx - half < 0 || cy - half < 0 || cx + half >= image.cols || cy + half >= image.rows) {
    result.status = QuadraticRefineStatus::kNearBorder;
    result.message = "corner too close to the image border";
    return result;
  }
  cv::Mat patch;
  image(cv::Rect(cx - half, cy - half, 2 * half + 1, 2 * half + 1)).convertTo(patch, CV_32F);
  cv::Mat response;
  cv::cornerMinEigenVal(patch, response, options.block_size, 3);
  int bx = half, by = half;
  float best = -1;
  for (int dy = -options.search_radius; dy <= options.search_radius; ++dy) {
    for (int dx = -options.search_radius; dx <= options.search_radius; ++dx) {
      const float v = response.at<float>(half + dy, half + dx);
      if (v > best) {
        best = v;
        bx = half + dx;
        by = half + dy;
      }
    }
  }
  double r[3][3];
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) r[row][col] = response.at<float>(by + row - 1, bx + col - 1);
  const QuadraticPeak peak = FitQuadraticPeak3x3(r);
  result.position = Eigen::Vector2d(cx - half + bx, cy - half + by);
  if (peak.ok()) result.position += peak.offset;  // else: the paper keeps the integer position
  result.status = QuadraticRefineStatus::kOk;
  return result;
}

double EdgeFitArmStart(const EdgeIntersectionOptions& options, const Eigen::Vector2d& dir_a,
                       const Eigen::Vector2d& dir_b) {
  const Eigen::Vector2d a = dir_a.normalized(), b = dir_b.normalized();
  const double cos_phi = a.dot(b);
  const double sin_phi = std::max(std::abs(a.x() * b.y() - a.y() * b.x()), 1e-3);
  return std::max(
      options.arm_start_px,
      (options.blur_support_px + options.band_half_width_px * std::max(0.0, cos_phi)) / sin_phi);
}

EdgeIntersectionResult RefineCornerByEdgeIntersection(const cv::Mat& image,
                                                      const Eigen::Vector2d& corner_px,
                                                      const CornerArm& arm_a,
                                                      const CornerArm& arm_b,
                                                      const EdgeIntersectionOptions& options) {
  options.Validate();
  EdgeIntersectionResult result;
  if (image.type() != CV_8UC1 && image.type() != CV_16UC1) {
    result.status = EdgeIntersectionStatus::kBadImageType;
    result.message = "image must be CV_8UC1 or CV_16UC1";
    return result;
  }
  ArmModel arms[2];
  const CornerArm* specs[2] = {&arm_a, &arm_b};
  for (int k = 0; k < 2; ++k) {
    ArmModel& m = arms[k];
    m.origin = corner_px;
    m.t = specs[k]->direction.normalized();
    m.n = Perp(m.t);
    m.fixed_c2 = std::isfinite(specs[k]->curvature);
    m.fixed_c1 = specs[k]->known_direction;
    m.fit.c2 = m.fixed_c2 ? 0.5 * specs[k]->curvature : 0.0;
  }
  // Start far enough along each arm that the band does not reach the other arm's edge.
  const double sin_angle = std::abs(arms[0].t.x() * arms[1].t.y() - arms[0].t.y() * arms[1].t.x());
  if (sin_angle < 0.2) {
    result.status = EdgeIntersectionStatus::kParallelArms;
    result.message = "arms nearly parallel: no well-defined vertex";
    return result;
  }
  const double s0 = EdgeFitArmStart(options, arms[0].t, arms[1].t);
  for (int k = 0; k < 2; ++k) {
    arms[k].s0 = s0;
    arms[k].s1 = specs[k]->length_px;
    // An arm whose direction is known needs only enough pixels to place it.
    const double min_length =
        specs[k]->known_direction ? options.min_known_direction_arm_px : options.min_arm_length_px;
    if (arms[k].s1 - arms[k].s0 < min_length) {
      result.status = EdgeIntersectionStatus::kArmTooShort;
      result.message = "arm too short for an edge fit";
      return result;
    }
  }
  Eigen::Vector2d vertex = corner_px;
  double half_width[2] = {options.band_half_width_px, options.band_half_width_px};
  // Re-centres each arm frame on the vertex along its fitted tangent, so that the next band
  // follows the fitted edge and s is measured from the vertex again.
  auto recentre = [&]() {
    for (int k = 0; k < 2; ++k) {
      ArmModel& m = arms[k];
      const Eigen::Vector2d d = vertex - m.origin;
      const double sv = d.dot(m.t);
      const Eigen::Vector2d t_new = m.Tangent(sv).normalized();
      const double curvature = 2 * m.fit.c2 / std::pow(1 + m.Slope(sv) * m.Slope(sv), 1.5);
      m.origin = vertex;
      m.t = t_new;
      m.n = Perp(t_new);
      m.fit.c0 = 0;
      m.fit.c1 = 0;
      m.fit.c2 = m.fixed_c2 ? 0.5 * specs[k]->curvature : 0.5 * curvature;
    }
  };
  // Intersects the fitted arms into `vertex`; false (with the result's status) when they do not
  // meet or the vertex left the pixel corner.
  auto place_vertex = [&]() {
    if (!Intersect(arms[0], arms[1], &vertex)) {
      result.status = EdgeIntersectionStatus::kNoIntersection;
      result.message = "fitted arms do not intersect";
      return false;
    }
    if ((vertex - corner_px).norm() > options.max_shift_px) {
      result.status = EdgeIntersectionStatus::kMovedTooFar;
      result.message = "vertex moved too far from the pixel corner";
      return false;
    }
    return true;
  };
  for (int round = 0; round <= options.refits; ++round) {
    for (int k = 0; k < 2; ++k) {
      const std::vector<Sample> band = CollectBand(image, arms[k], half_width[k]);
      if (!FitArm(band, &arms[k], options)) {
        result.status = EdgeIntersectionStatus::kEdgeFitFailed;
        result.message = "edge fit failed on arm " + std::string(k == 0 ? "a" : "b") + " (" +
                         std::to_string(band.size()) + " pixels)";
        return result;
      }
    }
    if (!place_vertex()) return result;
    if (round == options.refits) break;
    recentre();
  }
  // The blur each arm measured sizes its own band and the other arm's start: a band narrower
  // than the edge's spread (a smear's ramp across it is L·|cos| wide) holds no plateau, and the
  // fit then follows the band's start instead of the edge; a start inside the other edge's
  // reach pulls the line towards the rounded vertex.
  for (int round = 0; options.blur_sigmas > 0 && round < options.max_blur_refits; ++round) {
    double need_half[2], need_start[2];
    bool grow = false;
    for (int k = 0; k < 2; ++k) {
      need_half[k] =
          std::max(options.band_half_width_px, options.blur_sigmas * arms[k].fit.width + 0.5);
      grow |= std::abs(need_half[k] - half_width[k]) > options.blur_refit_margin_px;
    }
    for (int k = 0; k < 2; ++k) {
      EdgeIntersectionOptions o = options;
      o.band_half_width_px = need_half[k];
      o.blur_support_px =
          std::max(options.blur_support_px, options.blur_sigmas * arms[1 - k].fit.width + 0.5);
      const double start = EdgeFitArmStart(o, arms[k].t, arms[1 - k].t);
      // A start that leaves the arm less than half its usable length is not taken (a short tip
      // land under blur wide for it keeps its pixels; the median blur decides elsewhere).
      const double usable = specs[k]->length_px - s0;
      need_start[k] = start - s0 <= 0.5 * usable ? std::max(s0, start) : s0;
      grow |= std::abs(need_start[k] - arms[k].s0) > options.blur_refit_margin_px;
    }
    if (!grow) break;
    recentre();
    for (int k = 0; k < 2; ++k) {
      half_width[k] = need_half[k];
      arms[k].s0 = need_start[k];
      const std::vector<Sample> band = CollectBand(image, arms[k], half_width[k]);
      if (!FitArm(band, &arms[k], options)) {
        result.status = EdgeIntersectionStatus::kEdgeFitFailed;
        result.message = "edge fit failed on arm " + std::string(k == 0 ? "a" : "b") +
                         " with the band sized from its blur (" + std::to_string(band.size()) +
                         " pixels)";
        return result;
      }
    }
    if (!place_vertex()) return result;
  }
  result.status = EdgeIntersectionStatus::kOk;
  result.position = vertex;
  result.arm_a = arms[0].fit;
  result.arm_b = arms[1].fit;
  return result;
}

void QuadraticRefineOptions::Validate() const {
  const OptionChecks check("quadratic refinement options");
  check.IntWithin(block_size, 3, 31, "block_size");
  check.Require(block_size % 2 == 1, "block_size must be odd");
  check.IntWithin(search_radius, 0, 32, "search_radius");
}

void EdgeIntersectionOptions::Validate() const {
  const OptionChecks check("edge intersection options");
  check.NonNegative(blur_support_px, "blur_support_px");
  check.NonNegative(arm_start_px, "arm_start_px");
  check.Positive(band_half_width_px, "band_half_width_px");
  check.AtLeast(max_iterations, 1, "max_iterations");
  check.AtLeast(refits, 0, "refits");
  check.NonNegative(min_contrast, "min_contrast");
  check.AtLeast(min_pixels, 6, "min_pixels");
  check.NonNegative(min_arm_length_px, "min_arm_length_px");
  check.NonNegative(min_known_direction_arm_px, "min_known_direction_arm_px");
  check.Positive(max_shift_px, "max_shift_px");
  check.NonNegative(blur_sigmas, "blur_sigmas (0 = fixed bands)");
  check.NonNegative(blur_refit_margin_px, "blur_refit_margin_px");
  check.AtLeast(max_blur_refits, 0, "max_blur_refits");
}

}  // namespace circlemetry
