// Camera file I/O: camera.json, OpenCV FileStorage and mrcal .cameramodel.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/mrcal_c.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

// Parameters that need every one of the 17 digits, plus awkward values: 1/3, tiny, negative zero.
std::vector<double> HardParams(LensModelId id) {
  std::vector<double> p = {27890.123456789012, 27891.987654321098, 4607.5000000000009,
                           3499.4999999999995};
  const std::vector<double> d = {-0.12345678901234567,
                                 1.0 / 3.0,
                                 1.234567890123456e-7,
                                 -0.0,
                                 0.052631578947368418,
                                 1e-300,
                                 -2.5e-17,
                                 0.1};
  p.insert(p.end(), d.begin(), d.begin() + GetLensModelInfo(id).num_distortion);
  return p;
}

CameraFile HardCamera(LensModelId id) {
  CameraFile f;
  f.camera = Camera(id, 9216, 7000, HardParams(id));
  return f;
}

bool BitEqual(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

void ExpectBitExact(const std::vector<double>& expected, const std::vector<double>& actual) {
  ASSERT_EQ(expected.size(), actual.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_TRUE(BitEqual(expected[i], actual[i]))
        << "param " << i << ": " << std::hexfloat << expected[i] << " vs " << actual[i];
  }
}

void ExpectSameCamera(const Camera& expected, const Camera& actual) {
  EXPECT_EQ(expected.model(), actual.model());
  EXPECT_EQ(expected.width(), actual.width());
  EXPECT_EQ(expected.height(), actual.height());
  ExpectBitExact(expected.params(), actual.params());
}

void ExpectNoTempFiles(const std::string& dir) {
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
  }
}

class EveryModel : public ::testing::TestWithParam<LensModelId> {};

TEST_P(EveryModel, LosslessRoundTripInEveryFormat) {
  const std::string dir =
      testing::ScratchDir("camera_io_roundtrip_" + std::string(GetLensModelInfo(GetParam()).name));
  const CameraFile original = HardCamera(GetParam());
  for (const char* name :
       {"camera.json", "camera.yml", "camera.yaml", "camera.xml", "camera.cameramodel"}) {
    SCOPED_TRACE(name);
    const std::string path = dir + "/" + name;
    WriteCameraAny(path, original);
    const CameraFile back = ReadCameraAny(path);
    ExpectSameCamera(original.camera, back.camera);
    // And again: the second generation is byte-identical to the first.
    const std::string first = ReadTextFile(path);
    WriteCameraAny(path, back);
    EXPECT_EQ(first, ReadTextFile(path));
  }
  ExpectNoTempFiles(dir);
}

TEST_P(EveryModel, LibmrcalReadsOurCameramodelBitExactly) {
  const std::string dir =
      testing::ScratchDir("camera_io_mrcal_" + std::string(GetLensModelInfo(GetParam()).name));
  const CameraFile original = HardCamera(GetParam());
  const std::string path = dir + "/model.cameramodel";
  WriteMrcalCameraModel(path, original);
  mrcal_cameramodel_t* m = mrcal_read_cameramodel_file(path.c_str());
  ASSERT_NE(m, nullptr) << ReadTextFile(path);
  EXPECT_STREQ(mrcal_lensmodel_name_unconfigured(&m->lensmodel), original.camera.info().mrcal_name);
  ASSERT_EQ(mrcal_lensmodel_num_params(&m->lensmodel), original.camera.info().num_params);
  ExpectBitExact(
      original.camera.params(),
      std::vector<double>(m->intrinsics, m->intrinsics + original.camera.info().num_params));
  EXPECT_EQ(m->imagersize[0], 9216u);
  EXPECT_EQ(m->imagersize[1], 7000u);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(m->rt_cam_ref[i], 0.0);
  mrcal_free_cameramodel(&m);
}

