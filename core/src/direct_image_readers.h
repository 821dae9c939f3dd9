// Readers for the frame layouts production cameras write — single-channel 8- or 16-bit PGM, PNG
// and strip TIFF — straight into the cv::Mat that LoadImageGray returns, beside cv::imread.
//
// Why not cv::imread alone: the first imread of a process builds OpenCV's codec registry, and
// Debian's build registers GDAL's drivers there whatever the format (~10 MiB paged in, half of
// what keeps a 64 Mpx frame's peak RSS above twice the frame), and its TIFF path decodes into a
// second frame-sized buffer before copying. These readers decode each row into its final place
// with libpng and libtiff, the libraries imgcodecs itself calls, so the pixels are the ones
// cv::imread returns (tests/cpp/core_image_io_test.cc compares them bit for bit).
//
// Anything else (colour, palettes, alpha, 1–4-bit gray, tiled or planar TIFF, JPEG, ...) is not
// theirs: they say so and LoadImageGray hands the file to cv::imread, which converts it as before.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "circlemetry/core/limits.h"

namespace circlemetry::internal {

enum class DirectRead {
  kDecoded,    // *image holds the frame (CV_8UC1 or CV_16UC1)
  kNotHandled  // another format or layout: use cv::imread
};

// Reads `path` when its signature is PGM (P5), PNG or TIFF and its layout is one of the above.
// Throws InputError naming the file when it has such a signature but is truncated or corrupt, or
// announces more than `max_pixels` (checked before any pixel memory is allocated; the fuzz target
// lowers it) or a side beyond limits::kMaxImageSide.
DirectRead ReadGrayFrameDirect(const std::string& path, cv::Mat* image,
                               double max_pixels = limits::kMaxImagePixels);

}  // namespace circlemetry::internal
