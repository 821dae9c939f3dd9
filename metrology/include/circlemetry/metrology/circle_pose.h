// Pose of a circle of known radius from its image conic
// (docs/algorithms.md#circle-pose-from-a-conic-and-a-radius), the cues that pick one of the two
// solutions, and the propagation of point noise to the pose.
//
// Input conics are in *ideal* (undistorted) pixels: undistort the measured points with
// Camera::UndistortPixel before fitting, and the perspective relations are exact. The image of the
// circle centre is the pole of the vanishing line of the circle's plane — never the ellipse centre,
// which is offset from it by several pixels for a gear addendum (docs/design.md#the-physics).
//
// Orientation convention: every reported normal points away from the camera, n·X_c > 0 for the
// centre X_c (the camera sees the face the normal points away from). For any circle in front of the
// camera and not seen at grazing incidence far off-axis this is the rule n_z > 0 of
// docs/conventions.md#frames-and-transforms.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"
#include "circlemetry/core/enum_names.h"

namespace circlemetry {

// One solution of the circle's pose in the camera frame (mm).
struct CirclePose {
  Eigen::Vector3d center_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();    // unit, n·center_mm > 0
  Eigen::Vector2d center_px = Eigen::Vector2d::Zero();  // image of the true centre, ideal pixels
};

enum class CirclePoseStatus {
  kOk,
  kNonFinite,     // NaN/Inf in the conic
  kNotAnEllipse,  // the conic is not a real ellipse (hyperbola, parabola, imaginary, degenerate)
  kBadCone,  // the back-projected cone does not have the (+, +, −) signature of a real circle
};
template <>
struct EnumNameTable<CirclePoseStatus> {
  static constexpr std::string_view kWhat = "circle pose status";
  static constexpr std::array<std::pair<CirclePoseStatus, std::string_view>, 4> kNames = {{
      {CirclePoseStatus::kOk, "ok"},
      {CirclePoseStatus::kNonFinite, "non_finite"},
      {CirclePoseStatus::kNotAnEllipse, "not_an_ellipse"},
      {CirclePoseStatus::kBadCone, "bad_cone"},
  }};
};
std::string ToString(CirclePoseStatus s);

struct CirclePoseOptions {
  // The two candidate normals count as one (fronto-parallel,
  // docs/algorithms.md#near-fronto-parallel-views) when they are closer than this.
  double merged_separation_deg = 1e-3;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct CirclePoseResult {
  CirclePoseStatus status = CirclePoseStatus::kNotAnEllipse;
  std::string message;  // reason when !ok()
  // The two solutions (docs/algorithms.md#two-fold-ambiguity), both reproducing the conic
  // exactly. Their order is arbitrary but deterministic; when fronto_parallel they coincide.
  std::array<CirclePose, 2> candidates;
  double plane_distance_mm = 0.0;      // distance from the camera centre to the plane (both)
  double normal_separation_deg = 0.0;  // angle between the two candidate normals
  // The candidates merged: the ambiguity is gone but the tilt is ill-conditioned
  // (docs/algorithms.md#near-fronto-parallel-views).
  bool fronto_parallel = false;
  bool ok() const { return status == CirclePoseStatus::kOk; }
};

// Throws InputError if radius_mm is not positive and finite or K is not an upper-triangular
// camera matrix with positive focal lengths.
CirclePoseResult CirclePoseFromConic(const Conic& Q_ideal_px, const Eigen::Matrix3d& K,
                                     double radius_mm, const CirclePoseOptions& options = {});

// The image conic (ideal pixels) of a 3-D circle: the inverse of CirclePoseFromConic.
Conic ImageOfCircle3d(const Eigen::Matrix3d& K, const Eigen::Vector3d& center_mm,
                      const Eigen::Vector3d& normal, double radius_mm);
// `n` points (ideal pixels) of that image, uniformly spaced in the circle's own angle, starting at
// an arbitrary fixed in-plane axis.
std::vector<Eigen::Vector2d> SampleCircle3dImage(const Eigen::Matrix3d& K,
                                                 const Eigen::Vector3d& center_mm,
                                                 const Eigen::Vector3d& normal, double radius_mm,
                                                 int n);

// ---------------------------------------------------------------------------------------------
// Resolving the two-fold ambiguity (docs/algorithms.md#two-fold-ambiguity). Every cue returns a
// CandidateChoice; `index` is −1 and `ambiguous` true when the cue cannot separate the
// candidates, in which case report both.

struct CandidateChoice {
  int index = -1;         // chosen candidate (0 or 1), −1 when unresolved
  bool ambiguous = true;  // the cue does not separate the candidates (report both)
  std::array<double, 2> cost = {0.0, 0.0};  // cue-specific cost per candidate, lower is better
  std::string cue;     // "prior_normal", "concentric_circle", "boss_occlusion", "merged"
  std::string reason;  // human-readable explanation
};

// A prior on the axis direction (fixture, previous frame, tracker): cost = angle (deg) between the
// candidate's normal and the prior, sign-insensitive. Ambiguous when the two costs differ by less
// than min_margin_deg.
CandidateChoice ChooseByPriorNormal(const CirclePoseResult& pose,
                                    const Eigen::Vector3d& prior_normal,
                                    double min_margin_deg = 1.0);

// A second circle concentric with the first and perpendicular to the same axis: the root circle
// (offset 0) or the rim of the boss on the end face. Its centre is at center + axial_offset·normal;
// the boss top sits towards the camera, so its offset is −boss_height. Cost = RMS Sampson distance
// (px) between the image each candidate predicts for the second circle and the measured conic.
struct ConcentricCircleCue {
  Conic conic_ideal_px = Conic::Zero();  // fitted to the second feature's undistorted points
  double radius_mm = 0.0;
  double axial_offset_mm = 0.0;  // along the reported normal (away from the camera)
};
struct ConcentricChoiceOptions {
  double min_cost_ratio = 3.0;    // the worse candidate must be this many times worse...
  double min_cost_gap_px = 0.02;  // ...and worse by at least this much

