// Camera calibration from circle-grid observations, by four methods (docs/calibration.md):
//
//   kZhang    cv::calibrateCamera on the measured centres, seeded from the start below
//             (CALIB_USE_INTRINSIC_GUESS). The baseline: it treats the centre of a circle's image
//             as the image of the circle's centre, so the perspective eccentricity and the
//             distortion-induced quasi-eccentricity are absorbed into K, distortion, poses.
//   kIterate  The paper's compensation (Shen 2018): calibrate, predict for every circle the offset
//             δ = (estimator's centre of its distorted image) − (projection of its true centre),
//             fit the projection model to the corrected centres (measured − δ), repeat until δ
//             changes by less than `tolerance_px`.
//   kExact    One bundle adjustment (Ceres) whose predicted measurement *is* the estimator's centre
//             of each circle's distorted image (DistortedImageCenter), so no outer loop is needed.
//             Initialised from the start. At convergence it agrees with kIterate.
//   kMrcal    libmrcal's mrcal_optimize on the same observations and lens model (regularisation,
//             board warp and outlier rejection off by default, so the objective equals OpenCV's).
//
// Observation weights (CircleObservation::weight, mrcal's convention): kIterate, kExact and kMrcal
// multiply each residual by its weight; kZhang (cv::calibrateCamera) cannot weight, ignores them
// and says so in the progress lines when they are not all 1.
//
// The start of kZhang, kIterate and kExact is not cv::calibrateCamera (which stops far from the
// minimum on wide, strongly distorted lenses) but a closed-form pinhole plus a bundle adjustment on
// the measured centres that frees the focal, then the principal point, then the distortion.
//
// Usage:
//   CalibrationOptions options;
//   options.method = CalibrationMethod::kExact;
//   CalibrationResult result = Calibrate(options, board, views, {9216, 7000});
//   if (!result.ok()) std::cerr << result.message;
//
// Bad input (too few usable views, observations that do not fit the board, images of different
// sizes, views that are all parallel so the focal length is undetermined) throws InputError naming
// the view. Numerical failure (no convergence, singular problem) is reported in result.status.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/observations.h"
#include "circlemetry/calib/uncertainty.h"
#include "circlemetry/core/camera.h"
#include "circlemetry/core/camera_models.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

enum class CalibrationMethod { kZhang, kIterate, kExact, kMrcal };
template <>
struct EnumNameTable<CalibrationMethod> {
  static constexpr std::string_view kWhat = "calibration method";
  static constexpr std::array<std::pair<CalibrationMethod, std::string_view>, 4> kNames = {{
      {CalibrationMethod::kZhang, "zhang"},
      {CalibrationMethod::kIterate, "iterate"},
      {CalibrationMethod::kExact, "exact"},
      {CalibrationMethod::kMrcal, "mrcal"},
  }};
};
std::string ToString(CalibrationMethod m);  // "zhang", "iterate", "exact", "mrcal"
CalibrationMethod CalibrationMethodFromString(const std::string& s);  // throws InputError

struct CalibrationOptions {
  CalibrationMethod method = CalibrationMethod::kIterate;
  LensModelId lens_model = LensModelId::kOpenCV5;

  // Parameter groups held at their initial value. The value comes from `initial_params` when given,
  // else: distortion 0, principal point at the image centre ((w−1)/2, (h−1)/2); a fixed focal
  // length needs `initial_params`.
  std::vector<ParamGroup> fixed_groups;
  std::optional<std::vector<double>> initial_params;  // in the lens model's params order

  // kIterate: outer-loop limit and convergence tolerance on max |δ_k − δ_{k−1}| over all circles.
  int max_iterations = 20;
  double tolerance_px = 1e-4;

  // Boundary samples per circle for the predicted centre (DistortedImageCenter). The fit's sums
  // are trapezoidal rules of smooth periodic functions, so they converge exponentially in n: 16
  // agrees with 1024 to ~1e-10 px for board circles even with the severe distortion
  // (tests/cpp/calib_calibrate_test.cc).
  int samples_per_circle = 16;

  // kIterate / kExact: also differentiate the eccentricity δ (central differences, 30 predicted
  // centres per circle) for the Newton steps and the covariance. ∂δ/∂θ is ~1e-3 of the
  // projection's Jacobian: without it the residuals are still the exact model (noise-free data
  // are fitted exactly) and the noisy-data solution moves by ~1e-3 σ, at a tenth of the cost.
  bool offset_jacobian = false;

