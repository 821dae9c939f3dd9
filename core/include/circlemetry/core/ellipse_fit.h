// Ellipse fitting from points: algebraic LS, Taubin, hyper least squares (Kanatani & Rangarajan
// 2011), Fitzgibbon's direct fit and hyper-renormalisation (docs/algorithms.md#ellipse-fitting),
// and the KCR bound (docs/algorithms.md#kcr-bound). All fitters share the ξ/θ formulation with the
// scale constant f0 and a fixed normalisation (translate to the centroid, scale to unit RMS
// distance; see EllipseFitOptions::f0), and report a status instead of a silently wrong conic.
//
// Cost: LS, Taubin, HyperLS and Fitzgibbon read the points in three streaming passes (validation,
// the 28 moments E[xⁱyʲ], i+j ≤ 6, from which every 6×6 matrix incl. HyperLS's M₅⁻ terms follows
// exactly, and the Sampson residual) without per-point allocation: ≈ 40 ms per 10⁶ points.
// Hyper-renormalisation is iterative and per point (a few passes per iteration).
//
// Exact data (all points on one conic, smallest eigenvalue of the normalised moment matrix below
// 1e-13 of the largest) returns the exact null vector for every method: the generalized
// eigenproblems are singular there, and the answer is the same conic anyway.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class EllipseFitMethod {
  kLeastSquares,
  kTaubin,
  kHyperLS,
  kFitzgibbon,
  kHyperRenormalization
};
template <>
struct EnumNameTable<EllipseFitMethod> {
  static constexpr std::string_view kWhat = "ellipse fit method";
  static constexpr std::array<std::pair<EllipseFitMethod, std::string_view>, 5> kNames = {{
      {EllipseFitMethod::kLeastSquares, "ls"},
      {EllipseFitMethod::kTaubin, "taubin"},
      {EllipseFitMethod::kHyperLS, "hyper"},
      {EllipseFitMethod::kFitzgibbon, "fitzgibbon"},
      {EllipseFitMethod::kHyperRenormalization, "hyper_renorm"},
  }};
};
std::string ToString(EllipseFitMethod m);  // "ls", "taubin", "hyper", "fitzgibbon", "hyper_renorm"
EllipseFitMethod EllipseFitMethodFromString(const std::string& s);  // throws InputError

enum class EllipseFitStatus {
  kOk,
  kTooFewPoints,  // fewer than 5
  kNonFinite,     // NaN or Inf among the points
  kDegenerate,    // collinear / duplicate points: no unique conic
  kNotAnEllipse,  // the best conic is a hyperbola, parabola or imaginary
  kNotConverged,  // iterative methods only
};
template <>
struct EnumNameTable<EllipseFitStatus> {
  static constexpr std::string_view kWhat = "ellipse fit status";
  static constexpr std::array<std::pair<EllipseFitStatus, std::string_view>, 6> kNames = {{
      {EllipseFitStatus::kOk, "ok"},
      {EllipseFitStatus::kTooFewPoints, "too_few_points"},
      {EllipseFitStatus::kNonFinite, "non_finite"},
      {EllipseFitStatus::kDegenerate, "degenerate"},
      {EllipseFitStatus::kNotAnEllipse, "not_an_ellipse"},
      {EllipseFitStatus::kNotConverged, "not_converged"},
  }};
};
std::string ToString(EllipseFitStatus s);

struct EllipseFitOptions {
  EllipseFitMethod method = EllipseFitMethod::kHyperLS;
  int max_iterations = 20;         // hyper-renormalisation only
  double convergence_tol = 1e-12;  // on ‖Δθ‖ (hyper-renormalisation only)
  // Coordinate convention of ξ. 0 (default): translate to the centroid and scale to unit RMS
  // distance (f0 = 1 there), which makes every fitter invariant to where the points are in the
  // image. > 0: Kanatani's convention, the points' own origin with this f0 (e.g. 600), used to
  // reproduce published tables; LS and Fitzgibbon depend on the choice, HyperLS and Taubin barely.
  double f0 = 0.0;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct EllipseFitResult {
  EllipseFitStatus status = EllipseFitStatus::kTooFewPoints;
  std::string message;  // human-readable reason when status != kOk
  // In pixel coordinates, ‖Q‖_F = 1, inside negative (NormalizeConic). Also filled for
  // kNotAnEllipse and kNotConverged (the conic that was found), zero for input errors.
  Conic conic = Conic::Zero();
  EllipseParams ellipse;  // valid when ok()
  double rms_residual_px =
      0.0;  // RMS of the first-order (Sampson) geometric distance of the points
  int num_points = 0;
  bool ok() const { return status == EllipseFitStatus::kOk; }
};

// Throws InputError only for invalid options (f0 < 0, max_iterations < 1); everything about the
// points is reported in the status.
EllipseFitResult FitEllipse(const std::vector<Eigen::Vector2d>& points,
                            const EllipseFitOptions& options = {});

// The centre of FitEllipse's HyperLS ellipse (default options) of the same points, for callers
// that need only the centre, many times, of points close to a conic: the exact calibration model
// fits 16 boundary samples per circle at every point its solver visits, and that fit was half of
// its time. It skips what the centre does not need (the Sampson residual pass, the pixel conic,
// the axes) and both 6×6 eigendecompositions: inverse iteration for M's null vector, two Cholesky
// factorisations for M₅⁻ and M⁻¹, power iteration for the generalized eigenvector, all of which
// converge in a few steps for such points (≈ 2× faster than FitEllipse on 16 samples). Agrees with
// FitEllipse's centre to its rounding (≤ 1e-11 px on board circles; tests/cpp
// calib_circle_image_test.cc, core_ellipse_fit_test.cc). nullopt whenever FitEllipse's status
// would not be kOk, and wherever this path cannot vouch for the same answer (near FitEllipse's rank
// threshold, an iteration that does not converge): call FitEllipse then, for the centre or for
// its status and message.
std::optional<Eigen::Vector2d> HyperLsCenter(const Eigen::Vector2d* points, size_t count);
inline std::optional<Eigen::Vector2d> HyperLsCenter(const std::vector<Eigen::Vector2d>& points) {
  return HyperLsCenter(points.data(), points.size());
}

// Sampson (first-order geometric) distance |xᵀQx| / ‖∇(xᵀQx)‖ of a point to a conic, in pixels;
// 0 on the conic, +∞ where the gradient vanishes off the conic (the ellipse centre).
double SampsonDistance(const Conic& Q, const Eigen::Vector2d& p);

// The KCR lower bound (docs/algorithms.md#kcr-bound) for unbiased estimators of an ellipse from
// points with iid isotropic Gaussian noise σ, evaluated at the true ellipse and true points (pixel
// coordinates with the caller's origin, as docs/algorithms.md#accuracy-of-the-fitters uses them).
// Throws std::invalid_argument for < 5 points or σ < 0.
struct KcrBound {
  double theta_rms = 0.0;  // √tr V[θ] for θ normalised to ‖θ‖ = 1 in the f0 convention
  Eigen::Matrix2d center_cov = Eigen::Matrix2d::Zero();  // px², first-order propagation
  double center_rms_px = 0.0;                            // √tr center_cov
};
// f0 is the scale constant of the ξ vector used for theta_rms (the reference case of
// docs/algorithms.md#accuracy-of-the-fitters uses 600); the centre bound does not depend on it.
KcrBound ComputeKcrBound(const EllipseParams& truth,
                         const std::vector<Eigen::Vector2d>& true_points, double sigma_px,
                         double f0 = 600.0);

}  // namespace circlemetry
