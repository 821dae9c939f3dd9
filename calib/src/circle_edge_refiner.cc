#include "circlemetry/calib/circle_edge_refiner.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace circlemetry {
namespace {

// A copy of the image rectangle one pass samples. Profiles run radially, so consecutive samples hit
// different rows; in a 9216-px-wide frame every row is another page, and sampling the frame directly
// spent most of its time on cache and TLB misses. The copy is read row by row and stays in cache.
template <typename Pixel>
struct Patch {
  cv::Mat pixels;
  int x0 = 0, y0 = 0;  // image coordinates of pixels(0, 0)

  Patch(const cv::Mat& img, const cv::Rect& want) {
    const cv::Rect r = want & cv::Rect(0, 0, img.cols, img.rows);
    x0 = r.x;
    y0 = r.y;
    if (r.area() > 0) img(r).copyTo(pixels);
  }
  // Bilinear interpolation at image coordinates (x, y); false unless all four neighbours are inside
  // the patch (and so inside the image).
  bool Sample(double x, double y, double* value) const {
    const double fx = std::floor(x), fy = std::floor(y);
    const int ix = int(fx) - x0, iy = int(fy) - y0;
    if (ix < 0 || iy < 0 || ix + 1 >= pixels.cols || iy + 1 >= pixels.rows) return false;
    const double tx = x - fx, ty = y - fy;
    const Pixel* r0 = pixels.ptr<Pixel>(iy) + ix;
    const Pixel* r1 = pixels.ptr<Pixel>(iy + 1) + ix;
    const double top = r0[0] + tx * (double(r0[1]) - r0[0]);
    const double bottom = r1[0] + tx * (double(r1[1]) - r1[0]);
    *value = top + ty * (bottom - top);
    return true;
  }
};

struct EdgeSample {
  Eigen::Vector2d point;
  double contrast;  // outer plateau − inner plateau
  double spread;    // RMS width of the profile's step
};

// One profile along the outward normal `n` through the predicted edge point `p`, from −inner to
// +outer. The edge is where a perfect step with the same plateaus has the same integral as the
// profile: e = s_end − ∫ q ds with q the profile normalised to 0 (inside) … 1 (outside). Blur by
// any symmetric kernel and the pixel's box integration both preserve that integral.
template <typename Pixel>
bool MeasureProfile(const Patch<Pixel>& img, const Eigen::Vector2d& p, const Eigen::Vector2d& n,
                    double inner, double outer, double step, std::vector<double>* buf,
                    EdgeSample* out) {
  const int m0 = int(std::floor(inner / step)), m1 = int(std::floor(outer / step));
  const int m = m0 + m1 + 1;
  if (m < 8) return false;
  buf->resize(m);
  for (int j = 0; j < m; ++j) {
    const double s = (j - m0) * step;
    if (!img.Sample(p.x() + s * n.x(), p.y() + s * n.y(), &(*buf)[j])) return false;
  }
  const std::vector<double>& v = *buf;
  const int plateau = std::max(2, m / 8);
  double lin = 0, lout = 0;
  for (int j = 0; j < plateau; ++j) {
    lin += v[j];
    lout += v[m - 1 - j];
  }
  lin /= plateau;
  lout /= plateau;
  const double contrast = lout - lin;
  if (contrast == 0) return false;
  const double inv = 1.0 / contrast;
  double integral = 0;
  for (int j = 0; j < m; ++j) integral += (v[j] - lin) * inv;
  integral -= 0.5 * ((v[0] - lin) * inv + (v[m - 1] - lin) * inv);
  integral *= step;
  const double s_begin = -m0 * step, s_end = m1 * step;
  const double e = s_end - integral;
  if (!(e > s_begin + step && e < s_end - step)) return false;
  double var = 0;
  for (int j = 0; j + 1 < m; ++j) {
    const double s_mid = (j - m0 + 0.5) * step - e;
    var += s_mid * s_mid * (v[j + 1] - v[j]) * inv;
  }
  out->point = p + e * n;
  out->contrast = contrast;
  out->spread = std::sqrt(std::max(0.0, var));
  return true;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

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

template <typename Pixel>
CircleEdgeResult Refine(const cv::Mat& img, const EllipseParams& initial,
                        const CircleEdgeOptions& opt, double contrast_scale) {
  CircleEdgeResult res;
  EllipseParams e = initial;
  double half_window = opt.initial_half_window_px > 0 ? opt.initial_half_window_px
                                                      : std::max(opt.min_half_window_px, 0.2 * e.b);
  std::vector<double> buf;
  const int passes = std::max(1, opt.passes);
  for (int pass = 0; pass < passes; ++pass) {
    if (!(e.a > 0 && e.b > 0) || !std::isfinite(e.cx) || !std::isfinite(e.cy)) {
      res.reason = "contour fit diverged";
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
    if (opt.outer_clearance_px > 0) outer = std::min(outer, std::max(opt.outer_clearance_px, 1.5));
    // After the first pass the window is symmetric about the predicted edge, so plateau levels that
    // are a little short of the true ones shift nothing (docs/detection.md).
    const double w_in = first ? inner : std::min(inner, outer);
    const double w_out = first ? outer : std::min(inner, outer);
    // A coarse step only where the window is wide (≥ 64 samples across it remain); the short
    // windows of small circles keep the fine step, which their plateau estimates need.
    const double step = coarse_pass ? std::max(opt.step_px, std::min(opt.initial_step_px,
                                                                     (w_in + w_out) / 64.0))
                                    : opt.step_px;
    const double ca = std::cos(e.angle_rad), sa = std::sin(e.angle_rad);
    // Every sample lies within a + max(w_in, w_out) of the centre (+1 for the bilinear neighbour).
    const int reach = int(std::ceil(e.a + std::max(w_in, w_out))) + 2;
    const Patch<Pixel> patch(img, cv::Rect(int(std::floor(e.cx)) - reach,
                                           int(std::floor(e.cy)) - reach, 2 * reach + 1,
                                           2 * reach + 1));
    std::vector<EdgeSample> samples;
    samples.reserve(rays);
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
      if (MeasureProfile(patch, p, n, w_in, w_out, step, &buf, &s)) samples.push_back(s);
    }
    res.num_rays = rays;
    if (samples.size() < 8) {
      res.reason = "too few edge profiles inside the image";
      return res;
    }
    std::vector<double> contrasts, spreads;
    for (const auto& s : samples) contrasts.push_back(s.contrast);
    const double contrast = Median(contrasts);
    if (std::abs(contrast) < opt.min_contrast * contrast_scale) {
      std::ostringstream os;
      os << "edge contrast " << std::abs(contrast) << " DN below " << opt.min_contrast * contrast_scale;
      res.reason = os.str();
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
      res.reason = "edge profiles inconsistent (contrast varies along the contour)";
      return res;
    }
    const size_t measured = pts.size();
    EllipseFitResult fit = RobustFit(&pts, opt);
    if (!fit.ok()) {
      res.reason = "ellipse fit failed: " + fit.message;
      return res;
    }
    if (pts.size() < opt.min_inlier_fraction * measured) {
      res.reason = "too many outlier edge points";
      return res;
    }
    const double moved = (fit.ellipse.center() - e.center()).norm();
    if (moved > std::max(half_window, 0.5 * e.a) + 2.0) {
      res.reason = "contour fit moved away from the candidate";
      return res;
    }
    e = fit.ellipse;
    res.fit = fit;
    res.edge_points = std::move(pts);
    res.contrast = std::abs(contrast);
    res.edge_spread_px = Median(spreads);
    half_window = std::max(opt.min_half_window_px, opt.window_per_edge_width * res.edge_spread_px);
  }
  const double rms_limit = std::max(opt.max_fit_rms_px, opt.max_fit_rms_rel * res.fit.ellipse.b);
  if (res.fit.rms_residual_px > rms_limit) {
    std::ostringstream os;
    os << "not elliptic: contour RMS " << res.fit.rms_residual_px << " px > " << rms_limit;
    res.reason = os.str();
    return res;
  }
  res.ok = true;
  return res;
}

}  // namespace

CircleEdgeResult RefineCircleEdge(const cv::Mat& image, const EllipseParams& initial,
                                  const CircleEdgeOptions& options) {
  CV_Assert(image.type() == CV_8UC1 || image.type() == CV_16UC1);
  if (image.depth() == CV_8U) return Refine<uint8_t>(image, initial, options, 1.0);
  return Refine<uint16_t>(image, initial, options, 257.0);
}

}  // namespace circlemetry
