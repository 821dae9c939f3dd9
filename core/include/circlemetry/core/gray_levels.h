// The grey levels a frame really uses, whatever its container.
//
// Industrial cameras deliver 10-, 12- or 14-bit data in 16-bit containers, right-aligned (values
// 0..2^b − 1) or left-aligned (shifted up to the container's top bits). Dividing a 16-bit frame
// by 257 assumes the full 16-bit range: a right-aligned 12-bit frame then has a grey-level range
// of ~14 and every contrast test fails. Here the data's range is inferred from the frame itself:
// the full scale is the smallest 2^b − 1 (b = 8..16) that holds its largest value, so
// right-aligned b-bit data get 2^b − 1, left-aligned data and full-range 16-bit data 65535, and
// 8-bit data 255. It is a power-of-two gain, not a stretch to the frame's own min..max, so a flat
// or noisy frame keeps its low contrast and is still refused as such.
#pragma once

#include <opencv2/core.hpp>

namespace circlemetry {

struct GrayLevels {
  int container_bits = 8;  // 8 (CV_8U) or 16 (CV_16U)
  int data_bits = 8;       // bits the values use: full_scale = 2^data_bits − 1
  double full_scale = 255.0;
  // Working 8-bit grey levels per raw value (1 for 8-bit frames, 1/257 for full-range 16-bit).
  double to8() const { return 255.0 / full_scale; }
};

// From the largest value of `image` (CV_8UC1 or CV_16UC1; throws InputError otherwise); where a
// caller already holds a sample of the frame (e.g. a decimated copy in raw values) it can pass
// its maximum instead: GrayLevelsFromMax.
GrayLevels MeasureGrayLevels(const cv::Mat& image);
GrayLevels GrayLevelsFromMax(int container_bits, double max_value);

// The frame in working 8-bit grey levels (a view, not a copy, for 8-bit frames).
cv::Mat ToWorking8(const cv::Mat& image, const GrayLevels& levels);

}  // namespace circlemetry
