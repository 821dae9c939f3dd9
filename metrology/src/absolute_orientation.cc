#include "circlemetry/metrology/absolute_orientation.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <sstream>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/option_checks.h"
#include "pose_internal.h"

namespace circlemetry {

RigidTransform RigidTransform::Inverse() const {
  RigidTransform inv;
  inv.R = R.transpose();
  inv.t = -(inv.R * t);
  return inv;
}

RigidTransform RigidTransform::operator*(const RigidTransform& other) const {
  RigidTransform c;
  c.R = R * other.R;
  c.t = R * other.t + t;
  return c;
}

Eigen::Vector3d RigidTransform::rvec() const {
  double aa[3];
  const Eigen::Matrix3d Rc = R;  // ceres reads column-major, matching Eigen's default
  ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(Rc.data()), aa);
  return {aa[0], aa[1], aa[2]};
}

RigidTransform RigidTransform::FromRvecT(const Eigen::Vector3d& rvec, const Eigen::Vector3d& t) {
  RigidTransform T;
  ceres::AngleAxisToRotationMatrix(rvec.data(), ceres::ColumnMajorAdapter3x3(T.R.data()));
  T.t = t;
  return T;
}

namespace {

void CheckPoints(const std::vector<Eigen::Vector3d>& pts, const std::string& what) {
  for (size_t i = 0; i < pts.size(); ++i) {
    if (!pts[i].allFinite()) {
      throw InputError(what + ": point " + std::to_string(i) + " is not finite");
    }
  }
}

// Ratio of the second to the first singular value of the centred points: 0 for collinear points.
double Spread(const std::vector<Eigen::Vector3d>& pts) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= static_cast<double>(pts.size());
  Eigen::MatrixXd A(pts.size(), 3);
  for (size_t i = 0; i < pts.size(); ++i) A.row(i) = (pts[i] - mean).transpose();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A);
  const Eigen::Vector3d s = svd.singularValues();
  return s(0) > 0.0 ? s(1) / s(0) : 0.0;
}

constexpr double kMinSpread = 1e-6;

struct PointPairCost {
  PointPairCost(const Eigen::Vector3d& from, const Eigen::Vector3d& to, const Eigen::Matrix3d& L)
      : from_(from), to_(to), L_(L) {}
  template <typename T>
  bool operator()(const T* rvec, const T* t, T* residual) const {
    const T p[3] = {T(from_.x()), T(from_.y()), T(from_.z())};
    T q[3];
    ceres::AngleAxisRotatePoint(rvec, p, q);
    T d[3];
    for (int i = 0; i < 3; ++i) d[i] = q[i] + t[i] - T(to_[i]);
    for (int i = 0; i < 3; ++i)
      residual[i] = T(L_(i, 0)) * d[0] + T(L_(i, 1)) * d[1] + T(L_(i, 2)) * d[2];
    return true;
  }
  Eigen::Vector3d from_, to_;
  Eigen::Matrix3d L_;
};

struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector3d& X, const Eigen::Vector2d& u, const Eigen::Matrix3d& K)
      : X_(X), u_(u), K_(K) {}
  template <typename T>
  bool operator()(const T* rvec, const T* t, T* residual) const {
    const T p[3] = {T(X_.x()), T(X_.y()), T(X_.z())};
    T q[3];
    ceres::AngleAxisRotatePoint(rvec, p, q);
    for (int i = 0; i < 3; ++i) q[i] += t[i];
    const T x = q[0] / q[2], y = q[1] / q[2];
    residual[0] = T(K_(0, 0)) * x + T(K_(0, 1)) * y + T(K_(0, 2)) - T(u_.x());
    residual[1] = T(K_(1, 1)) * y + T(K_(1, 2)) - T(u_.y());
    return true;
  }
  Eigen::Vector3d X_;
  Eigen::Vector2d u_;
  Eigen::Matrix3d K_;
};

