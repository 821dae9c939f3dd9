// Coarse circle candidates: elliptic blobs of one polarity, found on a reduced copy of the image at
// several threshold levels (like OpenCV's SimpleBlobDetector, but on an image 4–8× smaller and with
// no area cap), reported in full-resolution pixels. They only seed the sub-pixel contour fit
// (circle_edge_refiner.h); their centres carry threshold and blur bias and are never measurements.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

#include "circlemetry/calib/board.h"

namespace circlemetry {

struct BlobCandidateOptions {
  // Reduction factor of the coarse image; 0 picks the largest integer factor that keeps the long
  // side ≥ coarse_target_size px.
  int downscale = 0;
  // 500 keeps circles of ≥ ~50 px (full resolution) at ≥ 3 coarse px on a 9216-px frame; smaller
  // circles are found when the detector retries at finer scales (DetectorOptions).
  int coarse_target_size = 500;
  int num_threshold_levels = 10;    // spread between the 2nd and 98th intensity percentiles
  int min_repeatability = 2;        // a blob must appear at this many levels
  double min_area_coarse_px = 6.0;  // in the reduced image
  double max_area_fraction = 0.05;  // of the reduced image
  // Filled-ellipse test on the blob's second moments: area / (4π√det Σ) is 1 for an ellipse.
  double min_ellipse_area_ratio = 0.80;
  double max_ellipse_area_ratio = 1.15;
  double max_axis_ratio = 6.0;  // a/b of the moment ellipse

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

struct BlobCandidate {
  Eigen::Vector2d center{0, 0};  // full-resolution pixels (OpenCV convention)
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();  // second central moments, full-res px²
  double area_px = 0.0;                                  // full-resolution px²
  int num_levels = 0;                                    // thresholds at which the blob was seen
  // Semi-axes and direction of the moment ellipse (a filled ellipse has Σ = diag(a², b²)/4).
  double semi_major() const;
  double semi_minor() const;
  double angle_rad() const;
};

struct BlobCandidateStats {
  int downscale = 1;
  int blobs_per_level_max = 0;
  int groups = 0;
};

// `gray` is CV_8UC1 or CV_16UC1. Candidates are the blobs that are darker (kDarkOnLight) or lighter
// (kLightOnDark) than their surroundings.
std::vector<BlobCandidate> FindBlobCandidates(const cv::Mat& gray, Polarity polarity,
                                              const BlobCandidateOptions& options = {},
                                              BlobCandidateStats* stats = nullptr);

}  // namespace circlemetry