INSTANTIATE_TEST_SUITE_P(CameraIo, EveryModel,
                         ::testing::Values(LensModelId::kPinhole, LensModelId::kOpenCV5,
                                           LensModelId::kOpenCV8),
                         [](const auto& info) {
                           return std::string(GetLensModelInfo(info.param).name);
                         });

TEST(CameraJson, MetadataUncertaintyViewsProvenanceAndExtraKeysRoundTrip) {
  CameraFile f = HardCamera(LensModelId::kOpenCV5);
  f.rms_px = 0.051234567890123456;
  f.method = "iterate";
  f.views_used = 2;
  f.views_rejected = {{"shots/v3.png", "only 5 circles detected"}};
  f.uncertainty.status = CalibrationUncertaintyStatus::kOk;
  f.uncertainty.sigma_px = 0.0123;
  f.uncertainty.num_residuals = 432;
  f.uncertainty.num_free_parameters = 21;
  const int n = 9;
  f.uncertainty.intrinsics_covariance = Eigen::MatrixXd::Identity(n, n) * (1.0 / 7.0);
  f.uncertainty.intrinsics_covariance(0, 2) = f.uncertainty.intrinsics_covariance(2, 0) = -1e-5;
  f.uncertainty.intrinsics_stddev.assign(n, std::sqrt(1.0 / 7.0));
  ProjectionUncertainty pu;
  pu.where = "center";
  pu.pixel = {4607.5, 3499.5};
  pu.depth_mm = 600.0;
  pu.covariance << 0.01, 0.002, 0.002, 0.03;
  pu.worst_direction_stddev_px = 0.17;
  pu.rms_stddev_px = 0.14142135623730951;
  f.uncertainty.projection = {pu};
  f.views = {{"shots/v1.png", true, "", 0.049, {0.1, -0.2, 0.3}, {1.5, -2.5, 600.25}},
             {"shots/v2.png", true, "", 0.053, {-0.1, 0.2, 0.0}, {-1.5, 2.5, 700.125}},
             {"shots/v3.png", false, "only 5 circles detected", 0.0, {0, 0, 0}, {0, 0, 0}}};
  f.provenance = MakeProvenance("calib_circles", "calib_circles --board b.yaml shots/");
  f.extra_json = R"({"board": {"rows": 9, "cols": 12}, "note": "hand-tuned \"k3\""})";

  const std::string dir = testing::ScratchDir("camera_io_metadata");
  const std::string path = dir + "/camera.json";
  WriteCameraJson(path, f);
  const CameraFile b = ReadCameraJson(path);
  ExpectSameCamera(f.camera, b.camera);
  ASSERT_TRUE(b.rms_px.has_value());
  EXPECT_TRUE(BitEqual(*f.rms_px, *b.rms_px));
  EXPECT_EQ(b.method, "iterate");
  EXPECT_EQ(b.views_used, 2);
  ASSERT_EQ(b.views_rejected.size(), 1u);
  EXPECT_EQ(b.views_rejected[0].source, "shots/v3.png");
  EXPECT_EQ(b.views_rejected[0].reason, "only 5 circles detected");
  ASSERT_TRUE(b.uncertainty.ok());
  EXPECT_EQ(b.uncertainty.num_residuals, 432);
  EXPECT_EQ(b.uncertainty.num_free_parameters, 21);
  EXPECT_EQ(b.uncertainty.intrinsics_covariance, f.uncertainty.intrinsics_covariance);
  ExpectBitExact(f.uncertainty.intrinsics_stddev, b.uncertainty.intrinsics_stddev);
  ASSERT_EQ(b.uncertainty.projection.size(), 1u);
  EXPECT_EQ(b.uncertainty.projection[0].where, "center");
  EXPECT_EQ(b.uncertainty.projection[0].covariance, pu.covariance);
  EXPECT_TRUE(BitEqual(b.uncertainty.projection[0].rms_stddev_px, pu.rms_stddev_px));
  ASSERT_EQ(b.views.size(), 3u);
  EXPECT_EQ(b.views[1].tvec, f.views[1].tvec);
  EXPECT_EQ(b.views[0].rvec, f.views[0].rvec);
  EXPECT_FALSE(b.views[2].used);
  EXPECT_EQ(b.views[2].rejection_reason, "only 5 circles detected");
  ASSERT_TRUE(b.provenance.has_value());
  EXPECT_EQ(b.provenance->tool, "calib_circles");
  EXPECT_EQ(b.provenance->version, CIRCLEMETRY_VERSION);
  EXPECT_EQ(b.provenance->date.size(), 20u);  // 2026-01-31T12:34:56Z
  EXPECT_EQ(b.provenance->command_line, "calib_circles --board b.yaml shots/");
  EXPECT_EQ(b.extra_json, R"({"board":{"cols":12,"rows":9},"note":"hand-tuned \"k3\""})");

  // The file reads like the example in docs/design.md#camera.
  const std::string text = ReadTextFile(path);
  EXPECT_EQ(
      text.rfind("{\n  \"format\": \"circlemetry.camera/1\",\n  \"image_size\": [9216, 7000],\n"
                 "  \"lens_model\": \"opencv5\",\n  \"K\": [[",
                 0),
      0u)
      << text;
}

