// Corners of a digital curve by curvature scale space (CSS), as improved in Kong et al. 2021 §1.1
// on top of Mokhtarian & Suomela 1998 and He & Yung 2004 (docs/algorithms.md#css-corners).
//
//   1. curvature κ(u, σ_high) of the Gaussian-smoothed curve (eq. 1–3) at a large scale, where
//      pixel staircase and noise are gone;
//   2. candidates: local maxima of |κ| that pass two adaptive tests on their region of support
//      (ROS, between the neighbouring |κ| minima): |κ| ≥ C · mean_ROS |κ| (He & Yung, rejects round
//      corners) and |κ| ≥ k · max(neighbouring minima) (Mokhtarian's ratio; the paper's step 4);
//   3. angle test: a candidate whose two arms meet at more than `max_angle_deg` is a false corner;
//      repeated until stable, because removing one corner widens its neighbours' arms;
//   4. localisation: track each corner to the nearest |κ| maximum at σ_low; drop it when it moves
//      more than t1 pixels (the paper's step 5: a corner that moves that far is not a sharp one);
//   5. drop corners closer than t2 to a gap-filling connection point (the paper's step 6), which
//      are artefacts of the contour repair rather than features of the object.
//
// The curve is parametrised by sample index (8-connected chains: steps of 1 or √2 px); σ are in
// samples. Closed curves wrap around; open ones are padded by point reflection about their ends.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace circlemetry {

struct CssOptions {
  double sigma_high = 3.0;       // detection scale (samples)
  double sigma_low = 1.0;        // localisation scale (samples)
  double ros_ratio_c = 1.5;      // He & Yung's C: |κ| ≥ C · mean |κ| over the ROS
  double minima_ratio_k = 2.0;   // |κ| ≥ k · larger neighbouring minimum (Mokhtarian)
  double min_curvature = 0.0;    // absolute floor on |κ(σ_high)| (1/px); 0 = none
  double max_angle_deg = 162.0;  // corners with a flatter angle are rejected
  int max_arm_samples = 20;      // arm length used for the angle test
  double t1_px = 2.0;            // max displacement between σ_high and σ_low localisation
  double t2_px = 3.0;            // min distance to a gap-filling connection point

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct CssCorner {
  int index = 0;                // sample index on the curve (σ_low localisation)
  Eigen::Vector2d position;     // the curve sample at `index` (pixels)
  double curvature = 0.0;       // signed κ(σ_low) at index (1/px; sign depends on direction)
  double curvature_high = 0.0;  // signed κ(σ_high) at the detection index
  double angle_deg = 0.0;       // angle between the two arms (180 = straight)
};

// Curvature κ(u, σ) of the smoothed curve at every sample (eq. 3). Curves shorter than 3 samples
// give an empty result.
std::vector<double> CurveCurvature(const std::vector<Eigen::Vector2d>& curve, bool closed,
                                   double sigma);

// Corners of one curve. `connection_points` are the gap-filling joints (may be empty).
std::vector<CssCorner> DetectCssCorners(const std::vector<Eigen::Vector2d>& curve, bool closed,
                                        const CssOptions& options = {},
                                        const std::vector<Eigen::Vector2d>& connection_points = {});

}  // namespace circlemetry