// Covariance of (rvec, t) of a solved problem, scaled by `scale`.
bool PoseCovariance(ceres::Problem* problem, double* rvec, double* t, double scale,
                    Eigen::Matrix<double, 6, 6>* cov, std::string* message) {
  ceres::Covariance::Options options;
  ceres::Covariance covariance(options);
  std::vector<const double*> blocks = {rvec, t};
  if (!covariance.Compute(blocks, problem)) {
    *message += "; covariance: the problem is rank deficient";
    return false;
  }
  Eigen::Matrix<double, 6, 6, Eigen::RowMajor> c;
  covariance.GetCovarianceMatrixInTangentSpace(blocks, c.data());
  *cov = scale * c;
  return true;
}

}  // namespace

RigidTransform SolveAbsoluteOrientation(const std::vector<Eigen::Vector3d>& from,
                                        const std::vector<Eigen::Vector3d>& to) {
  if (from.size() != to.size()) {
    throw InputError("absolute orientation: " + std::to_string(from.size()) +
                     " source points but " + std::to_string(to.size()) + " target points");
  }
  if (from.size() < 3) {
    throw InputError("absolute orientation: need at least 3 point pairs, got " +
                     std::to_string(from.size()));
  }
  CheckPoints(from, "absolute orientation (source)");
  CheckPoints(to, "absolute orientation (target)");
  if (Spread(from) < kMinSpread || Spread(to) < kMinSpread) {
    throw InputError(
        "absolute orientation: the points are collinear, so the rotation about their "
        "line is undetermined; use at least 3 non-collinear points");
  }
  const double n = static_cast<double>(from.size());
  Eigen::Vector3d mf = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) {
    mf += from[i];
    mt += to[i];
  }
  mf /= n;
  mt /= n;
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < from.size(); ++i) S += (to[i] - mt) * (from[i] - mf).transpose();
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(S, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  // A reflection fits better only for noisy (near-)planar data; a rotation is what we need.
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0) D(2, 2) = -1.0;
  RigidTransform T;
  T.R = svd.matrixU() * D * svd.matrixV().transpose();
  T.t = mt - T.R * mf;
  return T;
}

AbsoluteOrientationSummary FitAbsoluteOrientation(const std::vector<Eigen::Vector3d>& from,
                                                  const std::vector<Eigen::Vector3d>& to,
                                                  const AbsoluteOrientationOptions& options) {
  options.Validate();
  const RigidTransform initial = SolveAbsoluteOrientation(from, to);
  const size_t n = from.size();
  const bool weighted = !options.from_covariance.empty() || !options.to_covariance.empty();
  if (!options.from_covariance.empty() && options.from_covariance.size() != n) {
    throw InputError("absolute orientation: from_covariance has the wrong length");
  }
  if (!options.to_covariance.empty() && options.to_covariance.size() != n) {
    throw InputError("absolute orientation: to_covariance has the wrong length");
  }
  Eigen::Vector3d rvec = initial.rvec(), t = initial.t;
  ceres::Problem problem;
  for (size_t i = 0; i < n; ++i) {
    Eigen::Matrix3d L = Eigen::Matrix3d::Identity();
    if (weighted) {
      Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
      if (!options.from_covariance.empty()) {
        S += initial.R * options.from_covariance[i] * initial.R.transpose();
      }
      if (!options.to_covariance.empty()) S += options.to_covariance[i];
      const Eigen::LLT<Eigen::Matrix3d> llt(S);
      if (llt.info() != Eigen::Success || !S.allFinite()) {
        throw InputError("absolute orientation: covariance of point " + std::to_string(i) +
                         " is not positive definite");
      }
      // Whitening: L Σ Lᵀ = I with L = chol(Σ)⁻¹.
      L = llt.matrixL().solve(Eigen::Matrix3d::Identity());
    }
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PointPairCost, 3, 3, 3>(
                                 new PointPairCost(from[i], to[i], L)),
                             nullptr, rvec.data(), t.data());
  }
  ceres::Solver::Options solver_options;
  solver_options.max_num_iterations = options.max_iterations;
  solver_options.function_tolerance = 1e-16;
  solver_options.gradient_tolerance = 1e-16;
  solver_options.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  AbsoluteOrientationSummary out;
  out.to_from_from = RigidTransform::FromRvecT(rvec, t);
  out.message = summary.BriefReport();
  double ss = 0.0;
  for (size_t i = 0; i < n; ++i) {
    out.residuals_mm.push_back(out.to_from_from * from[i] - to[i]);
    ss += out.residuals_mm.back().squaredNorm();
  }
  out.rms_mm = std::sqrt(ss / n);
  const double scale = weighted ? 1.0 : ss / (3.0 * n - 6.0);
  out.covariance_ok =
      PoseCovariance(&problem, rvec.data(), t.data(), scale, &out.covariance, &out.message);
  return out;
}

