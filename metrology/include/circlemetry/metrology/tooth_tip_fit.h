// The two tip corners of a tooth from one model of the whole blurred tooth tip, for frames whose
// blur is too wide for the per-corner edge fits of subpixel_corner.h (those need the tip land clear
// of both corners' blur, σ ≲ land / 7: 1.6 px on a 1/4-scale 11 px land).
//
// The tooth tip is the region below the tip land and inside both flanks. In a local frame with x
// along the land and y outwards (radial), with signed distances d (> 0 inside) to the land
// (y = h − κx²/2, κ the tip circle's known curvature) and to the two flanks (straight lines
// through the corners C_L = (x_L, y_land(x_L)), C_R, leaning outwards by β_L, β_R), the fraction of
// a Gaussian PSF of σ that falls on the part is, exactly for straight edges whose flanks meet
// above the land (every tooth: it narrows outwards),
//
//   P = Φ(d0/σ) − Φ₂(d0/σ, −d1/σ; −sin β_L) − Φ₂(d0/σ, −d2/σ; −sin β_R),
//
// Φ₂ the bivariate normal CDF (the mass below the land but outside a flank). The pixel footprint
// adds 1/12 px² to σ². The image is I = a + b·P; h, x_L, x_R, β_L, β_R, a, b and σ are fitted by
// Levenberg–Marquardt with analytic derivatives (∂Φ₂/∂h = φ(h)·Φ((k − ρh)/√(1 − ρ²)),
// ∂Φ₂/∂ρ = φ₂(h, k; ρ)). The corners are the intersections of land and flanks — the virtual sharp
// corners, on the addendum circle — and need no part of the land to be free of blur.
//
// Anisotropic PSF (motion smear, astigmatism). A Gaussian of covariance Σ turns a half-plane
// with (unnormalised) normal g into Φ(d/σ_g), σ_g² = gᵀΣg, and a wedge into Φ₂ with the
// correlation −g0ᵀΣg1/(σ_g0 σ_g1): in coordinates whitened by Σ^{-1/2} the PSF is isotropic and
// lines stay lines, so the formula above holds there. Any 2×2 covariance is an isotropic part
// plus a traceless one, Σ = (σ² + 1/12) I + W, W = [[q, r], [r, −q]]. A smear (camera or part
// motion) is the same for every tooth while defocus may change across a tilted gear, so σ stays
// per tooth and W (two numbers) is the frame's: it is estimated jointly over all teeth — whose
// edges face every direction around the turn, while one tooth's three short edges pin its own Σ
// down only loosely — by Gauss–Newton on the normal equations of W with every tooth's own
// parameters eliminated (Schur complement), the teeth refitted after each step. A linear smear
// of length L is a segment of variance L²/12 along its direction, not a Gaussian; W is fitted,
// not derived from L (the least-squares Gaussian of a 10 px segment is ~15 % wider in σ than its
// variance says). A segment is symmetric, so straight edges stay unbiased; the corners' bias
// from its shape is measured in tests/cpp/metrology_tooth_tip_test.cc (0.04–0.06 px at 10 px).
//
// Linear smear. Where W is significant the frame's PSF is fitted again as what a linear smear
// is: a segment of length L along a direction θ (u = (cos θ, sin θ)), convolved with each
// tooth's isotropic Gaussian (σ_k² + 1/12),
//
//   P_smear(x) = (1/L) ∫_{−L/2}^{L/2} P(x − t·u) dt,
//
// P the formula above for the Gaussian alone (ρ = −sin β then, every edge blurred alike). The
// integral is an n-point Gauss–Legendre rule: the Gaussian keeps the integrand smooth on the
// scale of σe = √(σ_k² + 1/12), and n = 0.75·L/σe + 2 nodes put it within 1e-4 of the contrast
// (21 nodes for a 10 px smear through the pixel footprint and a 0.3 px lens). L and θ are the
// frame's, fitted jointly with every tooth's own parameters from W's reading (Levenberg–Marquardt
// on the arrowhead normal equations: each step eliminates the teeth, solves for (L, θ) and
// back-substitutes the teeth's steps). The segment model is kept where its weighted residual is
// below W's, which a smear's is and a Gaussian (astigmatic) PSF's is not; the corners are then
// within ~0.01 px of the truth on the unit test's tip where W left 0.04–0.06 px.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/metrology/addendum_detector.h"