TEST(CameraJson, MinimalHandWrittenFileIsEnough) {
  const CameraFile f = ParseCameraJson(
      R"({"format": "circlemetry.camera/1", "image_size": [2304, 1750], "lens_model": "pinhole",
          "K": [[6972.5, 0, 1151.5], [0, 6972.5, 874.5], [0, 0, 1]], "distortion": []})",
      "mini.json");
  EXPECT_EQ(f.camera.model(), LensModelId::kPinhole);
  EXPECT_EQ(f.camera.params(), (std::vector<double>{6972.5, 6972.5, 1151.5, 874.5}));
  EXPECT_FALSE(f.rms_px.has_value());
  EXPECT_FALSE(f.uncertainty.ok());
  EXPECT_EQ(f.extra_json, "");
  // Writing it back adds no calibration metadata that was not there.
  EXPECT_EQ(CameraJsonString(f).find("rms_px"), std::string::npos);
}

// A valid camera.json with one substitution applied; the error must name the file and the key.
struct BadJsonCase {
  std::string name;
  std::string from, to;  // textual substitution in the valid file ("" from: replace all)
  std::string expected;  // substring of the error message
};

const char* kValidJson =
    R"({"format": "circlemetry.camera/1", "image_size": [640, 480], "lens_model": "opencv5",
 "K": [[500.5, 0, 320.25], [0, 501.5, 240.75], [0, 0, 1]], "distortion": [-0.1, 0.01, 0.001, -0.002, 0.0003],
 "rms_px": 0.05, "method": "iterate", "views_used": 10, "views_rejected": []})";

void PrintTo(const BadJsonCase& c, std::ostream* os) { *os << c.name; }

class BadCameraJson : public ::testing::TestWithParam<BadJsonCase> {};

TEST_P(BadCameraJson, InputErrorNamesFileAndKey) {
  const BadJsonCase& c = GetParam();
  std::string text = kValidJson;
  if (c.from.empty()) {
    text = c.to;
  } else {
    const size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
  }
  const std::string dir = testing::ScratchDir("camera_io_bad_" + c.name);
  const std::string path = dir + "/cam.json";
  std::ofstream(path) << text;
  try {
    ReadCameraJson(path);
    FAIL() << "accepted:\n" << text;
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
    EXPECT_NE(msg.find(c.expected), std::string::npos) << msg;
  }
}

