#include "circlemetry/metrology/circle_pose.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <sstream>

#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/option_checks.h"
#include "pose_internal.h"

namespace circlemetry {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kRadToDeg;
}

// Two unit vectors spanning the plane perpendicular to n.
void PlaneBasis(const Eigen::Vector3d& n, Eigen::Vector3d* e1, Eigen::Vector3d* e2) {
  const Eigen::Vector3d helper =
      std::abs(n.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  *e1 = n.cross(helper).normalized();
  *e2 = n.cross(*e1);
}

CirclePoseResult Failure(CirclePoseStatus status, const std::string& message) {
  CirclePoseResult r;
  r.status = status;
  r.message = message;
  return r;
}

}  // namespace

std::string ToString(CirclePoseStatus s) { return EnumName(s); }

CirclePoseResult CirclePoseFromConic(const Conic& Q_ideal_px, const Eigen::Matrix3d& K,
                                     double radius_mm, const CirclePoseOptions& options) {
  options.Validate();
  internal::ValidateK(K, "circle pose");
  internal::ValidateRadius(radius_mm, "circle pose");
  if (!Q_ideal_px.allFinite()) {
    return Failure(CirclePoseStatus::kNonFinite, "conic has NaN or Inf entries");
  }
  const Conic Qs = 0.5 * (Q_ideal_px + Q_ideal_px.transpose());
  const double scale = Qs.norm();
  if (!(scale > 0.0)) return Failure(CirclePoseStatus::kNotAnEllipse, "conic is zero");
  const Conic Qp = Qs / scale;
  // Ellipse test: the quadratic part must be definite. Its eigenvalues are compared with each
  // other, not with the whole conic: for a pixel conic the quadratic part is ~1/a² of the
  // constant term (1e-7 for a 3300 px gear ellipse), so any absolute threshold on the normalised
  // conic depends on the ellipse's size in pixels. The ratio is (b/a)², free of units and size.
  {
    const double p = Qp(0, 0), q = Qp(1, 1), r = Qp(0, 1);
    const double mean = 0.5 * (p + q), radius = std::hypot(0.5 * (p - q), r);
    const double mu_small = mean - std::copysign(radius, mean);  // eigenvalue nearer to zero
    const double mu_large = mean + std::copysign(radius, mean);
    // mu_small / mu_large ≤ 0: not definite; below (1e-6)²: a parabola within rounding.
    if (!(mu_large != 0.0) || !(mu_small / mu_large > 1e-12)) {
      return Failure(
          CirclePoseStatus::kNotAnEllipse,
          "conic is not an ellipse (quadratic part not definite: hyperbola or parabola)");
    }
  }

  // Cone in normalised camera coordinates, scaled to det = −1 (docs/algorithms.md#closed-form,
  // step 1).
  Eigen::Matrix3d Qn = K.transpose() * Qp * K;
  Qn /= Qn.norm();
  double det = Qn.determinant();
  if (det > 0.0) {
    Qn = -Qn;
    det = -det;
  }
  if (!(det < 0.0)) return Failure(CirclePoseStatus::kBadCone, "conic is degenerate (det = 0)");
  Qn /= std::cbrt(-det);

  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(Qn);
  const double lam3 = eig.eigenvalues()(0), lam1 = eig.eigenvalues()(1),
               lam2 = eig.eigenvalues()(2);
  if (!(lam1 > 0.0) || !(lam3 < 0.0)) {
    return Failure(CirclePoseStatus::kBadCone,
                   "back-projected cone does not have signature (+, +, -): the conic is imaginary");
  }
  const Eigen::Vector3d u3 = eig.eigenvectors().col(0), u2 = eig.eigenvectors().col(2);

  CirclePoseResult result;
  result.status = CirclePoseStatus::kOk;
  result.plane_distance_mm = std::pow(lam1, 1.5) * radius_mm;
  const double a = std::sqrt(std::max(0.0, lam2 - lam1));
  const double b = std::sqrt(lam1 - lam3);
  const Eigen::Matrix3d Qn_inv = Qn.inverse();
  for (int k = 0; k < 2; ++k) {
    Eigen::Vector3d n = (a * u2 + (k == 0 ? b : -b) * u3).normalized();
    Eigen::Vector3d m = Qn_inv * n;  // direction of the centre: pole of the vanishing line n
    if (m.z() < 0.0) m = -m;
    if (n.dot(m) < 0.0) n = -n;  // away from the camera: n·X = h > 0 on the plane
    CirclePose& c = result.candidates[k];
    c.normal = n;
    c.center_mm = result.plane_distance_mm * m / n.dot(m);
    const Eigen::Vector3d p = K * c.center_mm;
    c.center_px = p.head<2>() / p.z();
  }
  result.normal_separation_deg = AngleDeg(result.candidates[0].normal, result.candidates[1].normal);
  result.fronto_parallel = result.normal_separation_deg < options.merged_separation_deg;
  return result;
}