  // Throws InputError naming the first field out of range.
  void Validate() const;
};
CandidateChoice ChooseByConcentricCircle(const CirclePoseResult& pose, const Eigen::Matrix3d& K,
                                         const ConcentricCircleCue& cue,
                                         const ConcentricChoiceOptions& options = {});

// Visibility of features on the circle (e.g. the tooth-tip corners) behind the boss, a cylinder of
// radius boss_radius_mm standing on the circle's plane, centred on the axis, rising boss_height_mm
// towards the camera. A rim point is hidden when its line of sight to the camera crosses the boss;
// for a tilted gear that happens on the far side (the rim half that recedes from the camera), which
// is on opposite image sides for the two candidates. Each point's pixel (ideal) is back-projected
// onto each candidate's plane, its visibility predicted, and cost = number of disagreements with
// `visible`. Ambiguous when both candidates disagree equally often (e.g. nothing is hidden, which
// is the usual case at small tilt: hiding needs tan(tilt) ≥ (R − r_boss)/h_boss).
struct BossOcclusionCue {
  std::vector<Eigen::Vector2d> rim_points_ideal_px;  // where the features are (or would be)
  std::vector<bool> visible;                         // same length
  double rim_radius_mm = 0.0;                        // radius of the circle they lie on
  double boss_radius_mm = 0.0;
  double boss_height_mm = 0.0;
};
CandidateChoice ChooseByBossOcclusion(const CirclePoseResult& pose, const Eigen::Matrix3d& K,
                                      const BossOcclusionCue& cue);
// Whether the boss hides the rim point `rim_point_mm` (camera frame) of a circle with this pose.
bool BossHidesPoint(const CirclePose& pose, double boss_radius_mm, double boss_height_mm,
                    const Eigen::Vector3d& rim_point_mm);

// ---------------------------------------------------------------------------------------------
// Uncertainty: first-order propagation of isotropic pixel noise σ on the points through the whole
// chain points → HyperLS conic → pose. Points → conic analytically in one pass (the first-order
// covariance shared by LS, Taubin and HyperLS, V[θ] = σ²/N² · M₅⁻ (Σ ‖∇Q‖² ξξᵀ) M₅⁻, in a
// centred unit-RMS frame); conic → pose by central differences of the closed-form pose in the six
// conic parameters. Cost: O(N) plus 12 pose evaluations (tens of µs for a gear's ~230 corners).

struct CirclePoseCovariance {
  Eigen::Matrix3d center_cov_mm2 = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d normal_cov = Eigen::Matrix3d::Zero();  // rank 2 (unit vector), rad²
  Eigen::Matrix2d center_px_cov = Eigen::Matrix2d::Zero();
};

struct CirclePoseEstimate {
  CirclePoseResult pose;                           // from the HyperLS conic of the points
  std::array<CirclePoseCovariance, 2> covariance;  // per candidate, valid when pose.ok()
  double sigma_px = 0.0;                           // the σ used
  bool sigma_estimated = false;  // σ came from the fit residuals (RMS·√(N/(N−5)))
  double fit_rms_px = 0.0;       // RMS Sampson distance of the points to the fitted conic
  int num_points = 0;
  bool ok() const { return pose.ok(); }
};

// `points_ideal_px`: undistorted points on the circle's image (≥ 6). sigma_px ≤ 0 estimates σ from
// the fit residuals. Returns a non-ok pose (with the fit's reason) if the fit fails. Throws
// InputError for fewer than 6 points or the CirclePoseFromConic input errors.
CirclePoseEstimate EstimateCirclePose(const std::vector<Eigen::Vector2d>& points_ideal_px,
                                      const Eigen::Matrix3d& K, double radius_mm,
                                      double sigma_px = -1.0,
                                      const CirclePoseOptions& options = {});

}  // namespace circlemetry