INSTANTIATE_TEST_SUITE_P(
    CameraIo, BadCameraJson,
    ::testing::Values(
        BadJsonCase{"truncated", "", R"({"format": "circlemetry.camera/1", "K": [[1, 0)",
                    "malformed JSON"},
        BadJsonCase{"not_object", "", "[1, 2, 3]", "expected a JSON object"},
        BadJsonCase{"nan_literal", "0.05", "NaN", "malformed JSON"},
        BadJsonCase{"null_number", "501.5", "null", "key 'K[1][1]': expected a number, got null"},
        BadJsonCase{"string_number", "320.25", "\"320.25\"", "key 'K[0][2]': expected a number"},
        BadJsonCase{"huge_number", "0.001,", "1e999,", "number overflow parsing '1e999'"},
        BadJsonCase{"missing_K", R"("K": [[500.5, 0, 320.25], [0, 501.5, 240.75], [0, 0, 1]],)", "",
                    "missing key 'K'"},
        BadJsonCase{"missing_format", R"("format": "circlemetry.camera/1",)", "",
                    "missing key 'format'"},
        BadJsonCase{"wrong_format", "circlemetry.camera/1", "circlemetry.camera/2",
                    "key 'format': expected \"circlemetry.camera/1\""},
        BadJsonCase{"K_two_rows", "[[500.5, 0, 320.25], [0, 501.5, 240.75], [0, 0, 1]]",
                    "[[500.5, 0, 320.25], [0, 501.5, 240.75]]", "key 'K': expected 3 rows"},
        BadJsonCase{"K_short_row", "[0, 501.5, 240.75]", "[0, 501.5]",
                    "key 'K[1]': expected a row of 3 numbers"},
        BadJsonCase{"K_skew", "[[500.5, 0, 320.25]", "[[500.5, 0.5, 320.25]", "no skew"},
        BadJsonCase{"K_last_row", "[0, 0, 1]]", "[0, 0, 2]]", "key 'K'"},
        BadJsonCase{"negative_focal", "[[500.5,", "[[-500.5,", "focal lengths"},
        BadJsonCase{"dist_too_short", "0.001, -0.002, 0.0003]", "0.001, -0.002]",
                    "key 'distortion': expected 5 numbers (lens model opencv5"},
        BadJsonCase{"dist_for_opencv8", "\"opencv5\"", "\"opencv8\"",
                    "key 'distortion': expected 8 numbers"},
        BadJsonCase{"unknown_model", "\"opencv5\"", "\"fisheye\"", "key 'lens_model'"},
        BadJsonCase{"size_float", "[640, 480]", "[640.5, 480]",
                    "key 'image_size[0]': expected an integer"},
        BadJsonCase{"size_zero", "[640, 480]", "[0, 480]", "key 'image_size'"},
        BadJsonCase{"size_three", "[640, 480]", "[640, 480, 3]", "key 'image_size'"},
        BadJsonCase{"negative_rms", "0.05", "-0.05", "key 'rms_px'"},
        BadJsonCase{"views_used_string", "10", "\"ten\"", "key 'views_used'"},
        BadJsonCase{"rejected_not_list", "\"views_rejected\": []", "\"views_rejected\": 3",
                    "key 'views_rejected'"},
        BadJsonCase{"bad_uncertainty", "\"views_rejected\": []",
                    "\"uncertainty\": {\"sigma_px\": 0.1, \"intrinsics_covariance\": [[1]], "
                    "\"intrinsics_stddev\": [1]}",
                    "key 'uncertainty.intrinsics_covariance': expected 9 rows"}),
    [](const auto& info) { return info.param.name; });