Conic ImageOfCircle3d(const Eigen::Matrix3d& K, const Eigen::Vector3d& center_mm,
                      const Eigen::Vector3d& normal, double radius_mm) {
  internal::ValidateK(K, "image of circle");
  internal::ValidateRadius(radius_mm, "image of circle");
  Eigen::Vector3d e1, e2;
  PlaneBasis(normal.normalized(), &e1, &e2);
  Eigen::Matrix3d H;
  H << e1, e2, center_mm;
  H = K * H;
  const Eigen::Matrix3d Hi = H.inverse();
  const Eigen::Vector3d c(1.0, 1.0, -radius_mm * radius_mm);
  Conic Q = Hi.transpose() * c.asDiagonal() * Hi;
  return Q / Q.norm();
}

std::vector<Eigen::Vector2d> SampleCircle3dImage(const Eigen::Matrix3d& K,
                                                 const Eigen::Vector3d& center_mm,
                                                 const Eigen::Vector3d& normal, double radius_mm,
                                                 int n) {
  Eigen::Vector3d e1, e2;
  PlaneBasis(normal.normalized(), &e1, &e2);
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(std::max(n, 0));
  for (int i = 0; i < n; ++i) {
    const double t = 2.0 * M_PI * i / n;
    const Eigen::Vector3d X = center_mm + radius_mm * (std::cos(t) * e1 + std::sin(t) * e2);
    if (!(X.z() > 0.0))
      throw InputError("sample circle image: part of the circle is behind the camera");
    const Eigen::Vector3d p = K * X;
    pts.emplace_back(p.head<2>() / p.z());
  }
  return pts;
}

// --- Disambiguation ---------------------------------------------------------------------------

namespace {

// Fills index/ambiguous from the costs: the lower wins unless `separated` is false.
void Decide(bool separated, CandidateChoice* c) {
  c->ambiguous = !separated;
  c->index = separated ? (c->cost[0] <= c->cost[1] ? 0 : 1) : -1;
}

bool MergedChoice(const CirclePoseResult& pose, const std::string& cue, CandidateChoice* c) {
  c->cue = cue;
  if (!pose.ok()) {
    c->reason = "no pose: " + pose.message;
    return true;
  }
  if (pose.fronto_parallel) {
    c->index = 0;
    c->ambiguous = false;
    c->cue = "merged";
    c->reason = "fronto-parallel: the two candidates coincide";
    return true;
  }
  return false;
}

std::string FormatCosts(const CandidateChoice& c, const char* unit) {
  std::ostringstream s;
  s.precision(4);
  s << "costs " << c.cost[0] << " / " << c.cost[1] << ' ' << unit;
  return s.str();
}

}  // namespace

