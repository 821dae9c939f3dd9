// mrcal's optimization_inputs writer (mrcal_optimization_inputs.h): CRC-32, base85 and .npy
// against Python's own values, the stored zip parsed back from its bytes (local headers, CRCs,
// central directory), the dict of a kMrcal result read back array by array, and the
// .cameramodel that carries it read by libmrcal's C reader. mrcal's Python and its tools open the
// same files in tests/python/test_mrcal_interop.py.
#include <gtest/gtest.h>

#include <cstring>
#include <map>

#include "circlemetry/calib/mrcal_optimization_inputs.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"

namespace circlemetry {
namespace {

uint64_t LE(const std::string& s, size_t at, int bytes) {
  uint64_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s.at(at + i));
  return v;
}

// A zip reader just strict enough for our writer: every local header checked against the central
// directory, the CRC recomputed. Returns name → contents.
std::map<std::string, std::string> ReadStoredZip(const std::string& zip) {
  EXPECT_GE(zip.size(), 22u);
  const size_t eocd = zip.size() - 22;
  EXPECT_EQ(LE(zip, eocd, 4), 0x06054b50u);
  const size_t entries = LE(zip, eocd + 10, 2);
  const size_t cd_size = LE(zip, eocd + 12, 4), cd_offset = LE(zip, eocd + 16, 4);
  EXPECT_EQ(cd_offset + cd_size, eocd);
  std::map<std::string, std::string> files;
  size_t at = cd_offset;
  for (size_t e = 0; e < entries; ++e) {
    EXPECT_EQ(LE(zip, at, 4), 0x02014b50u);
    EXPECT_EQ(LE(zip, at + 10, 2), 0u);  // stored
    const uint32_t crc = LE(zip, at + 16, 4);
    const size_t size = LE(zip, at + 20, 4);
    EXPECT_EQ(LE(zip, at + 24, 4), size);
    const size_t name_len = LE(zip, at + 28, 2);
    const size_t local = LE(zip, at + 42, 4);
    const std::string name = zip.substr(at + 46, name_len);
    at += 46 + name_len + LE(zip, at + 30, 2) + LE(zip, at + 32, 2);

    EXPECT_EQ(LE(zip, local, 4), 0x04034b50u) << name;
    EXPECT_EQ(LE(zip, local + 8, 2), 0u) << name;
    EXPECT_EQ(LE(zip, local + 14, 4), crc) << name;
    EXPECT_EQ(LE(zip, local + 18, 4), size) << name;
    EXPECT_EQ(LE(zip, local + 22, 4), size) << name;
    EXPECT_EQ(zip.substr(local + 30, LE(zip, local + 26, 2)), name);
    const std::string contents = zip.substr(local + 30 + name_len + LE(zip, local + 28, 2), size);
    EXPECT_EQ(npz::Crc32(contents), crc) << name;
    files[name] = contents;
  }
  return files;
}

struct Npy {
  std::string header;
  std::string data;
};

Npy ParseNpy(const std::string& npy) {
  EXPECT_EQ(npy.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const size_t len = LE(npy, 8, 2);
  EXPECT_EQ((10 + len) % 64, 0u);  // data aligned as numpy writes them
  EXPECT_EQ(npy.at(10 + len - 1), '\n');
  return {npy.substr(10, len), npy.substr(10 + len)};
}

std::vector<double> DoublesOf(const std::string& data) {
  std::vector<double> v(data.size() / 8);
  for (size_t i = 0; i < v.size(); ++i) {
    const uint64_t bits = LE(data, 8 * i, 8);
    std::memcpy(&v[i], &bits, 8);
  }
  return v;
}

TEST(MrcalInterop, Crc32AndBase85MatchPython) {
  EXPECT_EQ(npz::Crc32("123456789"), 0xCBF43926u);  // the CRC-32 check value (zlib.crc32)
  EXPECT_EQ(npz::Crc32(""), 0u);
  // base64.b85encode of the same bytes, Python 3.11.
  EXPECT_EQ(npz::Base85Encode(""), "");
  EXPECT_EQ(npz::Base85Encode("h"), "Xa");
  EXPECT_EQ(npz::Base85Encode("hello"), "Xk~0{Zv");
  EXPECT_EQ(npz::Base85Encode(std::string(4, '\0')), "00000");
  EXPECT_EQ(npz::Base85Encode(std::string(5, '\xff')), "|NsC0{{");
  EXPECT_EQ(npz::Base85Encode(std::string("\0\1\2\3\4\5\6\7\x08\x09", 10)), "009C61O)~M2nh");
}

TEST(MrcalInterop, NpyHeaderIsNumpys) {
  const Npy scalar = ParseNpy(npz::NpyFile("<f8", {}, std::string(8, '\0')));
  EXPECT_EQ(scalar.header.substr(0, 60),
            "{'descr': '<f8', 'fortran_order': False, 'shape': (), }     ");
  EXPECT_EQ(ParseNpy(npz::NpyFile("<i4", {3}, std::string(12, '\0'))).header.find("(3,)"), 50u);
  const Npy four = ParseNpy(npz::NpyFile("<f8", {6, 5, 7, 3}, std::string(8 * 630, '\0')));
  EXPECT_NE(four.header.find("'shape': (6, 5, 7, 3), }"), std::string::npos);
  EXPECT_EQ(four.data.size(), 8u * 630);
}

TEST(MrcalInterop, StoredZipRoundTrips) {
  std::string binary;
  for (int i = 0; i < 1000; ++i) binary.push_back(static_cast<char>(i * 37));
  const auto files =
      ReadStoredZip(npz::StoredZip({{"a.npy", "abc"}, {"b.npy", binary}, {"empty.npy", ""}}));
  ASSERT_EQ(files.size(), 3u);
  EXPECT_EQ(files.at("a.npy"), "abc");
  EXPECT_EQ(files.at("b.npy"), binary);
  EXPECT_EQ(files.at("empty.npy"), "");
  EXPECT_EQ(npz::StoredZip({{"x", "y"}}), npz::StoredZip({{"x", "y"}}));  // reproducible bytes
}

// A kMrcal result as Calibrate returns it, made by hand: two used views and a rejected one.
CalibrationResult MrcalResult(const BoardSpec& board) {
  CalibrationResult r;
  r.method = CalibrationMethod::kMrcal;
  r.status = CalibrationStatus::kOk;
  r.camera = Camera(LensModelId::kOpenCV5, 640, 480,
                    {500.5, 501.25, 319.5, 239.5, -0.1, 0.01, 1e-4, -2e-4, 1.0 / 3});
  r.views.resize(3);
  for (int v = 0; v < 3; ++v) {
    ViewResult& view = r.views[v];
    view.source = "view" + std::to_string(v) + ".png";
    view.used = v != 1;
    if (!view.used) continue;
    view.rvec = {0.1 * v, -0.2, 0.05};
    view.tvec = {-30, -20, 400.0 + v};
    for (int idx : {0, 4, board.NumCircles() - 1}) {
      CircleResidual c;
      c.index = idx;
      c.observed_px = {100.0 + idx + v, 50.0 + 2 * idx};
      if (idx == 4 && v == 2) c.weight = 0.25;  // mrcal's convention too: written as it is
      view.circles.push_back(c);
    }
  }
  return r;
}

TEST(MrcalInterop, OptimizationInputsHoldTheProblem) {
  BoardSpec board;
  board.pattern = BoardPattern::kAsymmetricCircles;  // the grid is 2·cols wide, half missing
  board.rows = 3;
  board.cols = 4;
  board.spacing_mm = 7.5;
  const CalibrationResult result = MrcalResult(board);
  CalibrationOptions options;
  options.method = CalibrationMethod::kMrcal;
  options.fixed_groups = {ParamGroup::kDistortion};
  const auto files = ReadStoredZip(MrcalOptimizationInputsNpz(result, board, options));
  EXPECT_EQ(files.size(), 20u);

  const Npy intrinsics = ParseNpy(files.at("intrinsics.npy"));
  EXPECT_NE(intrinsics.header.find("'<f8'"), std::string::npos);
  EXPECT_NE(intrinsics.header.find("(1, 9)"), std::string::npos);
  EXPECT_EQ(DoublesOf(intrinsics.data), result.camera.params());  // bit for bit

  const Npy frames = ParseNpy(files.at("frames_rt_toref.npy"));
  EXPECT_NE(frames.header.find("(2, 6)"), std::string::npos);
  EXPECT_EQ(DoublesOf(frames.data),
            (std::vector<double>{0, -0.2, 0.05, -30, -20, 400, 0.2, -0.2, 0.05, -30, -20, 402}));

  const Npy obs = ParseNpy(files.at("observations_board.npy"));
  EXPECT_NE(obs.header.find("(2, 3, 8, 3)"), std::string::npos);
  const std::vector<double> o = DoublesOf(obs.data);
  ASSERT_EQ(o.size(), 2u * 3 * 8 * 3);
  // Circle 4 = row 1, col 0 → grid column 2·0 + 1 % 2 = 1; the last (row 2, col 3) → column 6.
  auto at = [&](int f, int row, int col) { return &o[3 * ((f * 3 + row) * 8 + col)]; };
  EXPECT_EQ(at(0, 0, 0)[0], 100.0);
  EXPECT_EQ(at(0, 1, 1)[0], 104.0);
  EXPECT_EQ(at(0, 1, 1)[1], 58.0);
  EXPECT_EQ(at(0, 1, 1)[2], 1.0);
  EXPECT_EQ(at(1, 2, 6)[0], 113.0);
  EXPECT_EQ(at(1, 1, 1)[2], 0.25);  // the third input view's circle 4, its weight
  EXPECT_EQ(at(1, 0, 2)[2], -1.0);  // missing: ignored by mrcal
  int valid = 0;
  for (size_t i = 2; i < o.size(); i += 3) valid += o[i] > 0;
  EXPECT_EQ(valid, 6);

  const Npy idx = ParseNpy(files.at("indices_frame_camintrinsics_camextrinsics.npy"));
  EXPECT_NE(idx.header.find("'<i4'"), std::string::npos);
  EXPECT_EQ(idx.data, std::string("\0\0\0\0\0\0\0\0\xff\xff\xff\xff"
                                  "\1\0\0\0\0\0\0\0\xff\xff\xff\xff",
                                  24));
  EXPECT_EQ(ParseNpy(files.at("lensmodel.npy")).data.size(), 4u * 17);  // LENSMODEL_OPENCV5
  EXPECT_EQ(ParseNpy(files.at("do_optimize_intrinsics_distortions.npy")).data, std::string(1, 0));
  EXPECT_EQ(ParseNpy(files.at("do_optimize_intrinsics_core.npy")).data, std::string(1, 1));
  EXPECT_EQ(ParseNpy(files.at("do_apply_regularization.npy")).data, std::string(1, 0));
  EXPECT_EQ(DoublesOf(ParseNpy(files.at("calibration_object_spacing.npy")).data),
            std::vector<double>{7.5});
  options.mrcal_regularization = true;  // the mrcal method's regularisation, as it solved
  EXPECT_EQ(ParseNpy(ReadStoredZip(MrcalOptimizationInputsNpz(result, board, options))
                         .at("do_apply_regularization.npy"))
                .data,
            std::string(1, 1));
  const Npy none = ParseNpy(files.at("calobject_warp.npy"));  // None is '' for mrcal
  EXPECT_NE(none.header.find("'<U1'"), std::string::npos);
  EXPECT_EQ(none.data, std::string(4, '\0'));
}

TEST(MrcalInterop, CameraModelCarriesTheBlobAndReadsBack) {
  BoardSpec board;
  const CalibrationResult result = MrcalResult(board);
  CameraFile file;
  file.camera = result.camera;
  file.method = "mrcal";
  const std::string text =
      MrcalCameraModelWithOptimizationInputs(file, result, board, CalibrationOptions{});
  EXPECT_NE(text.find("'icam_intrinsics': 0,"), std::string::npos);
  const size_t blob = text.find("'optimization_inputs': b'");
  ASSERT_NE(blob, std::string::npos);
  EXPECT_LT(blob, text.rfind('}'));
  // libmrcal's reader skips the blob; the camera comes back exactly.
  const CameraFile back = ParseMrcalCameraModel(text, "test.cameramodel");
  EXPECT_EQ(back.camera.params(), result.camera.params());
  EXPECT_EQ(back.camera.width(), 640);
}

TEST(MrcalInterop, OnlyTheMrcalMethodHasInputs) {
  BoardSpec board;
  CalibrationResult result = MrcalResult(board);
  result.method = CalibrationMethod::kIterate;
  try {
    MrcalOptimizationInputsNpz(result, board, CalibrationOptions{});
    FAIL() << "an iterate result was given mrcal inputs";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("method is iterate"), std::string::npos) << e.what();
  }
  result = MrcalResult(board);
  board.pattern = BoardPattern::kHexagonalCircles;
  EXPECT_THROW(MrcalOptimizationInputsNpz(result, board, CalibrationOptions{}), InputError);
  CameraFile other;
  other.camera = Camera(LensModelId::kOpenCV5, 640, 480, {400, 400, 320, 240, 0, 0, 0, 0, 0});
  EXPECT_THROW(MrcalCameraModelWithOptimizationInputs(other, MrcalResult(BoardSpec{}), BoardSpec{},
                                                      CalibrationOptions{}),
               InputError);
}

}  // namespace
}  // namespace circlemetry
