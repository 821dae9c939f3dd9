// core/image_io.h: frames keep their bit depth, colour becomes gray, every failure names the
// file, and writers leave no partial file behind. The direct PGM/PNG/TIFF readers
// (core/src/direct_image_readers.h) must return exactly cv::imread's pixels.
#include <gtest/gtest.h>
#include <png.h>
#include <tiffio.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "../../core/src/direct_image_readers.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/image_io.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

void WriteText(const fs::path& p, const std::string& contents) { std::ofstream(p) << contents; }

// A frame whose every pixel differs from its neighbours, over the container's whole range.
cv::Mat Pattern(int rows, int cols, int type) {
  cv::Mat m(rows, cols, type);
  cv::RNG rng(7);
  rng.fill(m, cv::RNG::UNIFORM, 0, type == CV_16UC1 ? 65536 : 256);
  return m;
}

// What LoadImageGray promised before the direct readers: cv::imread, gray, any depth.
cv::Mat ReadWithOpenCv(const std::string& path) {
  return cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_GRAYSCALE);
}

void ExpectSamePixels(const cv::Mat& a, const cv::Mat& b, const std::string& what) {
  ASSERT_EQ(a.type(), b.type()) << what;
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0) << what;
}

// A PGM with a hand-written header: maxval and comments as other writers put them.
void WritePgm(const std::string& path, const cv::Mat& m, int maxval, const std::string& header) {
  std::ofstream out(path, std::ios::binary);
  out << header << maxval << "\n";
  for (int r = 0; r < m.rows; ++r) {
    for (int c = 0; c < m.cols; ++c) {
      if (m.depth() == CV_16U) {
        const uint16_t v = m.at<uint16_t>(r, c);
        out.put(static_cast<char>(v >> 8)).put(static_cast<char>(v & 0xff));
      } else {
        out.put(static_cast<char>(m.at<uint8_t>(r, c)));
      }
    }
  }
}

// An Adam7-interlaced gray PNG, which cv::imwrite does not write.
void WriteInterlacedPng(const std::string& path, const cv::Mat& m) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_init_io(png, f);
  const int depth = m.depth() == CV_16U ? 16 : 8;
  png_set_IHDR(png, info, m.cols, m.rows, depth, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_ADAM7,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (depth == 16) png_set_swap(png);
  std::vector<png_bytep> rows(m.rows);
  for (int r = 0; r < m.rows; ++r) rows[r] = const_cast<png_bytep>(m.ptr(r));
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
}

// A gray strip TIFF in the given byte order ("b" big-endian, "l" little), compression and strip
// height, written by libtiff.
void WriteTiff(const std::string& path, const cv::Mat& m, const char* order, uint16_t compression,
               uint32_t rows_per_strip) {
  TIFF* t = TIFFOpen(path.c_str(), (std::string("w") + order).c_str());
  ASSERT_NE(t, nullptr);
  const int bits = m.depth() == CV_16U ? 16 : 8;
  TIFFSetField(t, TIFFTAG_IMAGEWIDTH, static_cast<uint32_t>(m.cols));
  TIFFSetField(t, TIFFTAG_IMAGELENGTH, static_cast<uint32_t>(m.rows));
  TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, 1);
  TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, bits);
  TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
  TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(t, TIFFTAG_COMPRESSION, compression);
  TIFFSetField(t, TIFFTAG_ROWSPERSTRIP, rows_per_strip);
  for (int r = 0; r < m.rows; ++r) {
    ASSERT_EQ(TIFFWriteScanline(t, const_cast<uchar*>(m.ptr(r)), r, 0), 1);
  }
  TIFFClose(t);
}

