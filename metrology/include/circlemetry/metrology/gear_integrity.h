// Is a gear measurement what it claims to be? Checks that make a frame `ok: false` with the name of
// the check and its reason, or that widen σ where the evidence says the corners are not
// independent — so that a result is either right within its σ or refused (docs/measure_gear.md,
// "Integrity checks").
//
// Every check works on what the frame shows, never on how a particular renderer draws a gear:
//  * coverage      — the largest arc of the addendum circle (on the measured plane) without a used
//                    corner: a frame cut by the border, an occluder or a fixture leaves the conic
//                    poorly constrained and its model errors amplified;
//  * frame_border  — the fitted addendum ellipse leaves the frame (reported; the coverage check
//                    decides whether what is left suffices);
//  * teeth_count   — the used corners' angles on the plane must repeat with the spec's tooth count
//                    better than with any neighbouring count (z ± 1, z ± 2), on the candidate
//                    plane that shows the teeth best: a spec one tooth off is refused;
//  * tip_land      — the tip land's angular width measured from the corner pairs against the
//                    spec's (pressure angle, profile shift, module); a mismatch is reported;
//  * blur, contrast — the measured edge spread (its widest direction) and contrast-to-noise
//                    against the supported envelope; with the whole-tooth-tip model also the
//                    spread of the teeth's fitted σ (`blur_isotropy`): the model fits the frame's
//                    PSF, anisotropic where the frame shows it (a motion smear), so what is left
//                    varying between teeth is a blur it does not describe;
//  * residual_structure — neighbouring corners' residuals to the fitted conic that move together
//                    (a periodic or one-sided pattern: mixed faces, a deformed part, an unmodelled
//                    blur) mean fewer independent corners than the σ assumed: σ is widened by the
//                    lag-1 autocorrelation's variance factor, and a strongly structured frame is
//                    refused;
//  * corner_agreement — where the corners carry a predicted σ (the whole-tooth-tip model), the
//                    conic's residual σ must not exceed it many times over; below that, σ is
//                    widened by half the excess;
//  * teeth_off_circle — rejected corners inside the fitted circle by more than the noise (worn or
//                    deformed teeth): reported.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "circlemetry/core/conic.h"
#include "circlemetry/metrology/circle_pose.h"
#include "circlemetry/metrology/gear_spec.h"