  // Views with fewer detected circles are rejected (with a reason); fewer usable views than
  // `min_views` is an InputError.
  int min_circles_per_view = 8;
  int min_views = 3;

  // Degeneracy guard: Zhang's linear constraints on the image of the absolute conic (from each
  // view's homography, plus zero skew) must leave a one-dimensional null space. The measure is the
  // second-smallest over the largest singular value: views tilted 15-50° give 0.01-0.17, parallel
  // boards 1e-4-2e-3 (distortion keeps it off zero), so below this the views are rejected.
  double min_pose_diversity = 2e-3;

  // CalibrationResult::uncertainty (uncertainty.h), for every method; for kMrcal from our own
  // Jacobian of its objective, as its C API has no covariance.
  bool compute_uncertainty = true;
  // Threads for the eccentricities, the exact model's centres, the start's poses and the
  // Jacobians (0 = DefaultThreadCount(), core/parallel.h); Ceres itself solves on one thread, so
  // kIterate and kExact give the same numbers for any count.
  int num_threads = 0;

  // kMrcal only. mrcal_regularization: mrcal's own regularisation terms (its
  // do_apply_regularization: the distortion coefficients and the principal point's offset from the
  // image centre pulled lightly towards 0), as mrcal-calibrate-cameras solves; off, the objective
  // is the weighted sum of squared reprojection errors alone, as for the other methods. Our
  // uncertainty leaves these terms out of the Jacobian.
  bool mrcal_outlier_rejection = false;
  bool mrcal_regularization = false;

  // kIterate / kExact / kMrcal: the board is not assumed flat but bent by mrcal's two-parameter
  // warp (its calobject_warp): circle centre (x, y) moves along the board's z by
  //     k_x · (1 − x̂²) + k_y · (1 − ŷ²),   x̂ = 2x / max x − 1, ŷ = 2y / max y − 1 ∈ [−1, 1]
  // over the circle centres, so k_x, k_y are the sags (mm) at the board's centre lines. Two more
  // global parameters, in the uncertainty too (CalibrationResult::board_warp_*). kZhang
  // (cv::calibrateCamera) has no such model and ignores it.
  bool estimate_board_warp = false;

  // kZhang: also run cv::calibrateCamera as a user would without our start (its own closed-form
  // initialisation and its default stopping rule, 30 iterations), and say whether it reaches the
  // minimum the seeded solve finds (CalibrationResult::unseeded_opencv). On wide, strongly
  // distorted lenses it can stop far from it. OpenCV's solver is dense over all poses, so views
  // beyond `unseeded_opencv_max_views` are not tried (the note says so).
  bool check_unseeded_opencv = false;
  int unseeded_opencv_max_views = 60;

  // Called with one line of progress per stage/iteration (e.g. to print on stderr); may be empty.
  std::function<void(const std::string&)> progress;

  // Throws InputError naming the field ("calibration options: <field> ...") for a value no
  // calibration can use: counts below their minimum, a tolerance that is not a positive number,
  // initial_params of the wrong length or not finite, a fixed focal length without
  // initial_params, a fixed group mrcal cannot hold. Calibrate() calls it first; CLIs and the
  // bindings get the same message.
  void Validate() const;
};

enum class CalibrationStatus { kOk, kNotConverged, kFailed };
template <>
struct EnumNameTable<CalibrationStatus> {
  static constexpr std::string_view kWhat = "calibration status";
  static constexpr std::array<std::pair<CalibrationStatus, std::string_view>, 3> kNames = {{
      {CalibrationStatus::kOk, "ok"},
      {CalibrationStatus::kNotConverged, "not_converged"},
      {CalibrationStatus::kFailed, "failed"},
  }};
};
std::string ToString(CalibrationStatus s);

// One circle's fit. residual = observed − predicted, where predicted is the model's measurement:
// the projected centre for kZhang / kMrcal, the centre of the distorted image for kIterate /
// kExact.
struct CircleResidual {
  int index = -1;
  Eigen::Vector2d observed_px{0, 0};
  Eigen::Vector2d predicted_px{0, 0};
  Eigen::Vector2d residual_px{0, 0};  // unweighted
  double weight = 1.0;                // the observation's CircleObservation::weight
  // kIterate / kExact: δ = centre of distorted image − projection of the true centre (the
  // eccentricity the method accounts for); zero for the others.
  Eigen::Vector2d eccentricity_px{0, 0};
};

