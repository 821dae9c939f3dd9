// Ellipse fitting from points: algebraic LS, Taubin, hyper least squares (Kanatani & Rangarajan
// 2011), Fitzgibbon's direct fit and hyper-renormalisation (algorithms.md A1–A5), and the KCR bound
// (A6). All fitters share the ξ/θ formulation with the scale constant f0 and a fixed normalisation
// (translate to the centroid, scale to unit RMS distance), and report a status instead of a
// silently wrong conic.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/calib/conic.h"

namespace circlemetry {

enum class EllipseFitMethod { kLeastSquares, kTaubin, kHyperLS, kFitzgibbon, kHyperRenormalization };
std::string ToString(EllipseFitMethod m);               // "ls", "taubin", "hyper", "fitzgibbon", "hyper_renorm"
EllipseFitMethod EllipseFitMethodFromString(const std::string& s);  // throws InputError

enum class EllipseFitStatus {
  kOk,
  kTooFewPoints,      // fewer than 5
  kNonFinite,         // NaN or Inf among the points
  kDegenerate,        // collinear / duplicate points: no unique conic
  kNotAnEllipse,      // the best conic is a hyperbola, parabola or imaginary
  kNotConverged,      // iterative methods only
};
std::string ToString(EllipseFitStatus s);

struct EllipseFitOptions {
  EllipseFitMethod method = EllipseFitMethod::kHyperLS;
  int max_iterations = 20;        // hyper-renormalisation only
  double convergence_tol = 1e-12; // on ‖Δθ‖ (hyper-renormalisation only)
};

struct EllipseFitResult {
  EllipseFitStatus status = EllipseFitStatus::kTooFewPoints;
  std::string message;   // human-readable reason when status != kOk
  Conic conic = Conic::Zero();  // in pixel coordinates, ‖Q‖_F = 1
  EllipseParams ellipse;        // valid when ok()
  double rms_residual_px = 0.0; // RMS of the first-order (Sampson) geometric distance of the points
  int num_points = 0;
  bool ok() const { return status == EllipseFitStatus::kOk; }
};

EllipseFitResult FitEllipse(const std::vector<Eigen::Vector2d>& points,
                            const EllipseFitOptions& options = {});

// Sampson (first-order geometric) distance of a point to a conic, in pixels.
double SampsonDistance(const Conic& Q, const Eigen::Vector2d& p);

// The KCR lower bound (A6) for unbiased estimators of an ellipse from points with iid isotropic
// Gaussian noise σ, evaluated at the true ellipse and true points.
struct KcrBound {
  double theta_rms = 0.0;          // √tr V[θ] for θ normalised to ‖θ‖ = 1 in the f0 convention
  Eigen::Matrix2d center_cov = Eigen::Matrix2d::Zero();  // px², first-order propagation
  double center_rms_px = 0.0;      // √tr center_cov
};
// f0 is the scale constant of the ξ vector used for theta_rms (A5 uses 600); the centre bound does
// not depend on it.
KcrBound ComputeKcrBound(const EllipseParams& truth, const std::vector<Eigen::Vector2d>& true_points,
                         double sigma_px, double f0 = 600.0);

}  // namespace circlemetry