PointMatch MatchPointsToTargets(
    int num_detections, const std::vector<Eigen::Vector3d>& targets,
    const std::function<Eigen::Vector3d(int, int)>& detections_for_target,
    const PointMatchOptions& options) {
  options.Validate();
  const int D = num_detections, T = static_cast<int>(targets.size());
  if (D < 3) {
    throw InputError("target matching: need at least 3 detected targets, got " + std::to_string(D));
  }
  if (D > T) {
    throw InputError("target matching: " + std::to_string(D) + " targets detected but only " +
                     std::to_string(T) + " listed in the targets file");
  }
  long count = 1;
  for (int k = 0; k < D; ++k) {
    count *= (T - k);
    if (count > options.max_assignments) {
      throw InputError("target matching: " + std::to_string(D) + " detections among " +
                       std::to_string(T) + " targets is too many assignments to try");
    }
  }
  std::vector<std::vector<Eigen::Vector3d>> point(D, std::vector<Eigen::Vector3d>(T));
  for (int d = 0; d < D; ++d) {
    for (int t = 0; t < T; ++t) point[d][t] = detections_for_target(d, t);
  }
  PointMatch best;
  best.rms_mm = std::numeric_limits<double>::infinity();
  double second = std::numeric_limits<double>::infinity();
  std::vector<int> assign(D, -1);
  std::vector<bool> used(T, false);
  std::vector<Eigen::Vector3d> from(D), to(D);
  std::function<void(int)> recurse = [&](int d) {
    if (d == D) {
      for (int k = 0; k < D; ++k) {
        from[k] = point[k][assign[k]];
        to[k] = targets[assign[k]];
      }
      RigidTransform X;
      try {
        X = SolveAbsoluteOrientation(from, to);
      } catch (const InputError&) {
        return;  // a collinear subset cannot be told apart from its mirror
      }
      double ss = 0.0;
      for (int k = 0; k < D; ++k) ss += (X * from[k] - to[k]).squaredNorm();
      const double rms = std::sqrt(ss / D);
      if (rms < best.rms_mm) {
        second = best.rms_mm;
        best.rms_mm = rms;
        best.target_of_detection = assign;
      } else if (rms < second) {
        second = rms;
      }
      return;
    }
    for (int t = 0; t < T; ++t) {
      if (used[t]) continue;
      used[t] = true;
      assign[d] = t;
      recurse(d + 1);
      used[t] = false;
    }
  };
  recurse(0);
  std::ostringstream msg;
  msg.precision(4);
  if (best.target_of_detection.empty()) {
    throw InputError(
        "target matching: every assignment is collinear; the targets must not lie on "
        "one line");
  }
  best.second_best_rms_mm = std::isfinite(second) ? second : -1.0;
  msg << "best assignment RMS " << best.rms_mm << " mm";
  if (std::isfinite(second)) msg << ", runner-up " << second << " mm";
  if (best.rms_mm > options.max_rms_mm) {
    best.ambiguous = true;
    msg << ": no assignment fits the targets within " << options.max_rms_mm
        << " mm (wrong radius, wrong camera or a target missing from the file?)";
  } else if (std::isfinite(second) && (second < options.min_rms_ratio * best.rms_mm ||
                                       second - best.rms_mm < options.min_rms_gap_mm)) {
    best.ambiguous = true;
    msg << ": two assignments fit comparably — the target layout is (nearly) symmetric, e.g. an "
           "isosceles or equilateral triangle; make the inter-target distances distinct";
  }
  best.message = msg.str();
  return best;
}