struct ViewResult {
  std::string source;
  bool used = false;
  std::string rejection_reason;   // non-empty when !used
  Eigen::Vector3d rvec{0, 0, 0};  // camera_from_board, Rodrigues
  Eigen::Vector3d tvec{0, 0, 0};  // mm
  double rms_px = 0.0;            // OpenCV's per-point RMS of this view
  std::vector<CircleResidual> circles;
};

// CalibrationOptions::check_unseeded_opencv: what cv::calibrateCamera alone gives on the same
// observations, against the minimum of its objective that kZhang reports.
struct UnseededOpenCvRun {
  bool run = false;  // false: not asked for, or not tried (`note` says why)
  bool reached_minimum =
      false;            // RMS within 0.1 % (+1e-4 px) and fx, fy, cx, cy within 1σ of the minimum
  double rms_px = 0.0;  // OpenCV's RMS where it stopped
  std::vector<double> params;  // where it stopped, in the lens model's params order
  double time_s = 0.0;
  // One sentence for a report: how far from the minimum it stopped, or why it was not tried.
  std::string note;
};

// kIterate: one record per outer iteration (0 = the start, docs/calibration.md "The start").
struct IterationRecord {
  int iteration = 0;
  std::vector<double> params;       // camera params after this iteration
  double rms_px = 0.0;              // of observed − predicted measurement, each times its weight
  double max_offset_change_px = 0;  // max |δ_k − δ_{k−1}| (iteration 0: 0)
  double mean_offset_px = 0.0;      // mean |δ_k|
};

struct CalibrationResult {
  CalibrationMethod method = CalibrationMethod::kZhang;
  CalibrationStatus status = CalibrationStatus::kFailed;
  std::string message;  // empty when ok

  Camera camera;
  std::vector<ViewResult> views;  // one per input view, in input order
  double rms_px = 0.0;            // OpenCV's: √(mean over points of |residual|²), unweighted
  int num_observations = 0;       // circles used
  int solver_iterations = 0;      // Ceres / OpenCV / mrcal inner iterations where known
  std::vector<IterationRecord> history;
  CalibrationUncertainty uncertainty;
  double solve_time_s = 0.0;

  // kZhang / kIterate / kExact: where the solve began (docs/calibration.md "The start": a closed
  // form, then a bundle adjustment on the measured centres grown from pinhole to the full lens
  // model), its RMS against the projected centres (each residual times its weight) and its share
  // of solve_time_s. Empty / 0 for kMrcal, which seeds itself.
  std::vector<double> start_params;
  double start_rms_px = 0.0;
  double start_time_s = 0.0;

  // CalibrationOptions::estimate_board_warp: the fitted (k_x, k_y) in mm (board z, the board
  // frame's sign) and their σ (σ² (JᵀJ)⁻¹ with the intrinsics; 0 without uncertainty).
  bool board_warp_estimated = false;
  Eigen::Vector2d board_warp_mm{0, 0};
  Eigen::Vector2d board_warp_stddev_mm{0, 0};

  UnseededOpenCvRun unseeded_opencv;  // kZhang with CalibrationOptions::check_unseeded_opencv

  bool ok() const { return status == CalibrationStatus::kOk; }
  int views_used() const;
  double mean_board_distance_mm() const;  // mean |tvec| z of the used views
};

// Runs options.method. `image_size` = (width, height); every view must match it.
CalibrationResult Calibrate(const CalibrationOptions& options, const BoardSpec& board,
                            const std::vector<ViewObservations>& views,
                            const Eigen::Vector2i& image_size);

// The eccentricity δ of every used circle (centre of distorted image − projected centre) under
// `camera` and the poses of `result` — what kIterate subtracts. Exposed for diagnostics and
// benches.
Eigen::Vector2d CircleEccentricity(const Camera& camera, const BoardSpec& board, int circle_index,
                                   const Eigen::Vector3d& rvec, const Eigen::Vector3d& tvec,
                                   int samples_per_circle);

}  // namespace circlemetry
