#include "circlemetry/metrology/gear_integrity.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <cstdio>

#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/robust_statistics.h"

namespace circlemetry {
namespace {

constexpr double kDeg = 180.0 / kPi;

std::string Fmt(const char* format, double a, double b = 0.0, double c = 0.0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, format, a, b, c);
  return buf;
}

double Coherence(const std::vector<double>& phi, const std::vector<int>& side, int z, double psi,
                 int orientation) {
  std::complex<double> sum = 0;
  for (size_t i = 0; i < phi.size(); ++i)
    sum += std::polar(1.0, z * (phi[i] + orientation * side[i] * psi));
  return phi.empty() ? 0.0 : std::abs(sum) / phi.size();
}

// Coherence for the coarse grid, from the corners' phases summed once per side s: the sum is
// Σ_s exp(i z o s ψ) · Σ_{corners of side s} exp(i z φ), so a ψ costs one complex exponential per
// side instead of one per corner (~200). Equal to Coherence up to rounding, which is enough to
// pick the grid's best cell; the refinement compares values closer than that and keeps the
// per-corner sum, so the fitted half angle stays what it was (it sizes the edge fits' arms when
// the frame is measured again with it).
class GridCoherence {
 public:
  GridCoherence(const std::vector<double>& phi, const std::vector<int>& side, int z) : z_(z) {
    n_ = phi.size();
    for (size_t i = 0; i < phi.size(); ++i) {
      auto it = std::find_if(by_side_.begin(), by_side_.end(),
                             [&](const auto& e) { return e.first == side[i]; });
      if (it == by_side_.end()) it = by_side_.insert(by_side_.end(), {side[i], 0.0});
      it->second += std::polar(1.0, z * phi[i]);
    }
  }
  double operator()(double psi, int orientation) const {
    std::complex<double> sum = 0;
    for (const auto& [s, phases] : by_side_)
      sum += std::polar(1.0, z_ * orientation * s * psi) * phases;
    return n_ == 0 ? 0.0 : std::abs(sum) / n_;
  }

 private:
  int z_ = 0;
  size_t n_ = 0;
  std::vector<std::pair<int, std::complex<double>>> by_side_;
};

// The corners' systematic error floor (px), GearIntegrityOptions. `with_psf_shape`: with the
// term for an anisotropic PSF's shape. That term is sized to cover what a smooth pattern of a few
// hundredths of a pixel does to the conic, not the pattern's own size, so it must not hide a
// structured residual from residual_structure (a 10°-tilted, 40 %-hidden 10 px smear with mixed
// faces: lag-1 0.85 on 0.08 px residuals, 5.9 mm off, passed with it).
double ModelSigma(const GearIntegrityInput& in, const GearIntegrityOptions& o,
                  bool with_psf_shape) {
  const double psf_anisotropy = in.anisotropic_blur_model && with_psf_shape
                                    ? std::max(0.0, in.blur_major_px - in.blur_minor_px)
                                    : 0.0;
  const double per_anisotropy = in.edge_bands_from_blur ? o.model_sigma_per_anisotropy_sized_bands
                                                        : o.model_sigma_per_anisotropy;
  const double per_psf_anisotropy =
      in.smear_blur_model ? o.model_sigma_per_smear_anisotropy : o.model_sigma_per_psf_anisotropy;
  const double per_blur =
      in.whole_tooth_tip_model ? o.model_sigma_per_blur_whole_tip_px : o.model_sigma_per_blur_px;
  return o.model_sigma_px + per_blur * in.blur_px + per_anisotropy * in.blur_anisotropy_px +
         per_psf_anisotropy * psf_anisotropy;
}

}  // namespace

ToothPhaseFit FitToothPhase(const std::vector<double>& phi, const std::vector<int>& side, int teeth,
                            int orientation) {
  ToothPhaseFit best;
  best.orientation = orientation;
  if (phi.empty() || teeth < 1) return best;
  // A coarse grid over ψ, then golden-section refinement of the best cell: the coherence is
  // smooth in ψ with one maximum per orientation near the true half angle.
  const GridCoherence grid(phi, side, teeth);
  const double psi_max = kPi / teeth;
  const int steps = 48;
  for (int o : {+1, -1}) {
    if (o != orientation) continue;
    for (int k = 0; k < steps; ++k) {
      const double psi = psi_max * k / steps;
      const double c = grid(psi, o);
      if (c > best.coherence) best = {c, psi, o};
    }
  }
  if (best.coherence > 0.0)
    best.coherence = Coherence(phi, side, teeth, best.half_angle_rad, best.orientation);
  double lo = std::max(0.0, best.half_angle_rad - psi_max / steps);
  double hi = std::min(psi_max, best.half_angle_rad + psi_max / steps);
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 30; ++it) {
    const double a = hi - g * (hi - lo), b = lo + g * (hi - lo);
    if (Coherence(phi, side, teeth, a, best.orientation) >
        Coherence(phi, side, teeth, b, best.orientation))
      hi = b;
    else
      lo = a;
  }
  const double psi = 0.5 * (lo + hi);
  const double c = Coherence(phi, side, teeth, psi, best.orientation);
  if (c >= best.coherence) {
    best.coherence = c;
    best.half_angle_rad = psi;
  }
  return best;
}

