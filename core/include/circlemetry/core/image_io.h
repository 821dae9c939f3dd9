// Reading and writing the images every tool and library entry point takes from disk, with one
// set of rules: a frame keeps its bit depth (8- or 16-bit containers; gray_levels.h then finds the
// bits the data really use), colour files become gray, and every failure is an InputError naming
// the file. Writers replace their file atomically (file_util.h), so a crash never leaves half an
// image behind.
#pragma once

#include <opencv2/core.hpp>
#include <string>

namespace circlemetry {

// A single-channel image (colour files are converted to gray) keeping its bit depth: CV_8U, or
// CV_16U when allow_16bit. Throws InputError naming the file when it is missing, a directory,
// unreadable/corrupt, empty, or of another depth.
cv::Mat LoadImageGray(const std::string& path, bool allow_16bit = true);

// Encodes with cv::imencode (format from the extension: .png, .pgm, .tif, ...) and writes
// atomically. Throws InputError for an empty image or unknown extension, std::runtime_error when
// the file cannot be written.
void WriteImageAtomic(const std::string& path, const cv::Mat& image);
// Same, but the path must end in .png (lossless, 8 or 16 bit).
void WritePngAtomic(const std::string& path, const cv::Mat& image);

}  // namespace circlemetry