namespace circlemetry {

// Φ₂(h, k; ρ) = P(X < h, Y < k) for standard normals of correlation ρ, |ρ| ≤ 0.9995 (clamped
// there). A strongly anisotropic PSF whitens a tooth into a sliver whose edges are nearly
// parallel, so |ρ| close to 1 is needed; error < 1e-7 throughout.
double BivariateNormalCdf(double h, double k, double rho);

// The frame's PSF as the whole-tooth-tip model found it.
struct ToothTipBlur {
  // Traceless excess W = [[q, r], [r, −q]] of the PSF covariance (px², image axes); every tooth's
  // covariance is (σ_k² + 1/12) I + W.
  double q = 0.0, r = 0.0;
  bool anisotropic = false;  // W was significant, and the returned corners were fitted with it
  double chi2 = 0.0;         // W's significance: Wᵀ·(its information)·W, 2 degrees of freedom
  // Principal σ of the PSF (px, without the pixel footprint) for the median tooth, and the major
  // axis' direction (deg from +x towards +y, [0, 180)); major = minor and direction 0 when
  // isotropic.
  double major_px = 0.0, minor_px = 0.0, direction_deg = 0.0;
  // √(12·(major² − minor²)): the length of a linear smear that would add this anisotropy; with
  // `smear`, the fitted segment's length (major² = minor² + L²/12, direction_deg its direction).
  double motion_length_px = 0.0;
  int teeth = 0;  // teeth the estimate used
  // The returned corners were fitted with the PSF as a segment ⊗ Gaussian (minor_px the
  // Gaussian part's σ for the median tooth), which fitted the teeth better than W.
  bool smear = false;
  // The segment model's weighted squared residual over W's, where it was tried (0 otherwise):
  // below 1 where the frame's PSF is a smear rather than a Gaussian.
  double smear_cost_ratio = 0.0;
};

// A linear motion smear: a segment of `length_px` along `direction_deg` (from +x towards +y).
struct ToothTipSmear {
  double length_px = 0.0;
  double direction_deg = 0.0;
};

struct ToothTipFitOptions {
  double flank_length_px = 14.0;   // how far down the flanks the patch reaches
  double initial_lean_rad = 0.35;  // β of both flanks at the start (the fit moves it)
  int max_iterations = 20;
  double max_corner_shift_px = 6.0;  // from the starting corners
  double min_contrast = 10.0;        // |b| in raw grey levels
  int threads = 0;  // RefineTipCornersByToothModel: teeth on this many (0 = DefaultThreadCount())
  // RefineTipCornersByToothModel: the gear's tooth count, to fit the teeth that no detected corner
  // points to as well, where they lie between found teeth at most max_gap_fill_pitches apart
  // (0 = only the teeth the corners show; MeasureGear passes the spec's count). Under heavy blur
  // CSS misses whole teeth, about half of them on a σ 3 px frame; longer gaps are an occluder,
  // the frame border or the far face, and filling 6 pitches let the far face's teeth pull a
  // bench frame's conic 6.3 mm off (docs/measure_gear.md, "Known limits").
  int teeth = 0;
  int max_gap_fill_pitches = 3;
  // RefineTipCornersByToothModel: estimate the frame's anisotropic PSF excess W and refit with
  // it when it is significant (χ² > min_anisotropy_chi2) and not negligible (|W| beyond
  // min_relative_anisotropy of the isotropic variance). The isotropic model's corner bias grows
  // about in proportion (0.42 px at 90 % in the unit test, so ~0.02 px at 5 %), and the Gaussian
  // rows of bench_gear_trust, whose W is noise and model error, stay isotropic below it.
  bool fit_anisotropy = true;
  int anisotropy_rounds = 6;
  double min_anisotropy_chi2 = 25.0;
  double min_relative_anisotropy = 0.05;
  // Where W is used, fit the PSF again as a linear smear (see above) and keep it where it fits
  // better, in at most smear_iterations joint steps from W's reading.
  bool fit_smear = true;
  int smear_iterations = 15;

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

enum class ToothTipFitStatus {
  kOk,
  kNotFitted,      // not run
  kPatchUnusable,  // too few pixels, no clear part and background levels, or too little contrast
  kMovedTooFar,    // the model moved a corner farther than max_corner_shift_px
  kNoLandWidth,    // the fitted tip land has no width
};
template <>
struct EnumNameTable<ToothTipFitStatus> {
  static constexpr std::string_view kWhat = "tooth-tip fit status";
  static constexpr std::array<std::pair<ToothTipFitStatus, std::string_view>, 5> kNames = {{
      {ToothTipFitStatus::kOk, "ok"},
      {ToothTipFitStatus::kNotFitted, "not_fitted"},
      {ToothTipFitStatus::kPatchUnusable, "patch_unusable"},
      {ToothTipFitStatus::kMovedTooFar, "moved_too_far"},
      {ToothTipFitStatus::kNoLandWidth, "no_land_width"},
  }};
};

struct ToothTipFit {
  ToothTipFitStatus status = ToothTipFitStatus::kNotFitted;
  std::string message;                                   // why not, when !ok()
  Eigen::Vector2d low_corner = Eigen::Vector2d::Zero();  // the corner the start called `low`
  Eigen::Vector2d high_corner = Eigen::Vector2d::Zero();
  // Fitted PSF σ (no footprint): its isotropic part with an anisotropic W, the Gaussian's under a
  // smear.
  double sigma_px = 0.0;
  double rms = 0.0;       // grey-level residual RMS
  double contrast = 0.0;  // b: part minus background level (raw grey levels)
  // Predicted σ of the land's radial position (px) from the fit's covariance, rms²·(JᵀJ)⁻¹: the
  // precision the two corners should show on the fitted conic.
  double radial_sigma_px = 0.0;
  int pixels = 0;
  bool ok() const { return status == ToothTipFitStatus::kOk; }
};

// `low` and `high`: rough positions of the tooth's two tip corners (e.g. the edge-intersection
// corners, biased by the blur); `outward`: unit radial direction at the tooth; `curvature`: of the
// tip circle at the tooth (1/px); `initial_sigma_px`: a blur estimate (sizes the patch and starts
// the fit). `image` CV_8UC1 or CV_16UC1. `excess_qr`: a known anisotropic excess W (q, r of
// ToothTipBlur, px²), fixed; zero is the isotropic model.
ToothTipFit FitToothTip(const cv::Mat& image, const Eigen::Vector2d& low,
                        const Eigen::Vector2d& high, const Eigen::Vector2d& outward,
                        double curvature, double initial_sigma_px,
                        const ToothTipFitOptions& options = {},
                        const Eigen::Vector2d& excess_qr = Eigen::Vector2d::Zero());

// FitToothTip with the PSF a linear smear ⊗ an isotropic Gaussian of fitted σ. With
// `fitted_smear` the smear's length and direction are fitted with the tooth (from `smear`) and
// returned there — one tooth's three edges, blurred by a segment, pin them down; otherwise
// `smear` is taken as it is. Throws InputError unless smear.length_px > 0.
ToothTipFit FitToothTipUnderSmear(const cv::Mat& image, const Eigen::Vector2d& low,
                                  const Eigen::Vector2d& high, const Eigen::Vector2d& outward,
                                  double curvature, double initial_sigma_px,
                                  const ToothTipSmear& smear,
                                  const ToothTipFitOptions& options = {},
                                  ToothTipSmear* fitted_smear = nullptr);

// Both tip corners of every tooth that shows at least one detected corner, refined by FitToothTip.
// Each corner guesses its tooth's centre half a land (`tip_land_px`) along the land from it (its
// side says which way); corners whose guesses agree are one tooth, so a tooth counts once whether
// CSS found both of its corners or — as under heavy blur, where the ends of a short land merge —
// one. Teeth the model cannot fit are dropped. `tip`: the tip ellipse (distorted pixels), which
// gives each tooth's outward direction and land curvature; `sigma_px`: the blur the edge fits
// measured. The corners get side +1 (low angle) and −1, their angle, the model's σ as
// edge_width_px and its |b| as edge_contrast. With options.fit_anisotropy the frame's PSF is
// estimated as well (see above) and returned in `blur` when given; edge_width_px is then each
// tooth's isotropic part σ_k, whose spread is what W does not explain (under a fitted smear
// √(σ_k² + L²/24), the PSF's mean variance less the footprint, as σ_k² is with W).
std::vector<TipCorner> RefineTipCornersByToothModel(const cv::Mat& image,
                                                    const std::vector<TipCorner>& corners,
                                                    const EllipseParams& tip, double tip_land_px,
                                                    double sigma_px,
                                                    const ToothTipFitOptions& options = {},
                                                    ToothTipBlur* blur = nullptr);

}  // namespace circlemetry