AngularCoverage AngularCoverageOf(std::vector<double> phi, double min_gap_rad) {
  AngularCoverage cov;
  if (phi.empty()) {
    cov.largest_gap_rad = 2 * kPi;
    return cov;
  }
  for (double& f : phi) f = std::remainder(f, 2 * kPi);
  std::sort(phi.begin(), phi.end());
  for (size_t i = 0; i < phi.size(); ++i) {
    const double a = phi[i];
    const double b = i + 1 < phi.size() ? phi[i + 1] : phi[0] + 2 * kPi;
    const double gap = b - a;
    cov.largest_gap_rad = std::max(cov.largest_gap_rad, gap);
    if (gap > min_gap_rad) cov.uncovered.push_back({a, std::remainder(b, 2 * kPi)});
  }
  return cov;
}

double Lag1Autocorrelation(const std::vector<double>& v) {
  const size_t n = v.size();
  if (n < 4) return 0.0;
  double mean = 0;
  for (double x : v) mean += x;
  mean /= n;
  double num = 0, den = 0;
  for (size_t i = 0; i < n; ++i) {
    const double a = v[i] - mean, b = v[(i + 1) % n] - mean;
    num += a * b;
    den += a * a;
  }
  return den > 0 ? num / den : 0.0;
}

int PlaneOrientation(const std::vector<double>& phi, const std::vector<Eigen::Vector2d>& ideal,
                     const Eigen::Vector2d& image_center) {
  double votes = 0;
  for (size_t i = 0; i + 1 < phi.size(); ++i) {
    const Eigen::Vector2d a = ideal[i] - image_center, b = ideal[i + 1] - image_center;
    const double d_image = std::atan2(a.x() * b.y() - a.y() * b.x(), a.dot(b));
    const double d_plane = std::remainder(phi[i + 1] - phi[i], 2 * kPi);
    votes += d_image * d_plane;
  }
  return votes >= 0 ? +1 : -1;
}

std::vector<double> AnglesOnPlane(const CirclePose& pose, const Eigen::Matrix3d& K,
                                  const std::vector<Eigen::Vector2d>& ideal) {
  const Eigen::Matrix3d K_inv = K.inverse();
  const Eigen::Vector3d e1 = pose.normal.unitOrthogonal(), e2 = pose.normal.cross(e1);
  std::vector<double> phi;
  phi.reserve(ideal.size());
  for (const auto& p : ideal) {
    const Eigen::Vector3d d = K_inv * Eigen::Vector3d(p.x(), p.y(), 1.0);
    const Eigen::Vector3d X =
        d * (pose.normal.dot(pose.center_mm) / pose.normal.dot(d)) - pose.center_mm;
    phi.push_back(std::atan2(X.dot(e2), X.dot(e1)));
  }
  return phi;
}

std::string GearIntegrity::message() const {
  for (const IntegrityCheck& c : checks)
    if (c.name == refused_by)
      return "integrity check '" + c.name + "' refused the frame: " + c.detail;
  return "";
}