namespace circlemetry {

struct GearIntegrityOptions {
  double max_uncovered_arc_deg = 215.0;  // used corners spanning less than 145° are not enough
  double min_teeth_coherence = 0.5;
  // C(z) ≥ margin · C(z ± n), n = 1, 2; on a short arc, where even the right count cannot show
  // that, half of what the arc allows (1 + (1/Ā_n − 1)/2, Ā_n = |mean exp(i n θ)| of the tooth
  // centres θ).
  double teeth_neighbour_margin = 1.25;
  double max_tip_land_mismatch = 0.15;  // |measured / spec − 1| of the tip land, reported beyond
  double max_blur_px = 3.5;             // measured Gaussian edge spread σ
  // The edge fits need the tip land clear of both corners' blur: σ ≤ tip land (px) / this.
  double min_land_per_blur = 7.0;
  double min_contrast_to_noise = 8.0;  // edge contrast / grey-level residual RMS of the edge fits
  // Residual σ of the conic over the corners' own predicted σ (where they carry one): corners that
  // agree on no single ellipse beyond their precision (mixed faces) are refused. (5 let a 10 px
  // smear's 10° frame through at 5.0×, 0.23 mm off at 4.9σ, in bench_gear_trust at 6 frames.)
  double max_residual_excess = 4.5;
  double max_residual_lag1 = 0.35;  // beyond: refused as structured (white noise: ~±2/√N)
  // Per-corner systematic error of the edge model, added in quadrature to the residual σ (px):
  // a + b·blur, calibrated on bench_gear_trust so that error/σ stays ≤ 2 over the envelope.
  double model_sigma_px = 0.02;
  double model_sigma_per_blur_px = 0.01;
  // The same b where the corners come from the whole-tooth-tip model: its straight flanks and
  // fixed-curvature land leave out the involute's flank curvature over the flank length it fits,
  // which grows with the blur, and that error repeats on every tooth (a radius, and on a partial
  // outline a centre, not noise). Calibrated on bench_gear_trust's Gaussian σ 2–3 px rows at
  // 6 frames per tilt: with b = 0.01 the σ 2 px row's error/σ was 1.57 RMS and one frame
  // silently wrong at 3.3σ.
  double model_sigma_per_blur_whole_tip_px = 0.02;
  // A direction-dependent blur (motion, astigmatism) biases corners differently around the turn:
  // the spread of the flanks' fitted widths (10th to 90th percentile, px) times this.
  double model_sigma_per_anisotropy = 0.06;
  // The same where the edge fits' bands were sized from the blur: the bands then hold both
  // plateaus of every edge and the corners no longer follow the edges' direction (a 7 px smear
  // at full scale: 0.015 px RMS against the true conic, a once-per-half-turn pattern of
  // < 0.005 px, against 0.25 px with the fixed band).
  double model_sigma_per_anisotropy_sized_bands = 0.01;
  // With the anisotropic whole-tooth-tip model: its Gaussian stands for a PSF of any shape (a
  // smear is a line segment, not a Gaussian), and the shapes' difference biases corners by their
  // edges' direction relative to the smear — a pattern around the turn, not noise. Per px of
  // major − minor σ, calibrated on bench_gear_trust's 10 px motion row (error/σ ≤ 2 there).
  double model_sigma_per_psf_anisotropy = 0.04;
  // The same where that PSF was fitted as the segment a linear smear is (smear_blur_model): the
  // shapes then agree, and what is left is the pixel footprint's and the lens's stand-in (corners
  // within ~0.01 px of the truth on the unit test's tip against W's 0.04–0.06 px); calibrated on
  // the same row (err/σ RMS 0.97, at most 2.75 there; 0.04 gave 0.56 and 1.76).
  double model_sigma_per_smear_anisotropy = 0.01;
  // The whole-tooth-tip model fits one Gaussian PSF shape for the frame (isotropic or, where the
  // teeth show it, anisotropic) with a σ per tooth: a spread of the teeth's σ beyond this fraction
  // of their median is a blur the model does not describe, and is refused.
  double max_relative_anisotropy = 0.15;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct IntegrityCheck {
  std::string name;
  bool passed = true;
  bool refuses = true;  // a failed check that refuses makes the frame ok = false
  double value = 0.0;
  double limit = 0.0;
  std::string detail;
};

// The tooth phase of corners at angles `phi` (rad, on the measured plane) whose sides (+1: the
// land leaves towards increasing image angle, TipCorner::side) are known: the tooth centres are
// φ + o·s·ψ, with o = ±1 the sense of φ relative to the image angle (PlaneOrientation) and ψ the
// tip half angle; the coherence |mean exp(i z (φ + o·s·ψ))| maximised over ψ ∈ [0, π/z). The
// orientation must be known, not fitted: (o, ψ) and (−o, π/z − ψ) give the same coherence, and
// only the sides tell the tip land from the tooth gap.
struct ToothPhaseFit {
  double coherence = 0.0;
  double half_angle_rad = 0.0;
  int orientation = 1;
};
ToothPhaseFit FitToothPhase(const std::vector<double>& phi, const std::vector<int>& side, int teeth,
                            int orientation);
// +1 when φ on the plane increases with the image angle about `image_center` (ideal pixels).
int PlaneOrientation(const std::vector<double>& phi, const std::vector<Eigen::Vector2d>& ideal,
                     const Eigen::Vector2d& image_center);

// Arcs of the circle (angles in rad) longer than min_gap_rad without any of `phi`.
struct AngularCoverage {
  double largest_gap_rad = 0.0;
  std::vector<std::array<double, 2>> uncovered;  // [begin, end] in (−π, π], end may wrap
};
AngularCoverage AngularCoverageOf(std::vector<double> phi, double min_gap_rad);

// Lag-1 autocorrelation of `values` in the given order (treated as a closed loop).
double Lag1Autocorrelation(const std::vector<double>& values);

struct GearIntegrityInput {
  const GearSpec* gear = nullptr;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  std::vector<CirclePose> candidates;  // the chosen one first; both while ambiguous
  std::vector<Eigen::Vector2d> used_ideal;
  std::vector<int> used_side;
  std::vector<double> used_residual_px;      // signed (outside > 0), in the order of used_ideal
  std::vector<double> rejected_residual_px;  // signed, of the corners the robust fit rejected
  Conic conic_ideal = Conic::Zero();
  EllipseParams ellipse_ideal;
  double ellipse_outside_frame = 0.0;  // fraction of the ellipse outside the frame
  double blur_px = 0.0;                // median measured edge spread of the used corners
  double tip_land_px = 0.0;            // the tip land the detector used, in pixels
  double blur_anisotropy_px = 0.0;     // 90th − 10th percentile of the fitted edge widths
  // The edge fits' bands and starts were sized from each arm's measured blur
  // (EdgeIntersectionOptions::blur_sigmas > 0).
  bool edge_bands_from_blur = false;
  bool whole_tooth_tip_model = false;  // corners from the whole-tooth-tip model
  // ... fitted with the frame's anisotropic PSF (a motion smear); blur_px and the widths' spread
  // are then the teeth's isotropic parts, what the anisotropic PSF leaves unexplained.
  bool anisotropic_blur_model = false;
  // ... and that PSF is a linear smear (segment ⊗ Gaussian), not W's Gaussian.
  bool smear_blur_model = false;
  double blur_major_px = 0.0;  // the PSF's widest σ (0: blur_px is all there is)
  double blur_minor_px = 0.0;  // and its narrowest (with anisotropic_blur_model)
  double contrast_to_noise = 0.0;
  double residual_sigma_px = 0.0;
  double predicted_sigma_px = 0.0;  // median predicted corner σ (0: the corners carry none)
};

struct GearIntegrity {
  std::vector<IntegrityCheck> checks;
  std::string refused_by;  // name of the first failed refusing check
  double largest_gap_deg = 0.0;
  std::vector<std::array<double, 2>> uncovered_arcs_deg;
  double teeth_coherence = 0.0, neighbour_coherence = 0.0;
  int strongest_teeth = 0;          // the count among z − 2 … z + 2 with the highest coherence
  double tip_half_angle_rad = 0.0;  // measured (0 when not measurable)
  double residual_lag1 = 0.0;
  double residual_excess = 0.0;  // residual σ / predicted corner σ (0 when not predicted)
  double sigma_inflation = 1.0;  // applied to the residual σ before the model term
  double model_sigma_px = 0.0;   // added in quadrature
  int teeth_off_circle = 0;
  bool ok() const { return refused_by.empty(); }
  std::string message() const;  // "check 'coverage': ..." for the refusing check
};

GearIntegrity AssessGearIntegrity(const GearIntegrityInput& in,
                                  const GearIntegrityOptions& options);

// Angle of each ideal pixel's point on the candidate's plane, about its centre (rad), from
// e1 = normal.unitOrthogonal() towards e2 = normal × e1.
std::vector<double> AnglesOnPlane(const CirclePose& pose, const Eigen::Matrix3d& K,
                                  const std::vector<Eigen::Vector2d>& ideal);

}  // namespace circlemetry
