// Uncertainty of a calibration, from the Jacobian of the solved least-squares problem
// (docs/calibration.md#uncertainty; the formulas and their source in docs/algorithms.md).
//
// Definitions:
// * σ (px per coordinate) is estimated from the residuals: σ² = Σ (w r)² / (m − n), m residual
//   coordinates, n free parameters (intrinsics not held fixed + 6 per view), w the observation's
//   weight (CircleObservation::weight; J's rows are weighted alike), so σ is that of a weight-1
//   observation and an observation of weight w has σ / w.
// * The parameter vector b is θ (the intrinsics, in params order) followed by each used view's pose
//   (rvec, tvec of camera_from_board). Its covariance is Σ_b = σ² (JᵀJ)⁻¹ over all free parameters,
//   J the Jacobian of the method's own measurement model at its solution. Fixed parameters have
//   zero rows and columns. Σ_b is not stored densely (it grows with the square of the views); it
//   is kept as its blocks: Σ_θθ, and per view the pose's response to the intrinsics K_v and its
//   covariance given the intrinsics Σ_v|θ, so that
//       Σ_θv = Σ_θθ K_vᵀ,   Σ_vw = K_v Σ_θθ K_wᵀ + [v = w] Σ_v|θ.
//   FullParameterCovariance() assembles the dense matrix when it is wanted.
// * Projection uncertainty at a pixel q and a depth z (by default the mean board distance), two
//   rules, both reported:
//   - `covariance` etc. — mrcal's rule: the camera-frame point p = z · (Unproject(q), 1) is mapped
//     into every view's board frame with the solved poses, back with perturbed poses, averaged
//     over the views, and projected with perturbed intrinsics; Var(q) = (∂q/∂b) Σ_b (∂q/∂b)ᵀ. The
//     camera frame of a perturbed solution is not the same physical frame, the board frames are,
//     so this is the uncertainty of where a point fixed relative to the calibration scene lands. It
//     equals mrcal.projection_uncertainty(p, model, observed_pixel_uncertainty = σ) on the same
//     problem (tests/python/test_projection_uncertainty.py).
//   - `intrinsics_only_*` — p held fixed in the camera frame: J_q Σ_θθ J_qᵀ, J_q = ∂Project(p)/∂θ.
//     What earlier versions reported as `covariance`. It ignores the coupling with the poses;
//     neither rule bounds the other in general, but with the paper's narrow lens it is 130 times
//     mrcal's at the image centre and 20 times at the corners (docs/calibration.md#uncertainty).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/camera_uncertainty.h"

namespace circlemetry {

// Σ_b as a dense matrix: params, then 6 per view of `u.views`; σ² (JᵀJ)⁻¹ of the solve.
Eigen::MatrixXd FullParameterCovariance(const CalibrationUncertainty& u);

struct CalibrationResult;  // calibrate.h, which includes this header

// Projection uncertainty of `result` at each of `pixels` (any pixels, e.g. a grid for a heat map),
// for the point at `depth_mm` on the pixel's ray, by both rules above; one entry per pixel, in
// order, with status kNoRay where the ray cannot be found. Cost per pixel: O(views · params).
// Throws InputError when `result` carries no uncertainty or depth_mm is not positive.
std::vector<ProjectionUncertainty> ProjectionUncertaintyAtPixels(
    const CalibrationResult& result, const std::vector<Eigen::Vector2d>& pixels, double depth_mm);

// The same from the parts: `poses` are the used views' (rvec, tvec) in the order of u.views.
// Throws InputError also when u has no pose covariance (u.views empty: read back from a file).
std::vector<ProjectionUncertainty> ProjectionUncertaintyAtPixels(
    const Camera& camera, const CalibrationUncertainty& u,
    const std::vector<Eigen::Matrix<double, 6, 1>>& poses,
    const std::vector<Eigen::Vector2d>& pixels, double depth_mm);

// The image centre ((w−1)/2, (h−1)/2) and the four corner pixels, named as in
// ProjectionUncertainty::where.
std::vector<std::pair<std::string, Eigen::Vector2d>> ImageCentreAndCorners(const Camera& camera);

}  // namespace circlemetry