GearIntegrity AssessGearIntegrity(const GearIntegrityInput& in, const GearIntegrityOptions& o) {
  o.Validate();
  GearIntegrity out;
  const GearSpec& gear = *in.gear;
  const int z = gear.teeth;
  auto add = [&](IntegrityCheck c) {
    if (!c.passed && c.refuses && out.refused_by.empty()) out.refused_by = c.name;
    out.checks.push_back(std::move(c));
  };

  // Image formation first: outside the envelope nothing after it is trustworthy.
  {
    const double limit = in.tip_land_px > 0
                             ? std::min(o.max_blur_px, in.tip_land_px / o.min_land_per_blur)
                             : o.max_blur_px;
    // An anisotropic PSF is as wide as its widest direction: that is what reaches across a land.
    const double blur = std::max(in.blur_px, in.blur_major_px);
    IntegrityCheck c{"blur", blur <= limit, true, blur, limit, ""};
    c.detail = Fmt("measured edge spread sigma %.2f px, supported up to %.2f px at this scale",
                   blur, limit) +
               Fmt(" (at most %.1f px; the %.1f px tip land needs sigma <= land / 7)",
                   o.max_blur_px, in.tip_land_px);
    add(c);
  }
  if (in.whole_tooth_tip_model) {
    const double rel = in.blur_px > 0 ? in.blur_anisotropy_px / in.blur_px : 0.0;
    IntegrityCheck c{"blur_isotropy",
                     rel <= o.max_relative_anisotropy,
                     true,
                     rel,
                     o.max_relative_anisotropy,
                     ""};
    c.detail = in.anisotropic_blur_model
                   ? Fmt("with the frame's anisotropic PSF fitted, the teeth's blur still varies "
                         "by %.0f %% of its %.2f px around the turn: a blur the whole-tooth-tip "
                         "model does not describe (at most %.0f %%)",
                         100 * rel, in.blur_px, 100 * o.max_relative_anisotropy)
                   : Fmt("the teeth's fitted blur varies by %.0f %% of its %.2f px around the "
                         "turn: a direction-dependent blur that the whole-tooth-tip model does "
                         "not describe (at most %.0f %%)",
                         100 * rel, in.blur_px, 100 * o.max_relative_anisotropy);
    add(c);
  }
  {
    IntegrityCheck c{"contrast",
                     in.contrast_to_noise >= o.min_contrast_to_noise,
                     true,
                     in.contrast_to_noise,
                     o.min_contrast_to_noise,
                     ""};
    c.detail = Fmt("edge contrast is %.1f times the grey-level noise (need %.0f)",
                   in.contrast_to_noise, o.min_contrast_to_noise);
    add(c);
  }

  const CirclePose& chosen = in.candidates.front();
  const std::vector<double> phi = AnglesOnPlane(chosen, in.K, in.used_ideal);
  const double pitch = 2 * kPi / z;
  {
    const AngularCoverage cov = AngularCoverageOf(phi, 1.5 * pitch);
    out.largest_gap_deg = cov.largest_gap_rad * kDeg;
    for (const auto& arc : cov.uncovered)
      out.uncovered_arcs_deg.push_back({arc[0] * kDeg, arc[1] * kDeg});
    IntegrityCheck c{"coverage",
                     out.largest_gap_deg <= o.max_uncovered_arc_deg,
                     true,
                     out.largest_gap_deg,
                     o.max_uncovered_arc_deg,
                     ""};
    c.detail =
        Fmt("the used corners leave %.0f deg of the addendum circle uncovered (at most %.0f "
            "deg allowed: a frame cut, an occluder or a fixture)",
            out.largest_gap_deg, o.max_uncovered_arc_deg);
    add(c);
  }
  {
    IntegrityCheck c{
        "frame_border", in.ellipse_outside_frame <= 0.0, false, in.ellipse_outside_frame, 0.0, ""};
    c.detail = Fmt("%.0f %% of the addendum ellipse lies outside the frame",
                   100 * in.ellipse_outside_frame);
    add(c);
  }

  // Tooth count: z must beat z ± 1 and z ± 2 on the candidate whose plane shows the teeth best.
  // About a wrong centre the angles carry a once-per-turn modulation of amplitude A ≈ z·d/r that
  // spreads the coherence over z ± n as |J_n(A)|; that spread is symmetric, so a count one off
  // never wins there by the margin, while on the right plane it drifts a full pitch per turn.
  // On a short arc even the right count cannot beat its neighbours by much: with the tooth centres
  // θ_k exactly z-periodic, C(z + n) ≈ |mean exp(i n θ_k)| =: Ā_n (0 over a whole turn, 0.7–0.8
  // over 160°), so the best ratio the arc can show is 1/Ā_n. The margin asked against z + n is then
  // half of that excess, up to teeth_neighbour_margin: a count one off (then C(z) ≈ Ā·C(true))
  // still loses outright, and over a whole turn the margin is the full one.
  {
    double best_score = -1, worst_ratio = 0, worst_at_z = 0, worst_neighbour = 0;
    double worst_margin = o.teeth_neighbour_margin;
    int worst_neighbour_z = z;
    double psi_measured = 0.0;
    for (size_t k = 0; k < in.candidates.size(); ++k) {
      const std::vector<double> f =
          k == 0 ? phi : AnglesOnPlane(in.candidates[k], in.K, in.used_ideal);
      const int sense = PlaneOrientation(f, in.used_ideal, in.ellipse_ideal.center());
      const ToothPhaseFit at_z = FitToothPhase(f, in.used_side, z, sense);
      std::complex<double> arc1 = 0, arc2 = 0;
      for (size_t i = 0; i < f.size(); ++i) {
        const double theta = f[i] + sense * in.used_side[i] * at_z.half_angle_rad;
        arc1 += std::polar(1.0, theta);
        arc2 += std::polar(1.0, 2 * theta);
      }
      const double n = std::max<double>(1, f.size());
      const double arc[3] = {0.0, std::abs(arc1) / n, std::abs(arc2) / n};
      // The neighbour that comes closest to its margin decides.
      double neighbour = 0.0, margin = o.teeth_neighbour_margin, ratio = 1e9;
      int neighbour_z = z;
      for (int dz : {-2, -1, 1, 2}) {
        if (z + dz < 6) continue;
        const double c = FitToothPhase(f, in.used_side, z + dz, sense).coherence;
        const double a = std::max(arc[std::abs(dz)], 1e-9);
        const double m = std::min(o.teeth_neighbour_margin, 1.0 + 0.5 * (1.0 / a - 1.0));
        const double r = c > 0 ? at_z.coherence / c : 1e9;
        if (r / m < ratio / margin) {
          ratio = r;
          margin = m;
          neighbour = c;
          neighbour_z = z + dz;
        }
      }
      const double score = std::min(ratio / margin, at_z.coherence / o.min_teeth_coherence);
      if (score > best_score) {
        best_score = score;
        worst_ratio = ratio;
        worst_margin = margin;
        worst_at_z = at_z.coherence;
        worst_neighbour = neighbour;
        worst_neighbour_z = neighbour_z;
        psi_measured = at_z.half_angle_rad;
      }
    }
    out.teeth_coherence = worst_at_z;
    out.strongest_teeth = worst_neighbour > worst_at_z ? worst_neighbour_z : z;
    out.neighbour_coherence = worst_neighbour;
    // (o, ψ) and (−o, π/z − ψ) fit alike, so a sense read backwards (mixed corners) measures the
    // gap: a gear's tip land is narrower than its tip gap (wherever the spec's tooth is). On a
    // 10°-tilted bench frame of 22 px pitch with 40 % hidden a round read 0.74 of the pitch, and
    // the next round's arms, sized from it, lost 211 of 216 corners; its complement was the
    // spec's land to 1 %.
    const double half_pitch = 0.5 * kPi / z;
    if (psi_measured > half_pitch && gear.TipHalfAngle() < half_pitch)
      psi_measured = kPi / z - psi_measured;
    out.tip_half_angle_rad = psi_measured;
    IntegrityCheck c{"teeth_count",
                     worst_at_z >= o.min_teeth_coherence && worst_ratio >= worst_margin,
                     true,
                     worst_at_z,
                     o.min_teeth_coherence,
                     ""};
    c.detail = "gear spec does not match the image: the tip corners repeat with coherence " +
               Fmt("%.2f", worst_at_z) + " at the spec's " + std::to_string(z) + " teeth and " +
               Fmt("%.2f", worst_neighbour) + " at " + std::to_string(worst_neighbour_z) +
               " (need >= " + Fmt("%.2f", o.min_teeth_coherence) + " and " +
               Fmt("%.2fx", worst_margin) + " that count, what the corners' arc allows of " +
               Fmt("%.2fx)", o.teeth_neighbour_margin);
    add(c);
  }
  {
    const double spec_psi = gear.TipHalfAngle();
    const double mismatch = spec_psi > 0 ? out.tip_half_angle_rad / spec_psi - 1.0 : 0.0;
    IntegrityCheck c{"tip_land",
                     std::abs(mismatch) <= o.max_tip_land_mismatch,
                     false,
                     std::abs(mismatch),
                     o.max_tip_land_mismatch,
                     ""};
    c.detail =
        Fmt("tip land measured %.3f deg wide, the spec's tooth gives %.3f deg (%+.0f %%: "
            "check pressure_angle_deg, profile_shift, module_mm)",
            2 * out.tip_half_angle_rad * kDeg, 2 * spec_psi * kDeg, 100 * mismatch);
    add(c);
  }

  // Residual structure in the order around the circle.
  {
    std::vector<size_t> order(phi.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return phi[a] < phi[b]; });
    std::vector<double> r;
    for (size_t i : order) r.push_back(in.used_residual_px[i]);
    out.residual_lag1 = Lag1Autocorrelation(r);
    const double rho = std::clamp(out.residual_lag1, 0.0, 0.95);
    out.sigma_inflation = std::sqrt((1 + rho) / (1 - rho));
    // A pattern far below the model term is covered by it: very precise corners (the whole-tip
    // model's ~0.01 px) show the smallest systematic ripple as correlation.
    const double model_sigma = ModelSigma(in, o, /*with_psf_shape=*/false);
    const bool significant = in.residual_sigma_px > model_sigma;
    IntegrityCheck c{"residual_structure",
                     out.residual_lag1 <= o.max_residual_lag1 || !significant,
                     true,
                     out.residual_lag1,
                     o.max_residual_lag1,
                     ""};
    c.detail =
        Fmt("neighbouring corners' residuals correlate %.2f (a pattern, not noise: mixed "
            "faces, a deformed part or unmodelled blur; sigma widened %.2fx)",
            out.residual_lag1, out.sigma_inflation);
    add(c);
  }
  if (in.predicted_sigma_px > 0) {
    out.residual_excess = in.residual_sigma_px / in.predicted_sigma_px;
    // Scatter beyond the corners' precision is an error the model does not describe (a face
    // partly mixed in): below the refusal it widens σ, by half the excess.
    out.sigma_inflation = std::max(out.sigma_inflation, 0.5 * out.residual_excess);
    IntegrityCheck c{"corner_agreement",
                     out.residual_excess <= o.max_residual_excess,
                     true,
                     out.residual_excess,
                     o.max_residual_excess,
                     ""};
    c.detail =
        Fmt("the corners scatter %.1f times their own precision about the fitted ellipse "
            "(%.3f vs %.3f px: not one gear face?)",
            out.residual_excess, in.residual_sigma_px, in.predicted_sigma_px);
    add(c);
  }
  {
    // Rejected corners well inside the fitted conic, within the tooth depth: teeth that do not
    // reach the addendum circle.
    const double depth_px =
        (1.0 - gear.EffectiveRootDiameter() / gear.addendum_diameter_mm) * in.ellipse_ideal.a;
    const double tol = std::max(6.0 * in.residual_sigma_px, 0.5);
    for (const double r : in.rejected_residual_px) {
      const double inside_px = -r;
      if (inside_px > tol && inside_px < 0.8 * depth_px) ++out.teeth_off_circle;
    }
    const double limit = std::max(3.0, 0.1 * in.used_ideal.size());
    IntegrityCheck c{"teeth_off_circle",
                     out.teeth_off_circle <= limit,
                     false,
                     static_cast<double>(out.teeth_off_circle),
                     limit,
                     ""};
    c.detail = std::to_string(out.teeth_off_circle) +
               " tip corners lie inside the fitted addendum circle (worn, deformed or foreign "
               "teeth?)";
    add(c);
  }
  out.model_sigma_px = ModelSigma(in, o, /*with_psf_shape=*/true);
  return out;
}

