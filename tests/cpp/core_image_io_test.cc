// core/image_io.h: frames keep their bit depth, colour becomes gray, every failure names the
// file, and writers leave no partial file behind.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/image_io.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

void WriteText(const fs::path& p, const std::string& contents) { std::ofstream(p) << contents; }

TEST(LoadImageGray, KeepsDepthAndConvertsColour) {
  const fs::path dir = circlemetry::testing::ScratchDir("cli_images");
  cv::Mat img16(5, 7, CV_16UC1);
  for (int r = 0; r < img16.rows; ++r)
    for (int c = 0; c < img16.cols; ++c)
      img16.at<uint16_t>(r, c) = static_cast<uint16_t>(r * 9000 + c);
  const std::string p16 = (dir / "deep.png").string();
  WritePngAtomic(p16, img16);
  const cv::Mat back16 = LoadImageGray(p16);
  ASSERT_EQ(back16.type(), CV_16UC1);
  EXPECT_EQ(cv::norm(back16, img16, cv::NORM_INF), 0.0);
  EXPECT_THROW(LoadImageGray(p16, /*allow_16bit=*/false), InputError);

  cv::Mat colour(4, 4, CV_8UC3, cv::Scalar(10, 20, 30));
  const std::string pc = (dir / "colour.ppm").string();
  WriteImageAtomic(pc, colour);
  const cv::Mat gray = LoadImageGray(pc);
  ASSERT_EQ(gray.type(), CV_8UC1);
  EXPECT_NEAR(gray.at<uint8_t>(0, 0), 0.114 * 10 + 0.587 * 20 + 0.299 * 30, 1.0);
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << "left " << e.path();
  }
}

TEST(LoadImageGray, CorruptMissingAndEmptyImagesNameTheFile) {
  const fs::path dir = circlemetry::testing::ScratchDir("cli_bad_images");
  // A real PNG cut in half: the header parses, the data does not.
  cv::Mat img(64, 64, CV_8UC1);
  cv::randu(img, 0, 255);
  std::vector<uchar> bytes;
  ASSERT_TRUE(cv::imencode(".png", img, bytes));
  const std::string truncated = (dir / "truncated.png").string();
  std::ofstream(truncated, std::ios::binary)
      .write(reinterpret_cast<const char*>(bytes.data()),
             static_cast<std::streamsize>(bytes.size() / 2));
  const std::string garbage = (dir / "garbage.png").string();
  WriteText(garbage, "this is not a png");
  const std::string empty = (dir / "empty.png").string();
  WriteText(empty, "");
  for (const std::string& p : {truncated, garbage, empty, (dir / "missing.png").string()}) {
    try {
      LoadImageGray(p);
      ADD_FAILURE() << "no error for " << p;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(p + ": ", 0), 0u) << e.what();
    }
  }
}

TEST(WriteImageAtomic, RejectsEmptyImagesAndUnknownFormatsWithoutLeavingFiles) {
  const fs::path dir = circlemetry::testing::ScratchDir("cli_write_images");
  EXPECT_THROW(WritePngAtomic((dir / "e.png").string(), cv::Mat()), InputError);
  EXPECT_THROW(WriteImageAtomic((dir / "x.unknownfmt").string(), cv::Mat::zeros(3, 3, CV_8U)),
               InputError);
  EXPECT_THROW(WritePngAtomic((dir / "x.jpg").string(), cv::Mat::zeros(3, 3, CV_8U)), InputError);
  EXPECT_TRUE(fs::is_empty(dir));
}

}  // namespace
}  // namespace circlemetry
