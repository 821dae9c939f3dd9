#include "circlemetry/core/image_io.h"

#include <cctype>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <system_error>
#include <vector>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "direct_image_readers.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

}  // namespace

cv::Mat LoadImageGray(const std::string& path, bool allow_16bit) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": no such image file");
  if (fs::is_directory(path, ec)) throw InputError(path + ": is a directory, not an image");
  cv::Mat img;
  if (internal::ReadGrayFrameDirect(path, &img) == internal::DirectRead::kNotHandled) {
    try {
      img = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
    } catch (const cv::Exception& e) {
      throw InputError(path + ": cannot decode image (" + e.what() + ")");
    }
  }
  if (img.empty()) {
    throw InputError(path + ": cannot read image (corrupt, truncated or unsupported format)");
  }
  if (img.channels() != 1) throw InputError(path + ": expected a single-channel image");
  if (img.depth() == CV_16U && !allow_16bit) {
    throw InputError(path + ": 16-bit image where an 8-bit one is required");
  }
  if (img.depth() != CV_8U && img.depth() != CV_16U) {
    throw InputError(path + ": unsupported pixel depth (need 8 or 16 bit unsigned)");
  }
  return img;
}

void WriteImageAtomic(const std::string& path, const cv::Mat& image) {
  if (image.empty()) throw InputError(path + ": refusing to write an empty image");
  const std::string ext = LowercaseExtension(path);
  if (ext.empty()) throw InputError(path + ": no file extension to choose the image format");
  std::vector<uchar> bytes;
  bool ok = false;
  try {
    ok = cv::imencode(ext, image, bytes);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": cannot encode image as " + ext + " (" + e.what() + ")");
  }
  if (!ok) throw InputError(path + ": cannot encode image as " + ext);
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

void WritePngAtomic(const std::string& path, const cv::Mat& image) {
  if (LowercaseExtension(path) != ".png") {
    throw InputError(path + ": PNG output must end in .png");
  }
  WriteImageAtomic(path, image);
}

}  // namespace circlemetry