void GearIntegrityOptions::Validate() const {
  const OptionChecks check("gear integrity options");
  check.Within(max_uncovered_arc_deg, 0.0, 360.0, "max_uncovered_arc_deg");
  check.Within(min_teeth_coherence, 0.0, 1.0, "min_teeth_coherence");
  check.Within(teeth_neighbour_margin, 0.0, 1e3, "teeth_neighbour_margin");
  check.Positive(max_tip_land_mismatch, "max_tip_land_mismatch");
  check.Positive(max_blur_px, "max_blur_px");
  check.NonNegative(min_land_per_blur, "min_land_per_blur");
  check.NonNegative(min_contrast_to_noise, "min_contrast_to_noise");
  check.Positive(max_residual_excess, "max_residual_excess");
  check.Within(max_residual_lag1, 0.0, 1.0, "max_residual_lag1");
  check.NonNegative(model_sigma_px, "model_sigma_px");
  check.NonNegative(model_sigma_per_blur_px, "model_sigma_per_blur_px");
  check.NonNegative(model_sigma_per_blur_whole_tip_px, "model_sigma_per_blur_whole_tip_px");
  check.NonNegative(model_sigma_per_anisotropy, "model_sigma_per_anisotropy");
  check.NonNegative(model_sigma_per_psf_anisotropy, "model_sigma_per_psf_anisotropy");
  check.NonNegative(model_sigma_per_smear_anisotropy, "model_sigma_per_smear_anisotropy");
  check.NonNegative(model_sigma_per_anisotropy_sized_bands,
                    "model_sigma_per_anisotropy_sized_bands");
  check.Positive(max_relative_anisotropy, "max_relative_anisotropy");
}

}  // namespace circlemetry