TEST(DirectImageReaders, ReturnExactlyOpenCvsPixelsForEveryHandledLayout) {
  const fs::path dir = circlemetry::testing::ScratchDir("direct_readers");
  const cv::Mat m8 = Pattern(37, 53, CV_8UC1), m16 = Pattern(37, 53, CV_16UC1);
  std::vector<std::string> files;
  auto add = [&](const std::string& name) { return files.emplace_back((dir / name).string()); };
  ASSERT_TRUE(cv::imwrite(add("gray8.png"), m8));
  ASSERT_TRUE(cv::imwrite(add("gray16.png"), m16));
  WriteInterlacedPng(add("interlaced8.png"), m8);
  WriteInterlacedPng(add("interlaced16.png"), m16);
  ASSERT_TRUE(cv::imwrite(add("gray8.pgm"), m8));
  ASSERT_TRUE(cv::imwrite(add("gray16.pgm"), m16));
  // 10-bit data with its true maxval, and a 7-bit one with comments in the header.
  cv::Mat m10 = m16 / 64, m7 = m8 / 2;
  WritePgm(add("ten_bit.pgm"), m10, 1023, "P5\n# 10-bit sensor\n53 37\n");
  WritePgm(add("seven_bit.pgm"), m7, 127, "P5 53\t37 # w h\n");
  ASSERT_TRUE(cv::imwrite(add("lzw8.tif"), m8));  // OpenCV's default TIFF compression
  ASSERT_TRUE(cv::imwrite(add("raw16.tif"), m16, {cv::IMWRITE_TIFF_COMPRESSION, 1}));
  WriteTiff(add("big_endian16.tif"), m16, "b", COMPRESSION_NONE, 5);
  WriteTiff(add("deflate8_strips.tif"), m8, "l", COMPRESSION_ADOBE_DEFLATE, 4);
  WriteTiff(add("one_strip16.tif"), m16, "l", COMPRESSION_NONE, 37);
  for (const std::string& f : files) {
    cv::Mat direct;
    ASSERT_EQ(internal::ReadGrayFrameDirect(f, &direct), internal::DirectRead::kDecoded) << f;
    const cv::Mat reference = ReadWithOpenCv(f);
    ASSERT_FALSE(reference.empty()) << f;
    ExpectSamePixels(direct, reference, f);
    ExpectSamePixels(LoadImageGray(f), reference, f);
  }
}

TEST(DirectImageReaders, LeaveOtherLayoutsToOpenCv) {
  const fs::path dir = circlemetry::testing::ScratchDir("direct_readers_other");
  cv::Mat colour(9, 11, CV_8UC3);
  cv::RNG(3).fill(colour, cv::RNG::UNIFORM, 0, 256);
  cv::Mat gray_alpha(9, 11, CV_8UC4, cv::Scalar(40, 40, 40, 128));
  std::vector<std::string> files;
  for (const char* name : {"colour.png", "colour.tif", "colour.ppm", "colour.jpg"}) {
    files.push_back((dir / name).string());
    ASSERT_TRUE(cv::imwrite(files.back(), colour));
  }
  files.push_back((dir / "alpha.png").string());
  ASSERT_TRUE(cv::imwrite(files.back(), gray_alpha));
  for (const std::string& f : files) {
    cv::Mat direct;
    EXPECT_EQ(internal::ReadGrayFrameDirect(f, &direct), internal::DirectRead::kNotHandled) << f;
    ExpectSamePixels(LoadImageGray(f), ReadWithOpenCv(f), f);
  }
}

TEST(DirectImageReaders, TruncatedOrMalformedFramesNameTheFile) {
  const fs::path dir = circlemetry::testing::ScratchDir("direct_readers_bad");
  const cv::Mat m16 = Pattern(40, 30, CV_16UC1);
  std::vector<std::string> bad;
  auto cut = [&](const std::string& name, size_t keep_of_100) {
    const std::string full = (dir / ("full_" + name)).string();
    const std::string part = (dir / name).string();
    std::ifstream in(full, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(part, std::ios::binary) << bytes.substr(0, bytes.size() * keep_of_100 / 100);
    bad.push_back(part);
  };
  ASSERT_TRUE(cv::imwrite((dir / "full_cut.pgm").string(), m16));
  cut("cut.pgm", 70);
  WriteTiff((dir / "full_cut.tif").string(), m16, "l", COMPRESSION_NONE, 8);
  cut("cut.tif", 60);
  cut("header_only.tif", 1);
  WriteText(dir / "no_size.pgm", "P5\n# nothing else\n");
  WriteText(dir / "letters.pgm", "P5\n12 ab\n255\n");
  WriteText(dir / "maxval.pgm", "P5\n2 2\n70000\nabcdefgh");
  WriteText(dir / "huge.pgm", "P5\n100000 100000\n255\n");
  for (const char* name : {"no_size.pgm", "letters.pgm", "maxval.pgm", "huge.pgm"}) {
    bad.push_back((dir / name).string());
  }
  for (const std::string& p : bad) {
    try {
      LoadImageGray(p);
      ADD_FAILURE() << "no error for " << p;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()).rfind(p + ": ", 0), 0u) << e.what();
    }
  }
}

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
