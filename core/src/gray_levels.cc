#include "circlemetry/core/gray_levels.h"

#include <algorithm>
#include <cmath>

#include "circlemetry/core/errors.h"

namespace circlemetry {

GrayLevels GrayLevelsFromMax(int container_bits, double max_value) {
  GrayLevels g;
  g.container_bits = container_bits;
  g.data_bits = 8;
  if (container_bits == 16) {
    while (g.data_bits < 16 && max_value > std::ldexp(1.0, g.data_bits) - 1.0) ++g.data_bits;
  }
  g.full_scale = std::ldexp(1.0, g.data_bits) - 1.0;
  return g;
}

GrayLevels MeasureGrayLevels(const cv::Mat& image) {
  if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_16UC1))
    throw InputError("expected a non-empty 8- or 16-bit single-channel image");
  if (image.depth() == CV_8U) return GrayLevelsFromMax(8, 255);
  // Every k-th row, so a 64-Mpx frame costs ~1 Mpx of reads: the full scale follows from the
  // background level, which any sample of rows shows.
  const int step = std::max(1, static_cast<int>(std::lround(image.total() / 1.0e6)));
  double max_value = 0;
  for (int y = 0; y < image.rows; y += step) {
    double lo = 0, hi = 0;
    cv::minMaxLoc(image.row(y), &lo, &hi);
    max_value = std::max(max_value, hi);
  }
  return GrayLevelsFromMax(16, max_value);
}

cv::Mat ToWorking8(const cv::Mat& image, const GrayLevels& levels) {
  if (image.depth() == CV_8U) return image;
  cv::Mat out;
  image.convertTo(out, CV_8U, levels.to8());
  return out;
}

}  // namespace circlemetry
