// Edge profiles of one circle's contour, the measuring step of circle_edge_refiner.h: sampling the
// image along a normal, the area rule on a profile with its own plateaus, and, for circles whose
// neighbours come closer than a blurred edge is wide, profiles cut short in the middle of the gap
// and finished with the circle's background level (docs/detection.md "Tight gaps"). Internal to
// the calib library.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <opencv2/core.hpp>
#include <vector>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "circlemetry/core/conic.h"
#include "circlemetry/core/robust_statistics.h"

namespace circlemetry::edge_profiles {

// A copy of the image rectangle one pass samples. Profiles run radially, so consecutive samples hit
// different rows; in a 9216-px-wide frame every row is another page, and sampling the frame
// directly spent most of its time on cache and TLB misses. The copy is read row by row and stays in
// cache.
template <typename Pixel>
struct Patch {
  cv::Mat pixels;
  int x0 = 0, y0 = 0;  // image coordinates of pixels(0, 0)

  Patch() = default;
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
  // v[j] = Sample(p + (j − j0)·step·n) for j < m, bit for bit, or false if any sample would fail.
  // This is the hot loop of the whole detector (one call per profile): the rounded positions are
  // monotonic in j, so the two ends bound all of them and the per-sample bounds checks go; in patch
  // coordinates every position is ≥ 0, so truncation is the floor (which SSE2 has no instruction
  // for), and x − x0 is exact, so the weights are the same as Sample()'s. Two samples at a time
  // in SSE2 lanes: the same IEEE operations in the same order, so still bit for bit. Also returns
  // Σ v[j] and Σ (j − j0)·v[j], all MeasureProfile needs beyond the plateaus, while they are in
  // registers.
  bool SampleLine(const Eigen::Vector2d& p, const Eigen::Vector2d& n, int j0, double step, int m,
                  double* v, double* sum, double* sum_j) const {
    const double px = p.x(), py = p.y(), nx = n.x(), ny = n.y();
    const double fx0 = x0, fy0 = y0;
    const auto inside = [&](int j) {
      const double s = (j - j0) * step;
      const double xl = px + s * nx - fx0, yl = py + s * ny - fy0;
      return xl >= 0 && yl >= 0 && xl < pixels.cols - 1 && yl < pixels.rows - 1;
    };
    if (m <= 0 || !inside(0) || !inside(m - 1)) return false;
    const Pixel* base = pixels.ptr<Pixel>(0);
    const size_t stride = pixels.step1();
    int j = 0;
    double s0 = 0, s1 = 0;
#if defined(__SSE2__)
    const __m128d vpx = _mm_set1_pd(px), vpy = _mm_set1_pd(py), vnx = _mm_set1_pd(nx),
                  vny = _mm_set1_pd(ny), vstep = _mm_set1_pd(step), vx0 = _mm_set1_pd(fx0),
                  vy0 = _mm_set1_pd(fy0), vstride = _mm_set1_pd(double(stride));
    const __m128i zero = _mm_setzero_si128();
    __m128d jj = _mm_set_pd(1 - j0, -j0);
    const __m128d two = _mm_set1_pd(2.0);
    __m128d acc0 = _mm_setzero_pd(), acc1 = _mm_setzero_pd();
    for (; j + 1 < m; j += 2, jj = _mm_add_pd(jj, two)) {
      const __m128d s = _mm_mul_pd(jj, vstep);
      const __m128d xl = _mm_sub_pd(_mm_add_pd(vpx, _mm_mul_pd(s, vnx)), vx0);
      const __m128d yl = _mm_sub_pd(_mm_add_pd(vpy, _mm_mul_pd(s, vny)), vy0);
      const __m128d fx = _mm_cvtepi32_pd(_mm_cvttpd_epi32(xl));
      const __m128d fy = _mm_cvtepi32_pd(_mm_cvttpd_epi32(yl));
      const __m128d tx = _mm_sub_pd(xl, fx), ty = _mm_sub_pd(yl, fy);
      // Offsets of the two neighbourhoods, exact in doubles (integers far below 2^31).
      const __m128i at = _mm_cvttpd_epi32(_mm_add_pd(_mm_mul_pd(fy, vstride), fx));
      const Pixel* a = base + _mm_cvtsi128_si32(at);
      const Pixel* b = base + _mm_cvtsi128_si32(_mm_srli_si128(at, 4));
      // 16-bit lanes: a00 a01 a10 a11 b00 b01 b10 b11 (row, column of the 2 × 2 neighbourhood).
      __m128i w16;
      if constexpr (sizeof(Pixel) == 1) {
        uint16_t a0, a1, b0, b1;
        std::memcpy(&a0, a, 2);
        std::memcpy(&a1, a + stride, 2);
        std::memcpy(&b0, b, 2);
        std::memcpy(&b1, b + stride, 2);
        __m128i bytes = _mm_cvtsi32_si128(a0);
        bytes = _mm_insert_epi16(bytes, a1, 1);
        bytes = _mm_insert_epi16(bytes, b0, 2);
        bytes = _mm_insert_epi16(bytes, b1, 3);
        w16 = _mm_unpacklo_epi8(bytes, zero);
      } else {
        int a0, a1, b0, b1;
        std::memcpy(&a0, a, 4);
        std::memcpy(&a1, a + stride, 4);
        std::memcpy(&b0, b, 4);
        std::memcpy(&b1, b + stride, 4);
        w16 = _mm_unpacklo_epi64(_mm_unpacklo_epi32(_mm_cvtsi32_si128(a0), _mm_cvtsi32_si128(a1)),
                                 _mm_unpacklo_epi32(_mm_cvtsi32_si128(b0), _mm_cvtsi32_si128(b1)));
      }
      const __m128i lo = _mm_unpacklo_epi16(w16, zero), hi = _mm_unpackhi_epi16(w16, zero);
      const __m128i c0 = _mm_unpacklo_epi32(lo, hi);  // a00 b00 a01 b01
      const __m128i c1 = _mm_unpackhi_epi32(lo, hi);  // a10 b10 a11 b11
      const __m128d r00 = _mm_cvtepi32_pd(c0), r01 = _mm_cvtepi32_pd(_mm_srli_si128(c0, 8));
      const __m128d r10 = _mm_cvtepi32_pd(c1), r11 = _mm_cvtepi32_pd(_mm_srli_si128(c1, 8));
      const __m128d top = _mm_add_pd(r00, _mm_mul_pd(tx, _mm_sub_pd(r01, r00)));
      const __m128d bottom = _mm_add_pd(r10, _mm_mul_pd(tx, _mm_sub_pd(r11, r10)));
      const __m128d value = _mm_add_pd(top, _mm_mul_pd(ty, _mm_sub_pd(bottom, top)));
      _mm_storeu_pd(v + j, value);
      acc0 = _mm_add_pd(acc0, value);
      acc1 = _mm_add_pd(acc1, _mm_mul_pd(jj, value));
    }
    double lanes[2];
    _mm_storeu_pd(lanes, acc0);
    s0 = lanes[0] + lanes[1];
    _mm_storeu_pd(lanes, acc1);
    s1 = lanes[0] + lanes[1];
#endif
    for (; j < m; ++j) {
      const double s = (j - j0) * step;
      const double xl = px + s * nx - fx0, yl = py + s * ny - fy0;
      const int ix = int(xl), iy = int(yl);
      const double tx = xl - ix, ty = yl - iy;
      const Pixel* r0 = base + iy * stride + ix;
      const Pixel* r1 = r0 + stride;
      const double top = r0[0] + tx * (double(r0[1]) - r0[0]);
      const double bottom = r1[0] + tx * (double(r1[1]) - r1[0]);
      v[j] = top + ty * (bottom - top);
      s0 += v[j];
      s1 += (j - j0) * v[j];
    }
    *sum = s0;
    *sum_j = s1;
    return true;
  }
};

struct EdgeSample {
  Eigen::Vector2d point;
  double contrast;     // outer plateau − inner plateau
  double spread;       // RMS width of the profile's step
  double outer_level;  // outer plateau
  // MeasureProfile only: the profile's normal, window [s_begin, s_end] about the predicted edge
  // point and ∫ v ds over it, so that the edge can be placed again with other plateau levels.
  Eigen::Vector2d start{0, 0}, normal{0, 0};
  double s_begin = 0, s_end = 0, raw_integral = 0;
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
  double sum_v, sum_jv;  // Σ v[j], Σ (j − m0)·v[j]
  if (!img.SampleLine(p, n, m0, step, m, buf->data(), &sum_v, &sum_jv)) return false;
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
  // Trapezoid rule over the window for ∫ q ds, q = (v − lin) / contrast.
  const double integral = ((sum_v - 0.5 * (v[0] + v[m - 1])) - (m - 1) * lin) * inv * step;
  const double s_begin = -m0 * step, s_end = m1 * step;
  const double e = s_end - integral;
  if (!(e > s_begin + step && e < s_end - step)) return false;
  // The step's width, Σ (u_j − e)²·D_j over the steps D_j = v[j+1] − v[j] at their midpoints
  // u_j = w_j·step, w_j = j − m0 + ½, from the two sums the sampling loop kept (a second pass over
  // the samples cost as much as the sampling): summed by parts, Σ w·D and Σ w²·D are end terms
  // minus Σ v and 2 Σ (j − m0)·v over the interior samples.
  const double v0 = v[0], vl = v[m - 1];
  const double w0 = 0.5 - m0, wl = m - 1.5 - m0;
  const double inner_v = sum_v - v0 - vl, inner_jv = sum_jv + m0 * v0 - (m - 1 - m0) * vl;
  const double sum_wd = wl * vl - w0 * v0 - inner_v;
  const double sum_wwd = wl * wl * vl - w0 * w0 * v0 - 2 * inner_jv;
  const double var = (step * step * sum_wwd - 2 * e * step * sum_wd + e * e * (vl - v0)) * inv;
  out->point = p + e * n;
  out->contrast = contrast;
  out->spread = std::sqrt(std::max(0.0, var));
  out->outer_level = lout;
  out->start = p;
  out->normal = n;
  out->s_begin = s_begin;
  out->s_end = s_end;
  out->raw_integral = integral * contrast + lin * (s_end - s_begin);
  return true;
}

// A neighbouring circle's ellipse, prepared for many distance queries.
struct Neighbour {
  Eigen::Vector2d center;
  double c, s, inv_a, inv_b, min_axis;
  explicit Neighbour(const EllipseParams& q)
      : center(q.center()),
        c(std::cos(q.angle_rad)),
        s(std::sin(q.angle_rad)),
        inv_a(1 / q.a),
        inv_b(1 / q.b),
        min_axis(std::min(q.a, q.b)) {}
  // x in the frame where the ellipse is the unit circle.
  Eigen::Vector2d Local(const Eigen::Vector2d& x) const {
    return {(c * x.x() + s * x.y()) * inv_a, (-s * x.x() + c * x.y()) * inv_b};
  }
  // Signed distance (px) from x to the boundary, < 0 inside: (ρ − 1) / |∇ρ| with ρ the
  // ellipse's radial coordinate, exact for circles and close for the ellipses of circles.
  double Distance(const Eigen::Vector2d& x) const {
    const Eigen::Vector2d uv = Local(x - center);
    const double rho = uv.norm();
    const double gu = uv.x() * inv_a, gv = uv.y() * inv_b;  // ρ·∇ρ in the ellipse's axes
    const double norm = std::sqrt(gu * gu + gv * gv);
    return norm > 0 ? rho * (rho - 1) / norm : -min_axis;
  }
};

double NearestDistance(const std::vector<Neighbour>& neighbours, const Eigen::Vector2d& x);

// Share of the point x covered by the blurred neighbours (Gaussian edge of width sigma).
double NeighbourCoverage(const std::vector<Neighbour>& neighbours, const Eigen::Vector2d& x,
                         double sigma);

// A profile cut short by a neighbouring circle: it ends exactly at the middle of the gap to the
// neighbour, where no outer plateau can be measured. Its samples are kept so that the edge can be
// located once the circle's background level is known (FinishTruncatedProfile).
struct TruncatedProfile {
  Eigen::Vector2d p, n;
  double s_begin = 0, step = 0;
  std::vector<double> v;  // samples at s_begin + j·step; the last one at the window's end
  // The neighbours' predicted coverage (0 … 1) of the same samples under a Gaussian edge of width
  // sigma; sigma = 0 (the first pass, no width measured yet): no model, all zero.
  std::vector<double> f;
  double sigma = 0;
  double inner_level = 0;
  int plateau = 0;
  double s_end() const { return s_begin + (v.size() - 1) * step; }
  double end_level() const {
    double l = 0;
    for (int j = 0; j < plateau; ++j) l += v[v.size() - 1 - j];
    return l / plateau;
  }
};

template <typename Pixel>
bool SampleTruncatedProfile(const Patch<Pixel>& img, const Eigen::Vector2d& p,
                            const Eigen::Vector2d& n, double inner, double end, double step,
                            const std::vector<Neighbour>& neighbours, double sigma,
                            TruncatedProfile* out) {
  // The grid is anchored at the window's end so that the last sample lies on the midpoint.
  const int m = int(std::floor((inner + end) / step)) + 1;
  if (m < 8) return false;
  out->v.resize(m);
  out->f.assign(m, 0.0);
  out->s_begin = end - (m - 1) * step;
  out->step = step;
  out->p = p;
  out->n = n;
  out->sigma = sigma;
  for (int j = 0; j < m; ++j) {
    const Eigen::Vector2d x = p + (out->s_begin + j * step) * n;
    if (!img.Sample(x.x(), x.y(), &out->v[j])) return false;
    out->f[j] = NeighbourCoverage(neighbours, x, sigma);
  }
  out->plateau = std::max(2, m / 8);
  out->inner_level = 0;
  for (int j = 0; j < out->plateau; ++j) out->inner_level += out->v[j] / out->plateau;
  return true;
}

// Own Gaussian edge's coverage beyond s_end, integrated: sigma·G(x), x = (s_end − e)/sigma,
// G(x) = φ(x) − x·Φ(−x).
double OwnTail(double x_px, double sigma);

// The area rule on a truncated profile with the circle's background as its outer level. Where the
// neighbour's edge faces ours with the same contrast, its blur below the midpoint equals our
// edge's blur beyond it and the plain integral is exact; with the edge model (sigma > 0) the
// neighbour's predicted share is added back and our own predicted tail beyond the end is counted,
// which also holds where the neighbour's edge meets the profile obliquely.
bool FinishTruncatedProfile(const TruncatedProfile& t, double background, EdgeSample* out,
                            double* inner_spread);

// Distance along the ray p + t·n (t > 0) to the first boundary of the neighbours; +inf if none
// is hit, 0 if p lies inside one.
double FreeRun(const Eigen::Vector2d& p, const Eigen::Vector2d& n,
               const std::vector<Neighbour>& neighbours);

// The point p + s·n (0 ≤ s < limit) as far from the nearest neighbour as from p, i.e. where the
// ray crosses the middle of the gap; `limit` when there is none before it. Facing edges: half the
// free run along the ray; oblique ones: nearer, where the neighbour's blur is as weak as ours.
double EquidistantPoint(const Eigen::Vector2d& p, const Eigen::Vector2d& n,
                        const std::vector<Neighbour>& neighbours, double limit);

// The q-quantile of `v` in the order of `direction` · v (direction −1: counted from the top).
double QuantileAlong(std::vector<double> v, double q, double direction);

// The circle's background level for truncated profiles: the median outer plateau of the free
// profiles when there are enough; else (a circle walled in by neighbours) a high percentile, in
// the background's direction, of every outer level — the free runs through the interstices.
double BackgroundLevel(const std::vector<double>& free_levels, std::vector<double> all_levels,
                       double direction);

}  // namespace circlemetry::edge_profiles