CandidateChoice ChooseByPriorNormal(const CirclePoseResult& pose,
                                    const Eigen::Vector3d& prior_normal, double min_margin_deg) {
  CandidateChoice c;
  if (!prior_normal.allFinite() || !(prior_normal.norm() > 0.0)) {
    throw InputError("prior normal must be a finite non-zero vector");
  }
  if (MergedChoice(pose, "prior_normal", &c)) return c;
  const Eigen::Vector3d p = prior_normal.normalized();
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d& n = pose.candidates[k].normal;
    c.cost[k] = AngleDeg(n, n.dot(p) >= 0.0 ? p : Eigen::Vector3d(-p));
  }
  Decide(std::abs(c.cost[0] - c.cost[1]) >= min_margin_deg, &c);
  c.reason = FormatCosts(c, "deg from the prior") +
             (c.ambiguous ? ": the prior does not separate the candidates" : "");
  return c;
}

CandidateChoice ChooseByConcentricCircle(const CirclePoseResult& pose, const Eigen::Matrix3d& K,
                                         const ConcentricCircleCue& cue,
                                         const ConcentricChoiceOptions& options) {
  options.Validate();
  internal::ValidateRadius(cue.radius_mm, "concentric circle cue");
  if (!cue.conic_ideal_px.allFinite() || !std::isfinite(cue.axial_offset_mm)) {
    throw InputError("concentric circle cue: conic and axial offset must be finite");
  }
  CandidateChoice c;
  if (MergedChoice(pose, "concentric_circle", &c)) return c;
  const Conic Q2 = cue.conic_ideal_px / cue.conic_ideal_px.norm();
  constexpr int kSamples = 72;
  for (int k = 0; k < 2; ++k) {
    const CirclePose& p = pose.candidates[k];
    const Eigen::Vector3d center2 = p.center_mm + cue.axial_offset_mm * p.normal;
    double ss = 0.0;
    for (const auto& x : SampleCircle3dImage(K, center2, p.normal, cue.radius_mm, kSamples)) {
      const double d = internal::SampsonDistancePx(Q2, x);
      ss += d * d;
    }
    c.cost[k] = std::sqrt(ss / kSamples);
  }
  const double lo = std::min(c.cost[0], c.cost[1]), hi = std::max(c.cost[0], c.cost[1]);
  Decide(hi >= options.min_cost_ratio * lo && hi - lo >= options.min_cost_gap_px, &c);
  c.reason = FormatCosts(c, "px RMS between predicted and measured second circle") +
             (c.ambiguous ? ": both candidates explain the second circle" : "");
  return c;
}

bool BossHidesPoint(const CirclePose& pose, double boss_radius_mm, double boss_height_mm,
                    const Eigen::Vector3d& P) {
  if (!(boss_radius_mm > 0.0) || !(boss_height_mm > 0.0)) return false;
  const Eigen::Vector3d& n = pose.normal;
  const Eigen::Vector3d& C = pose.center_mm;
  // Line of sight X(t) = (1 − t) P, t ∈ [0, 1] from the point to the camera centre. Height above
  // the face towards the camera: a(t) = −(X − C)·n, linear in t.
  const double a0 = -(P - C).dot(n), a1 = P.dot(n);  // a(t) = a0 + t a1
  double t_lo = 0.0, t_hi = 1.0;
  if (std::abs(a1) < 1e-15) {
    if (a0 < 0.0 || a0 > boss_height_mm) return false;
  } else {
    double ta = (0.0 - a0) / a1, tb = (boss_height_mm - a0) / a1;
    if (ta > tb) std::swap(ta, tb);
    t_lo = std::max(t_lo, ta);
    t_hi = std::min(t_hi, tb);
  }
  if (t_lo > t_hi) return false;
  // Distance from the axis: |A − t B| with A, B the components of P − C and P across the axis.
  const Eigen::Vector3d A = (P - C) - (P - C).dot(n) * n;
  const Eigen::Vector3d B = P - P.dot(n) * n;
  const double qa = B.squaredNorm(), qb = -2.0 * A.dot(B),
               qc = A.squaredNorm() - boss_radius_mm * boss_radius_mm;
  auto inside = [&](double t) { return (qa * t + qb) * t + qc <= 0.0; };
  if (inside(t_lo) || inside(t_hi)) return true;
  if (qa > 0.0) {
    const double t_min = -qb / (2.0 * qa);  // closest approach to the axis
    if (t_min > t_lo && t_min < t_hi && inside(t_min)) return true;
  }
  return false;
}

