// Edges to curves for the CSS corner detector (Kong et al. 2021 §1.1 steps 1–3): Canny thresholds
// chosen from the gradient statistics of the region actually searched, and tracing of the edge
// map into ordered pixel chains with small gaps bridged.
//
// Why gradient statistics: the popular median-of-intensity rule ("auto canny") applies intensity
// statistics to gradient magnitudes (docs/algorithms.md#adaptive-canny-thresholds). Here the
// thresholds come from the histogram of the same L1 Sobel magnitude cv::Canny compares them with,
// restricted to the annular ROI, so a dark background or a bright gear body elsewhere in the frame
// does not move them.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace circlemetry {

struct CannyThresholds {
  double low = 0.0;
  double high = 0.0;
};

// A run of pixels of one image row: columns [x_begin, x_end) of row y.
struct PixelSpan {
  int y = 0, x_begin = 0, x_end = 0;
};

// Histogram of L1 gradient magnitudes |dx| + |dy| (3×3 Sobel, CV_16S), accumulated over several
// tiles (one per thread) and merged.
class GradientHistogram {
 public:
  GradientHistogram();
  // dx, dy: CV_16SC1 of the same size; mask: CV_8UC1 (nonzero = counted) or empty for all pixels.
  void Add(const cv::Mat& dx, const cv::Mat& dy, const cv::Mat& mask);
  // The same counts as Add on cv::spatialGradient(gray, dx, dy, 3, BORDER_REPLICATE) with a mask
  // of `spans` (CV_8UC1 gray; spans inside it, no two overlapping), but the derivatives are
  // computed at the spans' pixels only and never stored: a ring's histogram needs neither image,
  // and a ring sector's box holds two to three times the ring's pixels.
  void AddSobel(const cv::Mat& gray, const std::vector<PixelSpan>& spans);
  void Merge(const GradientHistogram& other);
  long long count() const { return count_; }
  const std::vector<long long>& bins() const { return bins_; }  // bin i: magnitude i
  // Otsu's split of the magnitude histogram (flat background vs edge ramps), used as the high
  // threshold and low = low_ratio · high. Floored at `noise_factor` × the median magnitude, so a
  // region without edges does not turn its noise into edges.
  CannyThresholds OtsuThresholds(double low_ratio = 0.5, double noise_factor = 4.0) const;

 private:
  std::vector<long long> bins_;  // unit-width bins of the L1 magnitude
  long long count_ = 0;
};

struct EdgeChain {
  std::vector<Eigen::Vector2d> points;  // ordered pixel centres (image coordinates)
  bool closed = false;
};

struct EdgeChains {
  std::vector<EdgeChain> chains;
  // Where a gap was bridged (midpoint of the gap): corners there are artefacts (CSS rule t2).
  std::vector<Eigen::Vector2d> connection_points;
};

struct EdgeTraceOptions {
  double max_gap_px = 2.5;  // chain ends closer than this are joined
  int min_length = 20;      // shorter chains (after joining) are dropped

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

// Traces a binary edge map (CV_8UC1, nonzero = edge pixel) into 8-connected chains, then joins
// chain ends across gaps ≤ max_gap_px. Points are reported as pixel + offset (the tile origin).
EdgeChains TraceEdgeChains(const cv::Mat& edges, const EdgeTraceOptions& options = {},
                           const Eigen::Vector2d& offset = Eigen::Vector2d::Zero());

}  // namespace circlemetry