PnpSummary SolvePnPRefined(const std::vector<Eigen::Vector3d>& object_points,
                           const std::vector<Eigen::Vector2d>& ideal_pixels,
                           const Eigen::Matrix3d& K) {
  internal::ValidateK(K, "PnP");
  if (object_points.size() != ideal_pixels.size()) {
    throw InputError("PnP: " + std::to_string(object_points.size()) + " object points but " +
                     std::to_string(ideal_pixels.size()) + " pixels");
  }
  if (object_points.size() == 3) {
    throw InputError(
        "PnP: refusing 3 points — P3P has up to four exact solutions and SQPnP returns one of "
        "several zero-error minima arbitrarily (docs/algorithms.md#pnp-with-three-points); add a "
        "4th target, or use the 3-D/3-D absolute orientation of the sphere centres, which is "
        "unique from 3 spheres");
  }
  if (object_points.size() < 4) {
    throw InputError("PnP: need at least 4 points, got " + std::to_string(object_points.size()));
  }
  CheckPoints(object_points, "PnP (object points)");
  for (size_t i = 0; i < ideal_pixels.size(); ++i) {
    if (!ideal_pixels[i].allFinite()) {
      throw InputError("PnP: pixel " + std::to_string(i) + " is not finite");
    }
  }
  if (Spread(object_points) < kMinSpread) {
    throw InputError("PnP: the object points are collinear; the pose is undetermined");
  }
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (size_t i = 0; i < object_points.size(); ++i) {
    obj.emplace_back(object_points[i].x(), object_points[i].y(), object_points[i].z());
    img.emplace_back(ideal_pixels[i].x(), ideal_pixels[i].y());
  }
  cv::Mat Kcv;
  cv::eigen2cv(K, Kcv);
  cv::Mat rv, tv;
  PnpSummary out;
  if (!cv::solvePnP(obj, img, Kcv, cv::noArray(), rv, tv, false, cv::SOLVEPNP_SQPNP)) {
    throw InputError("PnP: cv::solvePnP (SQPnP) found no solution for the given points");
  }
  Eigen::Vector3d rvec(rv.at<double>(0), rv.at<double>(1), rv.at<double>(2));
  Eigen::Vector3d t(tv.at<double>(0), tv.at<double>(1), tv.at<double>(2));
  ceres::Problem problem;
  for (size_t i = 0; i < object_points.size(); ++i) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 3, 3>(
                                 new ReprojectionCost(object_points[i], ideal_pixels[i], K)),
                             nullptr, rvec.data(), t.data());
  }
  ceres::Solver::Options options;
  options.max_num_iterations = 50;
  options.function_tolerance = 1e-16;
  options.gradient_tolerance = 1e-16;
  options.parameter_tolerance = 1e-14;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  out.camera_from_object = RigidTransform::FromRvecT(rvec, t);
  out.message = summary.BriefReport();
  double ss = 0.0;
  for (size_t i = 0; i < object_points.size(); ++i) {
    const Eigen::Vector3d p = K * (out.camera_from_object * object_points[i]);
    out.residuals_px.emplace_back(p.head<2>() / p.z() - ideal_pixels[i]);
    ss += out.residuals_px.back().squaredNorm();
  }
  const double n = static_cast<double>(object_points.size());
  out.rms_px = std::sqrt(ss / n);
  out.covariance_ok = PoseCovariance(&problem, rvec.data(), t.data(), ss / (2.0 * n - 6.0),
                                     &out.covariance, &out.message);
  return out;
}

void PointMatchOptions::Validate() const {
  const OptionChecks check("point match options");
  check.Positive(max_rms_mm, "max_rms_mm");
  check.Within(min_rms_ratio, 1.0, 1e9, "min_rms_ratio");
  check.NonNegative(min_rms_gap_mm, "min_rms_gap_mm");
  check.AtLeast(max_assignments, 1, "max_assignments");
}

void AbsoluteOrientationOptions::Validate() const {
  const OptionChecks check("absolute orientation options");
  check.AtLeast(max_iterations, 0, "max_iterations");
  for (const auto* covariances : {&from_covariance, &to_covariance}) {
    for (const Eigen::Matrix3d& c : *covariances) {
      check.Require(c.allFinite() && (c - c.transpose()).norm() <= 1e-9 * (1.0 + c.norm()),
                    "point covariances must be finite and symmetric");
    }
  }
}

}  // namespace circlemetry