CandidateChoice ChooseByBossOcclusion(const CirclePoseResult& pose, const Eigen::Matrix3d& K,
                                      const BossOcclusionCue& cue) {
  if (cue.rim_points_ideal_px.size() != cue.visible.size()) {
    throw InputError("boss occlusion cue: rim_points and visible differ in length");
  }
  if (!(cue.boss_radius_mm > 0.0) || !(cue.boss_height_mm > 0.0)) {
    throw InputError("boss occlusion cue: boss radius and height must be positive");
  }
  internal::ValidateK(K, "boss occlusion cue");
  CandidateChoice c;
  if (MergedChoice(pose, "boss_occlusion", &c)) return c;
  const Eigen::Matrix3d K_inv = K.inverse();
  int hidden = 0;
  for (size_t i = 0; i < cue.visible.size(); ++i) hidden += cue.visible[i] ? 0 : 1;
  for (int k = 0; k < 2; ++k) {
    const CirclePose& p = pose.candidates[k];
    const double h = p.normal.dot(p.center_mm);
    int mismatches = 0;
    for (size_t i = 0; i < cue.rim_points_ideal_px.size(); ++i) {
      const Eigen::Vector3d d = K_inv * cue.rim_points_ideal_px[i].homogeneous();
      const double dn = d.dot(p.normal);
      // A ray that misses the plane cannot be a rim point of this candidate: count it against it.
      if (!(dn > 0.0)) {
        ++mismatches;
        continue;
      }
      Eigen::Vector3d X = d * (h / dn);
      // Put the point exactly on the rim so the test does not depend on the point's radial noise.
      const Eigen::Vector3d radial = X - p.center_mm;
      if (cue.rim_radius_mm > 0.0 && radial.norm() > 0.0) {
        X = p.center_mm + radial.normalized() * cue.rim_radius_mm;
      }
      const bool predicted_visible = !BossHidesPoint(p, cue.boss_radius_mm, cue.boss_height_mm, X);
      mismatches += predicted_visible == cue.visible[i] ? 0 : 1;
    }
    c.cost[k] = mismatches;
  }
  Decide(c.cost[0] != c.cost[1], &c);
  c.reason = FormatCosts(c, "visibility disagreements") + " (" + std::to_string(hidden) + " of " +
             std::to_string(cue.visible.size()) + " points hidden)" +
             (c.ambiguous ? ": visibility does not separate the candidates" : "");
  return c;
}

// --- Uncertainty -------------------------------------------------------------------------------

namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Pose vector of one candidate: centre (3), normal (3), centre pixel (2).
Eigen::Matrix<double, 8, 1> PoseVector(const CirclePose& p) {
  Eigen::Matrix<double, 8, 1> v;
  v << p.center_mm, p.normal, p.center_px;
  return v;
}

// The conic in a frame where the points are centred with unit RMS radius, x = T x', as the unit
// vector θ = (Q00, Q01, Q11, Q02, Q12, Q22) with Q'(x') = ξ(x')·θ, ξ = (x², 2xy, y², 2x, 2y, 1).
struct NormalisedConic {
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity();  // pixel = T · normalised
  Vector6d theta = Vector6d::Zero();
  Matrix6d covariance = Matrix6d::Zero();  // first-order V[θ], orthogonal to θ
};

Vector6d Xi(const Eigen::Vector2d& x) {
  Vector6d xi;
  xi << x.x() * x.x(), 2 * x.x() * x.y(), x.y() * x.y(), 2 * x.x(), 2 * x.y(), 1.0;
  return xi;
}