TEST(CameraJson, FailedWriteLeavesNoPartialFile) {
  const std::string dir = testing::ScratchDir("camera_io_failed_write");
  const std::string path = dir + "/camera.json";
  CameraFile good = HardCamera(LensModelId::kOpenCV5);
  WriteCameraJson(path, good);
  const std::string before = ReadTextFile(path);

  CameraFile bad = good;
  bad.rms_px = std::numeric_limits<double>::quiet_NaN();  // never written as a silent NaN
  EXPECT_THROW(WriteCameraJson(path, bad), std::invalid_argument);
  bad = good;
  bad.extra_json = R"({"K": 1})";  // would shadow a standard key
  EXPECT_THROW(WriteCameraJson(path, bad), std::invalid_argument);
  bad = good;
  bad.uncertainty.status = CalibrationUncertaintyStatus::kOk;  // covariance of the wrong size
  EXPECT_THROW(WriteCameraJson(path, bad), std::invalid_argument);
  EXPECT_THROW(WriteCameraAny(dir + "/missing_dir/camera.json", good), std::runtime_error);
  EXPECT_THROW(WriteCameraAny(dir + "/camera.txt", good), InputError);

  EXPECT_EQ(before, ReadTextFile(path));
  ExpectNoTempFiles(dir);
  EXPECT_FALSE(fs::exists(dir + "/missing_dir"));
  EXPECT_FALSE(fs::exists(dir + "/camera.txt"));
}

TEST(CameraAny, UnknownExtensionAndMissingFile) {
  try {
    ReadCameraAny("/nonexistent/cam.ini");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/cam.ini: unknown camera file type '.ini'"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ReadCameraAny("/nonexistent/cam.json"), InputError);
  EXPECT_THROW(ReadCameraAny("/nonexistent/cam.cameramodel"), InputError);
  EXPECT_THROW(ReadCameraAny("/nonexistent/cam.yml"), InputError);
}

TEST(OpenCVCamera, BadFilesNameFileAndKey) {
  const std::string dir = testing::ScratchDir("camera_io_bad_yaml");
  auto error_of = [&](const std::string& name, const std::string& text) -> std::string {
    const std::string path = dir + "/" + name;
    std::ofstream(path) << text;
    try {
      ReadOpenCVCamera(path);
    } catch (const InputError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(path + ": ", 0), 0u) << msg;
      return msg;
    }
    return "accepted";
  };
  const std::string head = "%YAML:1.0\nimage_width: 640\nimage_height: 480\n";
  const std::string K =
      "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
      "   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n";
  EXPECT_NE(error_of("nok.yml", head).find("missing key 'camera_matrix'"), std::string::npos);
  EXPECT_NE(error_of("nowidth.yml", "%YAML:1.0\n" + K).find("missing key 'image_width'"),
            std::string::npos);
  EXPECT_NE(error_of("d12.yml", head + K +
                                    "distortion_coefficients: !!opencv-matrix\n   rows: 1\n"
                                    "   cols: 12\n   dt: d\n   data: [ 0., 0., 0., 0., 0., 0., "
                                    "0., 0., 0., 0., 0., 0. ]\n")
                .find("key 'distortion_coefficients': 12 coefficients are not supported"),
            std::string::npos);
  EXPECT_NE(error_of("nan.yml", head + "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n"
                                       "   dt: d\n   data: [ .Nan, 0., 320., 0., 500., 240., 0., "
                                       "0., 1. ]\n")
                .find("key 'camera_matrix'"),
            std::string::npos);
  EXPECT_NE(error_of("k2x3.yml", head + "camera_matrix: !!opencv-matrix\n   rows: 2\n   cols: 3\n"
                                        "   dt: d\n   data: [ 500., 0., 320., 0., 500., 240. ]\n")
                .find("key 'camera_matrix': expected 3x3, got 2x3"),
            std::string::npos);
  EXPECT_NE(error_of("garbage.yml", "%YAML:1.0\n{[: nope").find("OpenCV"), std::string::npos);

  // Inputs on which OpenCV 4.6's own readers crash or never return: refused before they see them.
  EXPECT_NE(error_of("lone_cr.xml", "<?xml version=\r\"1.0\"?>\n").find("carriage return"),
            std::string::npos);
  const std::string spaces_header = "ICAgICAgICAgICAgICAgICAgICAgICAg";  // 24 spaces: no type
  for (const auto& [name, text] : std::vector<std::pair<std::string, std::string>>{
           {"b64.json", "{\"a\": \"$base64$" + spaces_header + "\"}"},
           {"b64.yml", "%YAML:1.0\n---\na: !!binary |\n   " + spaces_header + "\n"},
           {"b64.xml", "<?xml version=\"1.0\"?>\n<opencv_storage>\n<a type_id=\"binary\">" +
                           spaces_header + "</a>\n</opencv_storage>\n"}}) {
    EXPECT_NE(error_of(name, text).find("base64 data"), std::string::npos) << name;
  }
  // CRLF line ends stay readable.
  EXPECT_NE(error_of("crlf.xml",
                     "<?xml version=\"1.0\"?>\r\n<opencv_storage>\r\n"
                     "<image_width>640</image_width>\r\n</opencv_storage>\r\n")
                .find("missing key 'image_height'"),
            std::string::npos);
}

