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
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/metrology/addendum_detector.h"

namespace circlemetry {

// Φ₂(h, k; ρ) = P(X < h, Y < k) for standard normals of correlation ρ, |ρ| ≤ 0.95.
double BivariateNormalCdf(double h, double k, double rho);

struct ToothTipFitOptions {
  double flank_length_px = 14.0;  // how far down the flanks the patch reaches
  double initial_lean_rad = 0.35;  // β of both flanks at the start (the fit moves it)
  int max_iterations = 20;
  double max_corner_shift_px = 6.0;  // from the starting corners
  double min_contrast = 10.0;        // |b| in raw grey levels
  int threads = 0;  // RefineTipCornersByToothModel: teeth on this many (0 = DefaultThreadCount())
};

struct ToothTipFit {
  bool ok = false;
  std::string reason;
  Eigen::Vector2d low_corner = Eigen::Vector2d::Zero();   // the corner the start called `low`
  Eigen::Vector2d high_corner = Eigen::Vector2d::Zero();
  double sigma_px = 0.0;   // fitted PSF σ (without the pixel footprint)
  double rms = 0.0;        // grey-level residual RMS
  double contrast = 0.0;   // b: part minus background level (raw grey levels)
  // Predicted σ of the land's radial position (px) from the fit's covariance, rms²·(JᵀJ)⁻¹: the
  // precision the two corners should show on the fitted conic.
  double radial_sigma_px = 0.0;
  int pixels = 0;
};

// `low` and `high`: rough positions of the tooth's two tip corners (e.g. the edge-intersection
// corners, biased by the blur); `outward`: unit radial direction at the tooth; `curvature`: of the
// tip circle at the tooth (1/px); `initial_sigma_px`: a blur estimate (sizes the patch and starts
// the fit). `image` CV_8UC1 or CV_16UC1.
ToothTipFit FitToothTip(const cv::Mat& image, const Eigen::Vector2d& low, const Eigen::Vector2d& high,
                        const Eigen::Vector2d& outward, double curvature, double initial_sigma_px,
                        const ToothTipFitOptions& options = {});

// Both tip corners of every tooth that shows at least one detected corner, refined by FitToothTip.
// Each corner guesses its tooth's centre half a land (`tip_land_px`) along the land from it (its
// side says which way); corners whose guesses agree are one tooth, so a tooth counts once whether
// CSS found both of its corners or — as under heavy blur, where the ends of a short land merge —
// one. Teeth the model cannot fit are dropped. `tip`: the tip ellipse (distorted pixels), which
// gives each tooth's outward direction and land curvature; `sigma_px`: the blur the edge fits
// measured. The corners get side +1 (low angle) and −1, their angle, the model's σ as
// edge_width_px and its |b| as edge_contrast.
std::vector<TipCorner> RefineTipCornersByToothModel(const cv::Mat& image,
                                                    const std::vector<TipCorner>& corners,
                                                    const EllipseParams& tip, double tip_land_px,
                                                    double sigma_px,
                                                    const ToothTipFitOptions& options = {});

}  // namespace circlemetry
