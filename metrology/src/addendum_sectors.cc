// Stage 2 of the addendum detector (addendum_stages.h): the ring cut into sectors that threads
// work on independently, the ring's pixels in each, and their gradients.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>

#include "addendum_stages.h"
#include "circlemetry/core/math_constants.h"
#include "circlemetry/core/timing.h"

namespace circlemetry::addendum {

std::vector<Sector> PlanSectors(const EllipseParams& tip, const Ring& ring, const cv::Size& frame,
                                const AddendumDetectorOptions& options) {
  // Sectors of the ring with overlap, each with the bounding box of its extended arc.
  const double circumference = 2 * kPi * std::sqrt(0.5 * (tip.a * tip.a + tip.b * tip.b));
  const int n_sectors =
      std::clamp(static_cast<int>(std::ceil(circumference / options.sector_length_px)), 4, 1024);
  const double overlap = options.sector_overlap_px / tip.b;
  std::vector<Sector> sectors(n_sectors);
  const cv::Rect frame_rect(0, 0, frame.width, frame.height);
  for (int k = 0; k < n_sectors; ++k) {
    Sector& s = sectors[k];
    s.theta_begin = -kPi + 2 * kPi * k / n_sectors;
    s.theta_end = -kPi + 2 * kPi * (k + 1) / n_sectors;
    double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
    const int steps = 24;
    for (int i = 0; i <= steps; ++i) {
      const double t =
          s.theta_begin - overlap + (s.theta_end - s.theta_begin + 2 * overlap) * i / steps;
      for (double rho : {ring.rho_in, ring.rho_out}) {
        const Eigen::Vector2d p = EllipsePoint(tip, rho, t);
        x0 = std::min(x0, p.x());
        y0 = std::min(y0, p.y());
        x1 = std::max(x1, p.x());
        y1 = std::max(y1, p.y());
      }
    }
    const cv::Rect r(static_cast<int>(std::floor(x0)) - 3, static_cast<int>(std::floor(y0)) - 3,
                     static_cast<int>(std::ceil(x1 - x0)) + 7,
                     static_cast<int>(std::ceil(y1 - y0)) + 7);
    s.rect = r & frame_rect;
  }
  // The subset: every stride-th sector; an empty rect marks a sector that is not processed.
  const int stride = options.max_sectors > 0
                         ? std::max(1, (n_sectors + options.max_sectors - 1) / options.max_sectors)
                         : 1;
  if (stride > 1 || options.skipped_sectors_only) {
    for (int k = 0; k < n_sectors; ++k)
      if ((k % stride == 0) == options.skipped_sectors_only) sectors[k].rect = cv::Rect();
  }
  return sectors;
}

std::vector<PixelSpan> RingSpans(const EllipseParams& tip, const Ring& ring, const cv::Rect& rect) {
  const double ca = std::cos(tip.angle_rad), sa = std::sin(tip.angle_rad);
  // Quadratic form of ρ²: (x', y') = rotation(p − c); ρ² = x'²/a² + y'²/b².
  const double qa = ca * ca / (tip.a * tip.a) + sa * sa / (tip.b * tip.b);
  const double qb = ca * sa * (1 / (tip.a * tip.a) - 1 / (tip.b * tip.b));
  const double qc = sa * sa / (tip.a * tip.a) + ca * ca / (tip.b * tip.b);
  const double rin2 = ring.rho_in * ring.rho_in, rout2 = ring.rho_out * ring.rho_out;
  std::vector<PixelSpan> spans;
  spans.reserve(2 * rect.height);
  // Row by row: ρ²(x) is a quadratic in x, so each row is at most two spans.
  for (int y = 0; y < rect.height; ++y) {
    const double dy = rect.y + y - tip.cy;
    // qa·dx² + 2·qb·dy·dx + qc·dy² = r²  →  dx = (−qb·dy ± √((qb·dy)² − qa(qc·dy² − r²)))/qa
    auto span = [&](double r2, double* lo, double* hi) {
      const double disc = (qb * dy) * (qb * dy) - qa * (qc * dy * dy - r2);
      if (disc < 0) return false;
      const double sq = std::sqrt(disc);
      *lo = (-qb * dy - sq) / qa + tip.cx - rect.x;
      *hi = (-qb * dy + sq) / qa + tip.cx - rect.x;
      return true;
    };
    double olo, ohi, ilo, ihi;
    if (!span(rout2, &olo, &ohi)) continue;
    // Pixel centres in [a, b], clipped to the box; a second span starts after the first (the two
    // touch where the inner ellipse grazes the row).
    int after = 0;
    auto add = [&](double a, double b) {
      const int x0 = std::max(after, static_cast<int>(std::ceil(a)));
      const int x1 = std::min(rect.width - 1, static_cast<int>(std::floor(b)));
      if (x1 < x0) return;
      spans.push_back({y, x0, x1 + 1});
      after = x1 + 1;
    };
    if (span(rin2, &ilo, &ihi)) {
      add(olo, ilo);
      add(ihi, ohi);
    } else {
      add(olo, ohi);
    }
  }
  return spans;
}

bool ComputeSectorImages(const cv::Mat& image, const EllipseParams& tip, const Ring& ring,
                         const GrayLevels& levels, const cv::Rect& rect, SectorImages* images) {
  if (rect.width < 8 || rect.height < 8) return false;
  // The working 8-bit grey levels (a view of an 8-bit frame) and both 3×3 Sobel derivatives in
  // one pass (what cv::Canny would compute itself).
  const cv::Mat gray8 = ToWorking8(image(rect), levels);
  cv::spatialGradient(gray8, images->dx, images->dy, 3, cv::BORDER_REPLICATE);
  cv::Mat& mask = images->mask;
  mask = cv::Mat::zeros(rect.size(), CV_8UC1);
  for (const PixelSpan& span : RingSpans(tip, ring, rect))
    std::memset(mask.ptr<uchar>(span.y) + span.x_begin, 255, span.x_end - span.x_begin);
  return true;
}

void ComputeSectorGradients(const cv::Mat& image, const EllipseParams& tip, const Ring& ring,
                            const GrayLevels& levels, GradientHistogram* histogram,
                            Sector* sector) {
  Sector& s = *sector;
  const auto t_sector = std::chrono::steady_clock::now();
  const cv::Rect& rect = s.rect;
  if (rect.width < 8 || rect.height < 8) return;
  // Only the ring's pixels and their gradient magnitudes: no gradient images, no mask.
  const std::vector<PixelSpan> spans = RingSpans(tip, ring, rect);
  s.ring_pixels = 0;
  for (const PixelSpan& span : spans) s.ring_pixels += span.x_end - span.x_begin;
  if (histogram) histogram->AddSobel(ToWorking8(image(rect), levels), spans);
  s.sobel_ms = MsSince(t_sector);
}

}  // namespace circlemetry::addendum