TEST(MrcalCameraModel, MalformedAndIncompleteFiles) {
  try {
    ParseMrcalCameraModel("{ 'lensmodel': 'LENSMODEL_PINHOLE', 'intrinsics': [1,1,0,0] }",
                          "incomplete.cameramodel");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("incomplete.cameramodel: libmrcal cannot parse"),
              std::string::npos);
  }
  EXPECT_THROW(ParseMrcalCameraModel("not a model at all", "junk.cameramodel"), InputError);
  // Parses, but the focal length is not usable.
  try {
    ParseMrcalCameraModel(
        "{ 'lensmodel': 'LENSMODEL_PINHOLE', 'intrinsics': [0, 1, 0, 0],"
        " 'extrinsics': [0,0,0,0,0,0], 'imagersize': [10, 10] }",
        "zero_f.cameramodel");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("zero_f.cameramodel: "), std::string::npos);
  }
  // LENSMODEL_OPENCV4 is read as opencv5 with k3 = 0.
  const CameraFile f = ParseMrcalCameraModel(
      "{ 'lensmodel': 'LENSMODEL_OPENCV4', 'intrinsics': [100, 101, 50, 40, -0.1, 0.01, 1e-3, "
      "2e-3],"
      " 'extrinsics': [0,0,0,0,0,0], 'imagersize': [100, 80] }",
      "cv4.cameramodel");
  EXPECT_EQ(f.camera.model(), LensModelId::kOpenCV5);
  EXPECT_EQ(f.camera.distortion(), (std::vector<double>{-0.1, 0.01, 1e-3, 2e-3, 0.0}));
}

// Real files -----------------------------------------------------------------------------------

TEST(RealFiles, OpenCVCalibrationSampleYaml) {
  CIRCLEMETRY_REQUIRE_DATASETS(data);
  const std::string path = data + "/opencv_samples_stereo_chessboard/left_intrinsics.yml";
  if (!fs::exists(path)) GTEST_SKIP() << path << " absent";
  const CameraFile f = ReadCameraAny(path);
  EXPECT_EQ(f.camera.model(), LensModelId::kOpenCV5);
  EXPECT_EQ(f.camera.width(), 640);
  EXPECT_EQ(f.camera.height(), 480);
  // The file's "%.16e" values, exactly.
  EXPECT_EQ(f.camera.params(),
            (std::vector<double>{
                5.3591573396163199e+02, 5.3591573396163199e+02, 3.4228315473308373e+02,
                2.3557082909788173e+02, -2.6637260909660682e-01, -3.8588898922304653e-02,
                1.7831947042852964e-03, -2.8122100441115472e-04, 2.3839153080878486e-01}));
  ASSERT_TRUE(f.rms_px.has_value());
  EXPECT_EQ(*f.rms_px, 3.9259098975581364e-01);

  // Exported as camera.json and mrcal, and back: identical.
  const std::string dir = testing::ScratchDir("camera_io_real_opencv");
  for (const char* name : {"c.json", "c.cameramodel", "c.xml"}) {
    WriteCameraAny(dir + "/" + name, f);
    ExpectSameCamera(f.camera, ReadCameraAny(dir + "/" + name).camera);
  }
}