Conic ConicFromTheta(const Vector6d& t, const Eigen::Matrix3d& T) {
  Conic Qn;
  Qn << t(0), t(1), t(3), t(1), t(2), t(4), t(3), t(4), t(5);
  const Eigen::Matrix3d Ti = T.inverse();
  return Ti.transpose() * Qn * Ti;
}

// First-order covariance of the algebraic conic estimate (LS, Taubin and HyperLS share it; they
// differ at second order, docs/algorithms.md#first-order-covariance-of-a-fitted-conic). With
// M = (1/N) Σ ξξᵀ and the measured conic θ (ξ·θ = 0 at the truth), a point error Δp moves M by ΔM
// and θ by Δθ = −M₅⁻ ΔM θ, and ΔM θ = (1/N) Σ ξ (∇Q·Δp). Isotropic σ per coordinate gives
//   V[θ] = σ² / N² · M₅⁻ (Σ ‖∇Q(p)‖² ξξᵀ) M₅⁻,
// M₅⁻ the pseudo-inverse of M on the complement of θ — one pass over the points.
bool FirstOrderConicCovariance(const std::vector<Eigen::Vector2d>& points, const Conic& Q_px,
                               double sigma_px, NormalisedConic* out) {
  const int n = static_cast<int>(points.size());
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const auto& p : points) centroid += p;
  centroid /= n;
  double ss = 0.0;
  for (const auto& p : points) ss += (p - centroid).squaredNorm();
  const double s = std::sqrt(ss / n);
  if (!(s > 0.0)) return false;
  out->T << s, 0, centroid.x(), 0, s, centroid.y(), 0, 0, 1;
  const Conic Qn = out->T.transpose() * Q_px * out->T;
  Vector6d theta;
  theta << Qn(0, 0), Qn(0, 1), Qn(1, 1), Qn(0, 2), Qn(1, 2), Qn(2, 2);
  theta.normalize();
  if (!theta.allFinite()) return false;
  out->theta = theta;
  Matrix6d M = Matrix6d::Zero(), W = Matrix6d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector2d x = (p - centroid) / s;
    const Vector6d xi = Xi(x);
    const Eigen::Vector2d grad(2 * (theta(0) * x.x() + theta(1) * x.y() + theta(3)),
                               2 * (theta(1) * x.x() + theta(2) * x.y() + theta(4)));
    M.noalias() += xi * xi.transpose();
    W.noalias() += grad.squaredNorm() * xi * xi.transpose();
  }
  M /= n;
  const Matrix6d P = Matrix6d::Identity() - theta * theta.transpose();
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(P * M * P);
  // θ spans the null space of P M P; the other five eigenvalues are M's on the complement.
  const Vector6d lambda = eig.eigenvalues();
  if (!(lambda(1) > 1e-12 * lambda(5))) return false;  // points do not determine the conic
  Matrix6d M5_inv = Matrix6d::Zero();
  for (int i = 1; i < 6; ++i)
    M5_inv.noalias() +=
        eig.eigenvectors().col(i) * eig.eigenvectors().col(i).transpose() / lambda(i);
  const double sigma_n = sigma_px / s;
  out->covariance = sigma_n * sigma_n / (static_cast<double>(n) * n) * M5_inv * W * M5_inv;
  return out->covariance.allFinite();
}

}  // namespace

