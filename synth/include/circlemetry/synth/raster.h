// Area-coverage rasterisation of polygonal regions: the first stage of the synthetic image model.
//
// Each pixel receives the exact fraction of its area covered by a region (up to the y sampling
// below), not a thresholded 0/1. Regions are unions of closed polygons in pixel coordinates
// (OpenCV convention: pixel (u, v) covers [u−½, u+½] × [v−½, v+½]). Coverage is exact along x and
// integrated over y by the midpoint rule on `subrows_per_pixel` sub-scanlines per pixel row, so the
// work is proportional to the length of the boundary (times the sub-row count), not to the area;
// interiors are filled with a run-length difference array.
//
// Several layers add up linearly: value = base + Σ weight_k · coverage_k. That models nested
// regions exactly (a dark circle on a light board on a background: weights board−background and
// circle−board, with circle ⊂ board).
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <vector>

namespace circlemetry::synth {

// A closed polygon (the closing edge back to the first vertex is implied), either orientation,
// not self-intersecting. Inside is decided by the even-odd rule per polygon.
using Polygon = std::vector<Eigen::Vector2d>;

// One region (the union of its polygons, overlaps counted once) and what it adds to the image.
struct CoverageLayer {
  std::vector<Polygon> polygons;
  double weight = 1.0;
};

struct RasterOptions {
  int subrows_per_pixel = 16;  // y samples per pixel row (midpoint rule); x is exact

  // std::invalid_argument unless subrows_per_pixel >= 1.
  void Validate() const;
};

// The image base + Σ weight·coverage (CV_32F, width × height). Throws std::invalid_argument for a
// non-positive size or option, or a non-finite vertex.
cv::Mat RasterizeLayers(int width, int height, double base_value,
                        const std::vector<CoverageLayer>& layers,
                        const RasterOptions& options = {});

// Coverage of a single region, in [0, 1] (CV_32F): a convenience for tests and tools.
cv::Mat RasterizeCoverage(int width, int height, const std::vector<Polygon>& polygons,
                          const RasterOptions& options = {});

}  // namespace circlemetry::synth