TEST(RealFiles, OpenCVStereoIntrinsicsLackTheSampleKeys) {
  CIRCLEMETRY_REQUIRE_DATASETS(data);
  const std::string path = data + "/opencv_samples_stereo_chessboard/intrinsics.yml";
  if (!fs::exists(path)) GTEST_SKIP() << path << " absent";
  try {
    ReadCameraAny(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": missing key 'image_width'");
  }
}

TEST(RealFiles, MrcalOpencv8AndPinholeModels) {
  CIRCLEMETRY_REQUIRE_DATASETS(data);
  const std::string dir = data + "/mrcal_doc_figueroa_overpass_board_observations/cameramodels";
  if (!fs::exists(dir)) GTEST_SKIP() << dir << " absent";
  const CameraFile cv8 = ReadCameraAny(dir + "/opencv8-0.cameramodel");
  EXPECT_EQ(cv8.camera.model(), LensModelId::kOpenCV8);
  EXPECT_EQ(cv8.camera.width(), 6016);
  EXPECT_EQ(cv8.camera.height(), 4016);
  EXPECT_EQ(cv8.camera.fx(), 2073.872915);
  EXPECT_EQ(cv8.camera.cy(), 1997.377253);
  EXPECT_EQ(cv8.camera.params()[6], 4.398264387e-05);  // p1
  EXPECT_EQ(cv8.extra_json, "");                       // extrinsics are zero

  const CameraFile pin = ReadCameraAny(dir + "/pinhole-narrow-yawed-left.cameramodel");
  EXPECT_EQ(pin.camera.model(), LensModelId::kPinhole);
  EXPECT_EQ(pin.camera.params(),
            (std::vector<double>{2405.678127, 2453.362582, 1508.569804, 978.395964}));
  // Its yaw (rt_cam_ref = [-0, 0.785..., ...]) is kept and written back to mrcal format.
  EXPECT_NE(pin.extra_json.find("mrcal_rt_cam_ref"), std::string::npos);
  const std::string out = testing::ScratchDir("camera_io_real_mrcal") + "/pin.cameramodel";
  WriteCameraAny(out, pin);
  mrcal_cameramodel_t* m = mrcal_read_cameramodel_file(out.c_str());
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->rt_cam_ref[1], 0.7853981634);
  EXPECT_TRUE(std::signbit(m->rt_cam_ref[0]));
  mrcal_free_cameramodel(&m);
}

TEST(RealFiles, MrcalSplinedModelIsAClearError) {
  CIRCLEMETRY_REQUIRE_DATASETS(data);
  const std::string path =
      data + "/mrcal_doc_figueroa_overpass_board_observations/cameramodels/splined-0.cameramodel";
  if (!fs::exists(path)) GTEST_SKIP() << path << " absent";
  try {
    ReadCameraAny(path);
    FAIL();
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(
        msg.rfind(path + ": lens model LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=30_Ny=20", 0), 0u)
        << msg;
    EXPECT_NE(msg.find("not supported"), std::string::npos);
  }
}

TEST(RealFiles, MrcalCalibrateCamerasOutput) {
  CIRCLEMETRY_REQUIRE_DATASETS(data);
  const std::string path = data + "/../reference/mrcal-examples/example-output.cameramodel";
  if (!fs::exists(path)) GTEST_SKIP() << path << " absent";
  const CameraFile f = ReadCameraAny(path);
  EXPECT_EQ(f.camera.model(), LensModelId::kOpenCV8);
  EXPECT_EQ(f.camera.width(), 1280);
  EXPECT_EQ(f.camera.height(), 1024);
  EXPECT_EQ(f.camera.fx(), 1200.216433);
  EXPECT_EQ(f.camera.params()[11], -0.003988958236);  // k6
}

}  // namespace
}  // namespace circlemetry
