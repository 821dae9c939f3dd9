// The stages of DetectAddendumCorners (addendum_detector.h), one source file each:
//   coarse_gear_locator.cc   the decimated frame, Otsu, the polarity, the blob's outline;
//   addendum_sectors.cc      the annulus cut into overlapping sectors, the ring's pixel spans
//                            in each, pass 1 on each (the gradient histogram of its ring pixels
//                            for the Canny thresholds), and the sector images pass 2 computes;
//   addendum_corner_pass.cc  the sizes taken from the tooth scale, pass 2 on each sector (Canny,
//                            chains, CSS, tip-corner selection, sub-pixel refinement);
//   addendum_detector.cc     runs them in order, merges the sectors and drops duplicate corners.
// Private to metrology: the public contract is addendum_detector.h.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "circlemetry/metrology/addendum_detector.h"

namespace circlemetry::addendum {

// The coarse pass's decimation: options.decimation, else ~450 px on the frame's short side.
int DecimationFactor(const cv::Mat& image, const AddendumDetectorOptions& options);

// θ in [begin, end) on the circle, end − begin ≤ 2π.
bool AngleInRange(double theta, double begin, double end);

// The annulus the corners are searched in, as elliptical radii ρ of the tip ellipse.
struct Ring {
  double rho_in = 0.0;
  double rho_out = 0.0;
};

// One angular sector of the ring: its own θ range (corners are kept only there, though its
// pixels overlap the neighbours'), the pixels it reads and what the two passes leave in it. Each
// sector is worked on by one thread and written by it alone. No image outlives a pass, and pass 1
// draws none: it counts the gradient magnitudes of the ring's pixels as it computes them and adds
// each sector's histogram to the ring's as it goes; pass 2 computes the sector's gradient images
// and mask for its Canny (holding them between the passes would take 5 bytes a pixel of every
// sector's box, ~25 MB at full size).
struct Sector {
  double theta_begin = 0, theta_end = 0;  // own range
  cv::Rect rect;                          // empty: not processed
  std::vector<TipCorner> corners;
  std::vector<Eigen::Vector2d> others;
  int refine_failures = 0;
  long long ring_pixels = 0;
  double sobel_ms = 0, canny_ms = 0, chains_ms = 0, css_ms = 0, subpixel_ms = 0;
};

// Sectors of about options.sector_length_px along the ring with options.sector_overlap_px of
// overlap, each with the bounding box of its extended arc clipped to the frame; with
// options.max_sectors (or skipped_sectors_only) the sectors not processed get an empty rect.
std::vector<Sector> PlanSectors(const EllipseParams& tip, const Ring& ring, const cv::Size& frame,
                                const AddendumDetectorOptions& options);

// The ring's pixels in the box `rect` (coordinates relative to it), at most two spans a row: the
// pixel centres with ρ in [rho_in, rho_out].
std::vector<PixelSpan> RingSpans(const EllipseParams& tip, const Ring& ring, const cv::Rect& rect);

// A sector's images for pass 2: the ring mask (255 on RingSpans) and both 3×3 Sobel derivatives
// of the working 8-bit grey levels (replicated border), the gradients pass 1 counted. A sector
// smaller than 8 px has none (false).
struct SectorImages {
  cv::Mat dx, dy, mask;
};
bool ComputeSectorImages(const cv::Mat& image, const EllipseParams& tip, const Ring& ring,
                         const GrayLevels& levels, const cv::Rect& rect, SectorImages* images);

// Pass 1 on one sector: its ring pixels and (with `histogram`) the ring's gradient histogram
// added to *histogram, from the ring's spans alone: the gradients of its pixels are computed and
// counted, never stored (GradientHistogram::AddSobel), and the mask is never drawn.
void ComputeSectorGradients(const cv::Mat& image, const EllipseParams& tip, const Ring& ring,
                            const GrayLevels& levels, GradientHistogram* histogram, Sector* sector);

// Everything pass 2 sizes from the tooth scale in pixels and the spec (arms, CSS scales, chain
// probes, the edge fit's options and the radial window that keeps a corner).
struct CornerPassSettings {
  bool root = false;         // root corners instead of tip corners
  double tip_land_px = 0.0;  // the land the corner's tip arm lies on
  double chain_tip_arm_px = 0.0;
  double flank_arm_px = 0.0;
  CssOptions css;
  EdgeTraceOptions trace;
  int chord_samples = 2;
  int probe_samples = 4;
  EdgeIntersectionOptions edge;  // thresholds in the frame's raw grey levels
  bool known_land_beyond_cut = false;
  double rho_lo = 0.0, rho_hi = 0.0;  // the window of ρ a corner must lie in
};

CornerPassSettings PlanCornerPass(const cv::Mat& image, const GearSpec& gear,
                                  const EllipseParams& tip, const ToothScalePx& scale,
                                  const GrayLevels& levels, const AddendumDetectorOptions& options);

// +1 when a tip land leaving the corner at `pixel` along `tip_arm` runs towards increasing θ of
// the tip ellipse (TipCorner::side), −1 otherwise.
int CornerSide(const EllipseParams& tip, const Eigen::Vector2d& pixel,
               const Eigen::Vector2d& tip_arm);

// The sub-pixel step on one corner (options.subpixel), whichever search found it: corner->pixel
// holds its pixel position, `start` where the edge fit starts, and the tip land and the flank
// leave it along the unit vectors tip_arm and flank_arm. Sets corner->refined, and with it the
// refined position and the edge fit's blur and contrast.
void RefineTipCorner(const cv::Mat& image, const EllipseParams& tip,
                     const CornerPassSettings& settings, const AddendumDetectorOptions& options,
                     const Eigen::Vector2d& start, const Eigen::Vector2d& tip_arm,
                     const Eigen::Vector2d& flank_arm, TipCorner* corner);

// Pass 2 on one sector: its gradient images and ring mask (ComputeSectorImages), Canny inside the
// mask, chains, CSS corners, the tests that keep tip (or root) corners, and their sub-pixel
// refinement; fills sector->corners and ->others.
void FindSectorCorners(const cv::Mat& image, const EllipseParams& tip, const Ring& ring,
                       const GrayLevels& levels, const CornerPassSettings& settings,
                       const CannyThresholds& canny, const AddendumDetectorOptions& options,
                       Sector* sector);

// CornerSearch::kProfiles (tip corners only): the corners predicted from grey-level profiles
// across the teeth (addendum_profile_search.cc) and refined by RefineTipCorner; appends to
// det->corners, ->other_css_corners (starts that fail a test or the refinement) and
// ->refine_failures.
void FindCornersFromProfiles(const cv::Mat& image, const GearSpec& gear, const EllipseParams& tip,
                             const CornerPassSettings& settings,
                             const AddendumDetectorOptions& options, AddendumDetection* det);

}  // namespace circlemetry::addendum