CirclePoseEstimate EstimateCirclePose(const std::vector<Eigen::Vector2d>& points_ideal_px,
                                      const Eigen::Matrix3d& K, double radius_mm, double sigma_px,
                                      const CirclePoseOptions& options) {
  options.Validate();
  internal::ValidateK(K, "circle pose estimate");
  internal::ValidateRadius(radius_mm, "circle pose estimate");
  const int n = static_cast<int>(points_ideal_px.size());
  if (n < 6) {
    throw InputError(
        "circle pose estimate: need at least 6 points (5 for the conic + 1 for the "
        "noise level), got " +
        std::to_string(n));
  }
  CirclePoseEstimate est;
  est.num_points = n;
  const EllipseFitResult fit = FitEllipse(points_ideal_px);
  if (!fit.ok()) {
    est.pose.status = CirclePoseStatus::kNotAnEllipse;
    est.pose.message = "ellipse fit failed: " + ToString(fit.status) + " " + fit.message;
    return est;
  }
  est.fit_rms_px = fit.rms_residual_px;
  est.pose = CirclePoseFromConic(fit.conic, K, radius_mm, options);
  if (!est.pose.ok()) return est;
  if (sigma_px > 0.0) {
    est.sigma_px = sigma_px;
  } else {
    est.sigma_px = fit.rms_residual_px * std::sqrt(static_cast<double>(n) / (n - 5));
    est.sigma_estimated = true;
  }

  // Points → conic: the analytic first-order covariance (one pass). Conic → pose: central
  // differences of the closed-form pose in the six conic parameters (12 evaluations of a 3×3
  // eigenproblem), matched to the nominal candidates by normal since the eigen-solver's candidate
  // order may flip.
  NormalisedConic nc;
  if (!FirstOrderConicCovariance(points_ideal_px, fit.conic, est.sigma_px, &nc)) {
    est.pose.status = CirclePoseStatus::kNotAnEllipse;
    est.pose.message = "covariance: the points do not determine the conic (degenerate layout)";
    return est;
  }
  const std::array<CirclePose, 2> nominal = est.pose.candidates;
  auto pose_of = [&](const Vector6d& theta, Eigen::Matrix<double, 16, 1>* out) {
    const CirclePoseResult r =
        CirclePoseFromConic(ConicFromTheta(theta, nc.T), K, radius_mm, options);
    if (!r.ok()) return false;
    const bool swap = std::abs(r.candidates[0].normal.dot(nominal[1].normal)) +
                          std::abs(r.candidates[1].normal.dot(nominal[0].normal)) >
                      std::abs(r.candidates[0].normal.dot(nominal[0].normal)) +
                          std::abs(r.candidates[1].normal.dot(nominal[1].normal));
    out->head<8>() = PoseVector(r.candidates[swap ? 1 : 0]);
    out->tail<8>() = PoseVector(r.candidates[swap ? 0 : 1]);
    return true;
  };
  // θ has unit norm: a step of 1e-7 is far below its noise and far above rounding.
  constexpr double kStep = 1e-7;
  Eigen::Matrix<double, 16, 6> J;
  for (int i = 0; i < 6; ++i) {
    Eigen::Matrix<double, 16, 1> plus, minus;
    Vector6d d = Vector6d::Zero();
    d(i) = kStep;
    if (!pose_of(nc.theta + d, &plus) || !pose_of(nc.theta - d, &minus)) {
      est.pose.status = CirclePoseStatus::kNotAnEllipse;
      est.pose.message =
          "covariance: the pose fails under a tiny change of the conic "
          "(conic on the edge of degeneracy)";
      return est;
    }
    J.col(i) = (plus - minus) / (2 * kStep);
  }
  const Eigen::Matrix<double, 16, 16> S = J * nc.covariance * J.transpose();
  for (int k = 0; k < 2; ++k) {
    CirclePoseCovariance& c = est.covariance[k];
    c.center_cov_mm2 = S.block<3, 3>(8 * k, 8 * k);
    c.normal_cov = S.block<3, 3>(8 * k + 3, 8 * k + 3);
    c.center_px_cov = S.block<2, 2>(8 * k + 6, 8 * k + 6);
  }
  return est;
}

void CirclePoseOptions::Validate() const {
  OptionChecks("circle pose options").NonNegative(merged_separation_deg, "merged_separation_deg");
}

void ConcentricChoiceOptions::Validate() const {
  const OptionChecks check("concentric choice options");
  check.Within(min_cost_ratio, 1.0, 1e9, "min_cost_ratio");
  check.NonNegative(min_cost_gap_px, "min_cost_gap_px");
}

}  // namespace circlemetry
