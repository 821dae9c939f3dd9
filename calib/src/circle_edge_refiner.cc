#include "circlemetry/calib/circle_edge_refiner.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "circlemetry/core/option_checks.h"
#include "edge_profiles.h"

namespace circlemetry {
namespace {

using namespace edge_profiles;

double Perimeter(double a, double b) {  // Ramanujan's approximation, ample for ray counts
  const double h = (a - b) * (a - b) / ((a + b) * (a + b));
  return M_PI * (a + b) * (1 + 3 * h / (10 + std::sqrt(4 - 3 * h)));
}

// Fit with iterative rejection of points far (Sampson) from the conic.
EllipseFitResult RobustFit(std::vector<Eigen::Vector2d>* pts, const CircleEdgeOptions& opt) {
  EllipseFitResult fit = FitEllipse(*pts);
  for (int round = 0; round < 4 && fit.ok(); ++round) {
    const double limit = std::max(opt.outlier_floor_px, opt.outlier_factor * fit.rms_residual_px);
    std::vector<Eigen::Vector2d> kept;
    kept.reserve(pts->size());
    for (const auto& q : *pts) {
      if (std::abs(SampsonDistance(fit.conic, q)) <= limit) kept.push_back(q);
    }
    if (kept.size() == pts->size()) break;
    *pts = std::move(kept);
    fit = FitEllipse(*pts);
  }
  return fit;
}

// Small circles (docs/detection.md "Small circles"): the first moment of the contrast c(x) over
// the ellipse grown by `margin` (a pixel's weight falls from 1 to 0 across the last pixel, so that
// the window has no pixel-phase steps), with the background B(x) a plane fitted to the ring of
// width `ring` beyond it; c = 1 − v/B for a dark circle (multiplicative light: linear light moves
// nothing), c = B − v for a light one (its dark background carries no light to divide by). False
// when the window leaves the image or the ring is degenerate.
template <typename Pixel>
bool MomentCentre(const cv::Mat& img, const EllipseParams& e, double margin, double ring,
                  double sigma, bool dark, Eigen::Vector2d* out) {
  const Neighbour shape(e);
  const int reach = int(std::ceil(e.a + margin + 0.5 + ring)) + 1;
  const int x0 = int(std::floor(e.cx)) - reach, y0 = int(std::floor(e.cy)) - reach;
  const int x1 = int(std::floor(e.cx)) + reach, y1 = int(std::floor(e.cy)) + reach;
  if (x0 < 0 || y0 < 0 || x1 >= img.cols || y1 >= img.rows) return false;
  // Coordinates relative to the ellipse's centre keep the normal equations well conditioned.
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  int count = 0;
  for (int y = y0; y <= y1; ++y) {
    const Pixel* row = img.ptr<Pixel>(y);
    for (int x = x0; x <= x1; ++x) {
      const double d = shape.Distance(Eigen::Vector2d(x, y));
      if (d <= margin + 0.5 || d > margin + 0.5 + ring) continue;
      const Eigen::Vector3d f(1, x - e.cx, y - e.cy);
      ata += f * f.transpose();
      atb += f * double(row[x]);
      ++count;
    }
  }
  if (count < 12) return false;
  const Eigen::Vector3d plane = ata.ldlt().solve(atb);
  if (!plane.allFinite()) return false;
  // The same moment of the fitted ellipse's own image (a Gaussian edge of the measured width)
  // is what the window and the pixel grid make of a centre exactly at e's: subtracted, so that
  // only the image's departure from the fitted contour moves the centre.
  double sw = 0, sx = 0, sy = 0, mw = 0, mx = 0, my = 0;
  for (int y = y0; y <= y1; ++y) {
    const Pixel* row = img.ptr<Pixel>(y);
    for (int x = x0; x <= x1; ++x) {
      const double d = shape.Distance(Eigen::Vector2d(x, y));
      const double cover = std::clamp(margin + 0.5 - d, 0.0, 1.0);
      if (cover <= 0) continue;
      const double b = plane.dot(Eigen::Vector3d(1, x - e.cx, y - e.cy));
      if (dark && !(b > 0)) return false;
      const double c = dark ? 1 - row[x] / b : b - row[x];
      sw += cover * c;
      sx += cover * c * (x - e.cx);
      sy += cover * c * (y - e.cy);
      const double model = cover * 0.5 * std::erfc(d / (M_SQRT2 * sigma));
      mw += model;
      mx += model * (x - e.cx);
      my += model * (y - e.cy);
    }
  }
  if (!(std::abs(sw) > 0) || !(mw > 0)) return false;
  *out = e.center() + Eigen::Vector2d(sx / sw - mx / mw, sy / sw - my / mw);
  return out->allFinite();
}

template <typename Pixel>
CircleEdgeResult Refine(const cv::Mat& img, const EllipseParams& initial,
                        const CircleEdgeOptions& opt, double contrast_scale,
                        const std::vector<EllipseParams>& neighbours) {
  // Without neighbours, one clearance for the whole circle; with them, each profile stops at the
  // midpoint to the neighbour it runs into (docs/detection.md "Tight gaps").
  const bool per_ray = !neighbours.empty();
  std::vector<Neighbour> prepared;
  for (const EllipseParams& q : neighbours) prepared.emplace_back(q);
  std::vector<Neighbour> near;  // those within reach of one profile
  CircleEdgeResult res;
  EllipseParams e = initial;
  double half_window = opt.initial_half_window_px > 0 ? opt.initial_half_window_px
                                                      : std::max(opt.min_half_window_px, 0.2 * e.b);
  std::vector<double> buf;
  Patch<Pixel> patch;
  bool dark_circle = true;
  double model_sigma = 0;  // edge width of the neighbour model; none before the first pass
  const int passes = std::max(1, opt.passes);
  for (int pass = 0; pass < passes; ++pass) {
    if (!(e.a > 0 && e.b > 0) || !std::isfinite(e.cx) || !std::isfinite(e.cy)) {
      res.status = CircleEdgeStatus::kDiverged;
      res.message = "contour fit diverged";
      return res;
    }
    int rays = int(std::lround(Perimeter(e.a, e.b) * opt.rays_per_px));
    // The first pass only needs to find the edge for the narrow windows of the later ones.
    const bool coarse_pass = pass == 0 && passes > 1;
    if (coarse_pass) rays = int(std::lround(rays * opt.initial_ray_fraction));
    // Passes between the first and the last only re-centre the windows.
    if (pass > 0 && pass + 1 < passes) rays = int(std::lround(rays * opt.recentre_ray_fraction));
    rays = std::clamp(rays, opt.min_rays, opt.max_rays);
    rays += rays % 2;  // pairs of opposite normals keep the sampling centrally symmetric
    const bool first = pass == 0;
    const double inner = std::min(half_window, 0.7 * e.b);
    double outer = half_window;
    if (opt.outer_clearance_px > 0 && !per_ray) {
      outer = std::min(outer, std::max(opt.outer_clearance_px, 1.5));
    }
    // After the first pass the window is symmetric about the predicted edge, so plateau levels that
    // are a little short of the true ones shift nothing (docs/detection.md).
    const double w_in = first ? inner : std::min(inner, outer);
    const double w_out = first ? outer : std::min(inner, outer);
    // A coarse step only where the window is wide (≥ 64 samples across it remain); the short
    // windows of small circles keep the fine step, which their plateau estimates need.
    const double step =
        coarse_pass ? std::max(opt.step_px, std::min(opt.initial_step_px, (w_in + w_out) / 64.0))
                    : opt.step_px;
    const double ca = std::cos(e.angle_rad), sa = std::sin(e.angle_rad);
    // Every sample lies within a + max(w_in, w_out) of the centre (+1 for the bilinear neighbour);
    // with neighbours, the background is also read as far out as `outer`.
    const int reach = int(std::ceil(e.a + std::max(w_in, per_ray ? outer : w_out))) + 2;
    // The first pass's wide window usually holds the later ones: its copy is reused (every
    // sample lies within `reach` either way, so the values and the failures are the same), which
    // saves copying the same pixels again.
    const cv::Rect square = cv::Rect(int(std::floor(e.cx)) - reach, int(std::floor(e.cy)) - reach,
                                     2 * reach + 1, 2 * reach + 1) &
                            cv::Rect(0, 0, img.cols, img.rows);
    const cv::Rect held(patch.x0, patch.y0, patch.pixels.cols, patch.pixels.rows);
    if (pass == 0 || (square & held) != square) patch = Patch<Pixel>(img, square);
    std::vector<EdgeSample> samples;
    samples.reserve(rays);
    // Per ray: index into `samples` of a free profile, or into `truncated` (as −1 − index).
    std::vector<int> slot;
    std::vector<TruncatedProfile> truncated;
    std::vector<double> free_levels, all_levels, free_spreads, inner_spreads, far_levels;
    for (int k = 0; k < rays; ++k) {
      const double t = 2 * M_PI * k / rays;
      const double ct = std::cos(t), st = std::sin(t);
      const Eigen::Vector2d local(e.a * ct, e.b * st);
      const Eigen::Vector2d p(e.cx + ca * local.x() - sa * local.y(),
                              e.cy + sa * local.x() + ca * local.y());
      const Eigen::Vector2d nl(ct / e.a, st / e.b);
      Eigen::Vector2d n(ca * nl.x() - sa * nl.y(), sa * nl.x() + ca * nl.y());
      n.normalize();
      EdgeSample s;
      if (per_ray) {
        // Never shorter than this, whatever the neighbour estimates say: the edge must fit in.
        constexpr double kMinOuterPx = 0.75;
        // Only neighbours that can bound the profile or whose blur can reach it (it spans at
        // most 2·outer about p; the distance is first order, hence the margin).
        near.clear();
        for (const Neighbour& q : prepared) {
          if (q.Distance(p) < 4 * outer + 6 * model_sigma + 1) near.push_back(q);
        }
        const double free_to = EquidistantPoint(p, n, near, outer);
        const double end = std::max(kMinOuterPx, std::min(w_out, free_to));
        if (free_to >= outer) {
          // The background as far out as the nominal window reaches, beyond a small circle's
          // symmetric window (whose outer plateau still sees its own blur).
          double level = 0;
          int count = 0;
          for (int j = 0; j < 4; ++j) {
            const Eigen::Vector2d x = p + (outer - j * step) * n;
            double v;
            if (patch.Sample(x.x(), x.y(), &v)) {
              level += v;
              ++count;
            }
          }
          if (count == 4) far_levels.push_back(level / count);
        }
        if (end < w_out) {
          TruncatedProfile t;
          // The inner plateau as deep as the circle allows: unlike a symmetric window, whose
          // plateau errors cancel, this one's enters the edge in full.
          const double deep = std::max(w_in, std::min(2 * outer, 0.95 * e.b));
          const double t_step = std::min(step, (deep + end) / 32);
          // The neighbours' blur is predicted from the edge width the previous pass measured.
          if (SampleTruncatedProfile(patch, p, n, deep, end, t_step, near, model_sigma, &t)) {
            slot.push_back(-1 - int(truncated.size()));
            all_levels.push_back(t.end_level());
            truncated.push_back(std::move(t));
          }
          continue;
        }
      }
      if (MeasureProfile(patch, p, n, w_in, w_out, step, &buf, &s)) {
        slot.push_back(samples.size());
        samples.push_back(s);
        free_levels.push_back(s.outer_level);
        all_levels.push_back(s.outer_level);
        free_spreads.push_back(s.spread);
      }
    }
    if (!truncated.empty()) {
      std::vector<double> steps;
      for (const auto& s : samples) steps.push_back(s.contrast);
      for (const auto& t : truncated) steps.push_back(t.end_level() - t.inner_level);
      const double direction = Median(steps) >= 0 ? 1.0 : -1.0;
      // Walled in (a hexagonal board's inner circles: even the rays through the interstices pass
      // within a blur width of two neighbours): each truncated profile's last sample predicts
      // the background through the edge model, v = bg − (bg − inner)·k with k the coverage by
      // the neighbours and by this edge's own blur; the least covered half of them decides.
      std::vector<double> predicted = far_levels.size() >= 6 ? far_levels : free_levels;
      if (predicted.size() < 6 && model_sigma > 0) {
        std::vector<std::pair<double, double>> by_cover;
        for (const TruncatedProfile& t : truncated) {
          const double own = 0.5 * std::erfc(t.s_end() / (M_SQRT2 * t.sigma));
          const double k = t.f.back() + own;
          if (k < 0.5) by_cover.push_back({k, (t.v.back() - t.inner_level * k) / (1 - k)});
        }
        std::sort(by_cover.begin(), by_cover.end());
        const size_t half = std::min(by_cover.size(), std::max<size_t>(1, by_cover.size() / 2));
        for (size_t j = 0; j < half; ++j) predicted.push_back(by_cover[j].second);
      }
      // Whatever dark the free profiles meet (a circle that is no candidate) only lowers their
      // levels: the upper quartile, towards the background.
      const double background = predicted.size() >= 6
                                    ? QuantileAlong(predicted, 0.75, direction)
                                    : BackgroundLevel(free_levels, all_levels, direction);
      // Back into ray order, so that the point set keeps its opposite pairs in sequence.
      std::vector<EdgeSample> ordered;
      ordered.reserve(slot.size());
      for (int i : slot) {
        if (i >= 0) {
          ordered.push_back(samples[i]);
          continue;
        }
        EdgeSample s;
        double inner_spread = 0;
        if (FinishTruncatedProfile(truncated[-1 - i], background, &s, &inner_spread)) {
          ordered.push_back(s);
          inner_spreads.push_back(inner_spread);
        }
      }
      samples = std::move(ordered);
    }
    res.num_rays = rays;
    if (samples.size() < 8) {
      res.status = CircleEdgeStatus::kTooFewProfiles;
      res.message = "too few edge profiles inside the image";
      return res;
    }
    // Small circles: the circle-wide plateau levels (docs/detection.md "Small circles").
    if (truncated.empty() && e.b < opt.shared_levels_below_px) {
      std::vector<double> ins, outs;
      for (const auto& s : samples) {
        ins.push_back(s.outer_level - s.contrast);
        outs.push_back(s.outer_level);
      }
      const double lin = Median(ins), lout = Median(outs);
      if (lout != lin) {
        for (auto& s : samples) {
          const double ed = s.s_end - (s.raw_integral - lin * (s.s_end - s.s_begin)) / (lout - lin);
          if (ed > s.s_begin && ed < s.s_end) s.point = s.start + ed * s.normal;
        }
      }
    }
    std::vector<double> contrasts, spreads;
    for (const auto& s : samples) contrasts.push_back(s.contrast);
    const double contrast = Median(contrasts);
    if (std::abs(contrast) < opt.min_contrast * contrast_scale) {
      std::ostringstream os;
      os << "edge contrast " << std::abs(contrast) << " DN below "
         << opt.min_contrast * contrast_scale;
      res.status = CircleEdgeStatus::kLowContrast;
      res.message = os.str();
      return res;
    }
    // A profile that crosses something else (a neighbour, glare) has plateaus unlike the others.
    std::vector<Eigen::Vector2d> pts;
    pts.reserve(samples.size());
    for (const auto& s : samples) {
      if (s.contrast / contrast < 0.6 || s.contrast / contrast > 1.6) continue;
      pts.push_back(s.point);
      spreads.push_back(s.spread);
    }
    if (pts.size() < opt.min_inlier_fraction * samples.size() || pts.size() < 8) {
      res.status = CircleEdgeStatus::kInconsistentProfiles;
      res.message = "edge profiles inconsistent (contrast varies along the contour)";
      return res;
    }
    const size_t measured = pts.size();
    EllipseFitResult fit = RobustFit(&pts, opt);
    if (!fit.ok()) {
      res.status = CircleEdgeStatus::kFitFailed;
      res.message = "ellipse fit failed: " + fit.message;
      return res;
    }
    if (pts.size() < opt.min_inlier_fraction * measured) {
      res.status = CircleEdgeStatus::kInconsistentProfiles;
      res.message = "too many outlier edge points";
      return res;
    }
    const double moved = (fit.ellipse.center() - e.center()).norm();
    if (moved > std::max(half_window, 0.5 * e.a) + 2.0) {
      res.status = CircleEdgeStatus::kDiverged;
      res.message = "contour fit moved away from the candidate";
      return res;
    }
    e = fit.ellipse;
    res.fit = fit;
    res.edge_points = std::move(pts);
    res.contrast = std::abs(contrast);
    dark_circle = contrast > 0;  // outer level above the inner one
    // A truncated profile misses its tail: its spread only counts when few profiles are free.
    res.edge_spread_px =
        free_spreads.size() >= 8 && !truncated.empty() ? Median(free_spreads) : Median(spreads);
    // The width the next pass predicts the neighbours' blur with: the inner halves of the
    // truncated profiles see the same edge untouched.
    if (!inner_spreads.empty()) {
      model_sigma = Median(inner_spreads);
    }
    half_window = std::max(opt.min_half_window_px, opt.window_per_edge_width * res.edge_spread_px);
  }
  const double rms_limit = std::max(opt.max_fit_rms_px, opt.max_fit_rms_rel * res.fit.ellipse.b);
  if (res.fit.rms_residual_px > rms_limit) {
    std::ostringstream os;
    os << "not elliptic: contour RMS " << res.fit.rms_residual_px << " px > " << rms_limit;
    res.status = CircleEdgeStatus::kNotElliptic;
    res.message = os.str();
    return res;
  }
  res.center_px = res.fit.ellipse.center();
  // Window and ring end at least a pixel (the blur) short of the nearest other blob, whose
  // boundary is twice the clearance (half the gap) away.
  const double room = opt.moment_margin_px + 0.5 + opt.moment_ring_px;
  if (!per_ray && res.fit.ellipse.b < opt.moment_center_below_px &&
      (opt.outer_clearance_px <= 0 || 2 * opt.outer_clearance_px - 1 >= room)) {
    Eigen::Vector2d m;
    // The model is sampled at pixel centres like the image: narrower than 0.6 px it would alias
    // (its sampled moment errs by ~exp(−2π²σ²): 0.17 at σ = 0.3 px, 8e-4 at 0.6 px) and feed
    // that error into the correction; JPEG halos measure edges narrower than they are.
    const double sigma = std::max(res.edge_spread_px, 0.6);
    const bool ok = MomentCentre<Pixel>(img, res.fit.ellipse, opt.moment_margin_px,
                                        opt.moment_ring_px, sigma, dark_circle, &m);
    // Whatever else the window holds (a blob the clearance missed) moves the moment far; the
    // ellipse's centre stays then.
    if (ok && (m - res.center_px).norm() < 0.1 * res.fit.ellipse.b + 0.1) {
      res.center_px = m;
      res.moment_center = true;
    }
  }
  res.status = CircleEdgeStatus::kOk;
  return res;
}

}  // namespace

CircleEdgeResult RefineCircleEdge(const cv::Mat& image, const EllipseParams& initial,
                                  const CircleEdgeOptions& options) {
  options.Validate();
  CV_Assert(image.type() == CV_8UC1 || image.type() == CV_16UC1);
  return RefineCircleEdge(image, initial, options, {});
}

CircleEdgeResult RefineCircleEdge(const cv::Mat& image, const EllipseParams& initial,
                                  const CircleEdgeOptions& options,
                                  const std::vector<EllipseParams>& neighbours) {
  CV_Assert(image.type() == CV_8UC1 || image.type() == CV_16UC1);
  if (image.depth() == CV_8U) return Refine<uint8_t>(image, initial, options, 1.0, neighbours);
  const GrayLevels levels = options.gray_levels ? *options.gray_levels : MeasureGrayLevels(image);
  return Refine<uint16_t>(image, initial, options, 1.0 / levels.to8(), neighbours);
}

void CircleEdgeOptions::Validate() const {
  const OptionChecks check("circle edge options");
  check.IntWithin(passes, 1, 20, "passes");
  check.Positive(rays_per_px, "rays_per_px");
  check.AtLeast(min_rays, 8, "min_rays");
  check.AtLeast(max_rays, min_rays, "max_rays");
  check.Positive(step_px, "step_px");
  check.NonNegative(initial_half_window_px, "initial_half_window_px");
  check.Within(initial_ray_fraction, 1e-3, 1.0, "initial_ray_fraction");
  check.Positive(initial_step_px, "initial_step_px");
  check.Within(recentre_ray_fraction, 1e-3, 1.0, "recentre_ray_fraction");
  check.Positive(min_half_window_px, "min_half_window_px");
  check.NonNegative(shared_levels_below_px, "shared_levels_below_px");
  check.NonNegative(moment_center_below_px, "moment_center_below_px");
  check.Positive(moment_margin_px, "moment_margin_px");
  check.Positive(moment_ring_px, "moment_ring_px");
  check.Positive(window_per_edge_width, "window_per_edge_width");
  check.Require(std::isfinite(outer_clearance_px), "outer_clearance_px must be finite");
  check.NonNegative(min_contrast, "min_contrast");
  check.NonNegative(outlier_factor, "outlier_factor");
  check.NonNegative(outlier_floor_px, "outlier_floor_px");
  check.Positive(max_fit_rms_px, "max_fit_rms_px");
  check.Positive(max_fit_rms_rel, "max_fit_rms_rel");
  check.Within(min_inlier_fraction, 0.0, 1.0, "min_inlier_fraction");
}

}  // namespace circlemetry
