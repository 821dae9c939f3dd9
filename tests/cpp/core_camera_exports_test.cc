// Camera exports (camera_exports.h): ROS camera_info, COLMAP cameras.txt and Kalibr camchain,
// written and read back, the pixel-convention shift of COLMAP, the refusals and the messages for
// malformed files. Third-party readers (pycolmap, PyYAML) check the same files in
// tests/python/test_camera_exports.py.
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <functional>

#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

// 17 significant digits, a value of 1/3, a tiny one and a negative zero: any rounding shows.
CameraFile HardCamera(LensModelId id, bool zero_k3_and_up = false) {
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
  const int n = GetLensModelInfo(id).num_distortion;
  for (int i = 0; i < n; ++i) p.push_back(zero_k3_and_up && i >= 4 ? 0.0 : d[i]);
  CameraFile f;
  f.camera = Camera(id, 9216, 7000, p);
  return f;
}

CameraFile DefaultJobCamera() {
  return ReadCameraJson(std::string(CIRCLEMETRY_SOURCE_DIR) + "/datasets/default/camera.json");
}

bool BitEqual(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

void ExpectSameCamera(const Camera& expected, const Camera& actual) {
  EXPECT_EQ(expected.model(), actual.model());
  EXPECT_EQ(expected.width(), actual.width());
  EXPECT_EQ(expected.height(), actual.height());
  ASSERT_EQ(expected.params().size(), actual.params().size());
  for (size_t i = 0; i < expected.params().size(); ++i) {
    EXPECT_TRUE(BitEqual(expected.params()[i], actual.params()[i]))
        << "param " << i << ": " << std::hexfloat << expected.params()[i] << " vs "
        << actual.params()[i];
  }
}

// The InputError message of `f`, or a test failure.
std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError";
  return "";
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

#define EXPECT_CONTAINS(text, part) EXPECT_TRUE(Contains(text, part)) << (text)

// ROS camera_info ------------------------------------------------------------------------------

class RosExportEveryModel : public ::testing::TestWithParam<LensModelId> {};

TEST_P(RosExportEveryModel, RoundTripIsBitExact) {
  const CameraFile original = HardCamera(GetParam());
  const std::string text = RosCameraInfoString(original, "left");
  const CameraFile back = ParseRosCameraInfo(text, "camera_info.yaml");
  ExpectSameCamera(original.camera, back.camera);
  EXPECT_EQ(back.extra_json, R"({"camera_name":"left"})");
  // Written again from what was read: the same text, name and all.
  EXPECT_EQ(text, RosCameraInfoString(back));
}

INSTANTIATE_TEST_SUITE_P(Exports, RosExportEveryModel,
                         ::testing::Values(LensModelId::kPinhole, LensModelId::kOpenCV5,
                                           LensModelId::kOpenCV8),
                         [](const auto& info) {
                           return std::string(GetLensModelInfo(info.param).name);
                         });

TEST(RosExport, DefaultJobCameraIsPlumbBobWithKAndP) {
  const std::string text = RosCameraInfoString(DefaultJobCamera());
  // The layout camera_calibration_parsers writes, with PyYAML-safe floats.
  EXPECT_CONTAINS(text, "image_width: 2304\nimage_height: 1750\ncamera_name: \"camera\"\n");
  EXPECT_CONTAINS(text,
                  "camera_matrix:\n  rows: 3\n  cols: 3\n  data: [6972.5, 0.0, 1167.125, "
                  "0.0, 6972.5, 880.125, 0.0, 0.0, 1.0]\n");
  EXPECT_CONTAINS(text, "distortion_model: plumb_bob\n");
  EXPECT_CONTAINS(text,
                  "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.09, 0.07, "
                  "-5.0e-04, -5.0e-04, 0.045]\n");
  EXPECT_CONTAINS(text,
                  "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1.0, 0.0, 0.0, "
                  "0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\n");
  EXPECT_CONTAINS(text,
                  "projection_matrix:\n  rows: 3\n  cols: 4\n  data: [6972.5, 0.0, "
                  "1167.125, 0.0, 0.0, 6972.5, 880.125, 0.0, 0.0, 0.0, 1.0, 0.0]\n");
}

TEST(RosExport, Opencv8IsRationalPolynomialAndPinholeFiveZeros) {
  const std::string cv8 = RosCameraInfoString(HardCamera(LensModelId::kOpenCV8));
  EXPECT_CONTAINS(cv8, "distortion_model: rational_polynomial\n");
  EXPECT_CONTAINS(cv8, "  cols: 8\n");
  const std::string pin = RosCameraInfoString(HardCamera(LensModelId::kPinhole));
  EXPECT_CONTAINS(pin,
                  "distortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n"
                  "  cols: 5\n  data: [0.0, 0.0, 0.0, 0.0, 0.0]\n");
}

// A stereo camera's left eye in the layout camera_calibration_parsers writes: integers without a
// '.', binning and a whole-image ROI, R and P of the rectified pair (one list wrapped, as YAML
// allows).
constexpr const char* kRosStereoLeft = R"(image_width: 640
image_height: 480
camera_name: narrow_stereo/left
camera_matrix:
  rows: 3
  cols: 3
  data: [430.154330201055, 0, 311.713398305497, 0, 430.609204154737, 221.068249426985, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.363528858080088, 0.161170377339869, -8.11095850075e-05, -0.000447767122984, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.9997081, 0.0119813, 0.0206761, -0.0119155, 0.999924, -0.0032796, -0.0207141, 0.0030324,
    0.9997808]
projection_matrix:
  rows: 3
  cols: 4
  data: [295.534020597, 0, 285.557607651, 0, 0, 295.534020597, 223.296178818, 0, 0, 0, 1, 0]
binning_x: 0
binning_y: 0
roi:
  x_offset: 0
  y_offset: 0
  height: 0
  width: 0
  do_rectify: false
)";

TEST(RosExport, ReadsTheParsersLayoutOfAStereoCamera) {
  const CameraFile f = ParseRosCameraInfo(kRosStereoLeft, "left.yaml");
  // k3 = 0: the smallest model that reproduces it is still opencv5 (p1, p2 are not zero).
  EXPECT_EQ(f.camera.model(), LensModelId::kOpenCV5);
  EXPECT_EQ(f.camera.params(),
            (std::vector<double>{430.154330201055, 430.609204154737, 311.713398305497,
                                 221.068249426985, -0.363528858080088, 0.161170377339869,
                                 -8.11095850075e-05, -0.000447767122984, 0.0}));
  EXPECT_EQ(f.extra_json, R"({"camera_name":"narrow_stereo/left"})");
}

TEST(RosExport, RationalPolynomialWithZeroK4ToK6ReadsAsOpencv5) {
  std::string text = kRosStereoLeft;
  text.replace(text.find("plumb_bob"), 9, "rational_polynomial");
  text.replace(text.find("cols: 5"), 7, "cols: 8");
  text.replace(text.find(", 0]\nrect"), 4, ", 0.01, 0, 0, 0]");
  const CameraFile f = ParseRosCameraInfo(text, "left.yaml");
  EXPECT_EQ(f.camera.model(), LensModelId::kOpenCV5);
  EXPECT_EQ(f.camera.params()[8], 0.01);
}

TEST(RosExport, MalformedFilesNameTheFileAndTheKey) {
  struct Case {
    std::string from, to, expected;
  };
  const std::vector<Case> cases = {
      {"image_width: 640\n", "", "left.yaml: missing key 'image_width'"},
      {"image_height: 480", "image_height: 480.5",
       "left.yaml: key 'image_height': expected an "
       "integer, got '480.5' (line 2)"},
      {"image_width: 640", "image_width: -640", "key 'image_width': must be a positive image size"},
      {"camera_matrix:\n  rows: 3", "camera_matrix:\n  rows: 2",
       "key 'camera_matrix': expected 3x3, got 2x3"},
      {"data: [430.154330201055, 0,", "data: [430.154330201055, 0.5,",
       "key 'camera_matrix': must be [fx, 0, cx, 0, fy, cy, 0, 0, 1] (no skew)"},
      {"311.713398305497, 0,", "'311.7', 0,",
       "key 'camera_matrix.data[2]': expected a number (line 7)"},
      {"311.713398305497, 0,", "abc, 0,",
       "key 'camera_matrix.data[2]': expected a number, got 'abc'"},
      {"311.713398305497, 0,", ".nan, 0,", "key 'camera_matrix.data[2]'"},
      {"311.713398305497, 0,", "1e999, 0,", "key 'camera_matrix.data[2]': number out of range"},
      {"distortion_model: plumb_bob", "distortion_model: equidistant",
       "key 'distortion_model': 'equidistant' is not supported (plumb_bob and rational_polynomial "
       "are; equidistant is a fisheye model"},
      {"  cols: 5\n  data: [-0.363528858080088, 0.161170377339869, -8.11095850075e-05, "
       "-0.000447767122984, 0]",
       "  cols: 4\n  data: [-0.363528858080088, 0.161170377339869, -8.11095850075e-05, "
       "-0.000447767122984]",
       "key 'distortion_coefficients': plumb_bob needs 1x5 coefficients, got 1x4"},
      {"-0.000447767122984, 0]", "-0.000447767122984]",
       "key 'distortion_coefficients.data': expected 5 numbers (plumb_bob: k1, k2, p1, p2, k3), "
       "got 4"},
      {"rectification_matrix:\n  rows: 3\n  cols: 3\n",
       "rectification_matrix:\n  rows: 3\n"
       "  cols: 4\n",
       "key 'rectification_matrix': expected 3x3, got 3x4"},
      {"projection_matrix:", "projection:", "left.yaml: missing key 'projection_matrix'"},
      {"binning_x: 0", "binning_x: 2", "key 'binning_x': binning 2 is not supported"},
      {"  x_offset: 0", "  x_offset: 8", "key 'roi': a region of interest smaller than the image"},
      {"430.154330201055, 0, 311", "4.3e9, 0, 311",
       "left.yaml: key 'camera_matrix': fx 4.3e+09 px is not a focal length"},
      {"image_width: 640\n", "image_width: [640\n", "left.yaml: malformed YAML"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.to);
    std::string text = kRosStereoLeft;
    const size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    EXPECT_CONTAINS(ErrorOf([&] { ParseRosCameraInfo(text, "left.yaml"); }), c.expected);
  }
  // yaml-cpp passes any bytes through; a name that is not UTF-8 is refused, not dropped.
  std::string latin1 = kRosStereoLeft;
  latin1.replace(latin1.find("narrow_stereo/left"), 18, "links-\xE4ugig");
  EXPECT_CONTAINS(ErrorOf([&] { ParseRosCameraInfo(latin1, "left.yaml"); }),
                  "left.yaml: key 'camera_name': is not valid UTF-8 (line 3)");
  EXPECT_CONTAINS(ErrorOf([] { RosCameraInfoString(DefaultJobCamera(), "\xE4"); }),
                  "is not valid UTF-8, so no YAML file can hold it");
  EXPECT_CONTAINS(ErrorOf([] { ParseRosCameraInfo("- 1\n- 2\n", "list.yaml"); }),
                  "list.yaml: expected a YAML mapping of camera_info keys");
}

// COLMAP cameras.txt ---------------------------------------------------------------------------

class ColmapExportEveryModel : public ::testing::TestWithParam<LensModelId> {};

TEST_P(ColmapExportEveryModel, RoundTripIsBitExact) {
  const CameraFile original = HardCamera(GetParam());
  const std::string text = ColmapCamerasString(original, 7);
  ExpectSameCamera(original.camera, ParseColmapCameras(text, "cameras.txt").camera);
  ExpectSameCamera(original.camera, ParseColmapCameras(text, "cameras.txt", "7").camera);
}

INSTANTIATE_TEST_SUITE_P(Exports, ColmapExportEveryModel,
                         ::testing::Values(LensModelId::kPinhole, LensModelId::kOpenCV5,
                                           LensModelId::kOpenCV8),
                         [](const auto& info) {
                           return std::string(GetLensModelInfo(info.param).name);
                         });

std::string LastLine(std::string text) {
  while (!text.empty() && text.back() == '\n') text.pop_back();
  return text.substr(text.rfind('\n') + 1);
}

TEST(ColmapExport, PrincipalPointMovesHalfAPixelAndModelsFollowK3) {
  // COLMAP's FAQ example: a centred principal point of an 800 x 600 image is (399.5, 299.5) for
  // OpenCV and (400, 300) for COLMAP.
  CameraFile centred;
  centred.camera = Camera(LensModelId::kOpenCV5, 800, 600,
                          {700.0, 700.0, 399.5, 299.5, -0.1, 0.02, 0.001, -0.002, 0.0});
  EXPECT_EQ(LastLine(ColmapCamerasString(centred)),
            "1 OPENCV 800 600 700 700 400 300 -0.1 0.02 0.001 -0.002");
  // k3 != 0 needs FULL_OPENCV; its k4 = k5 = k6 = 0 keep the model opencv5 exactly.
  EXPECT_EQ(LastLine(ColmapCamerasString(DefaultJobCamera(), 3)),
            "3 FULL_OPENCV 2304 1750 6972.5 6972.5 1167.625 880.625 -0.09 0.07 -5e-04 -5e-04 "
            "0.045 0 0 0");
  CameraFile pin;
  pin.camera = Camera(LensModelId::kPinhole, 640, 480, {500.0, 501.0, 319.5, 239.25});
  EXPECT_EQ(LastLine(ColmapCamerasString(pin)), "1 PINHOLE 640 480 500 501 320 239.75");
  EXPECT_EQ(LastLine(ColmapCamerasString(HardCamera(LensModelId::kOpenCV8))).substr(0, 26),
            "1 FULL_OPENCV 9216 7000 27");
  // And back: COLMAP's 400 is our 399.5.
  const Camera back = ParseColmapCameras(ColmapCamerasString(centred), "c.txt").camera;
  EXPECT_EQ(back.cx(), 399.5);
  EXPECT_EQ(back.cy(), 299.5);
}

TEST(ColmapExport, ReadsCommentsSimpleModelsAndSelectsById) {
  const std::string text =
      "# Camera list with one line of data per camera:\n"
      "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
      "# Number of cameras: 4\n"
      "\n"
      "1 SIMPLE_PINHOLE 3072 2304 2559.81 1536 1152\r\n"
      "2 SIMPLE_RADIAL 3072 2304 2559.69 1536 1152 -0.0218531\n"
      "  17   RADIAL 640 480 500.5 320.5 240.5 -0.1 0.01\n"
      "4 PINHOLE 640 480 500 500 320 240\n";
  EXPECT_CONTAINS(ErrorOf([&] { ParseColmapCameras(text, "cams.txt"); }),
                  "cams.txt: holds 4 cameras (CAMERA_ID 1, 2, 17, 4); select one by its CAMERA_ID");
  const Camera simple = ParseColmapCameras(text, "cams.txt", "1").camera;
  EXPECT_EQ(simple.model(), LensModelId::kPinhole);
  EXPECT_EQ(simple.params(), (std::vector<double>{2559.81, 2559.81, 1535.5, 1151.5}));
  const Camera radial1 = ParseColmapCameras(text, "cams.txt", "2").camera;
  EXPECT_EQ(radial1.model(), LensModelId::kOpenCV5);
  EXPECT_EQ(radial1.params(),
            (std::vector<double>{2559.69, 2559.69, 1535.5, 1151.5, -0.0218531, 0, 0, 0, 0}));
  const Camera radial2 = ParseColmapCameras(text, "cams.txt", "17").camera;
  EXPECT_EQ(radial2.params(),
            (std::vector<double>{500.5, 500.5, 320.0, 240.0, -0.1, 0.01, 0, 0, 0}));
  EXPECT_CONTAINS(ErrorOf([&] { ParseColmapCameras(text, "cams.txt", "5"); }),
                  "cams.txt: no camera with CAMERA_ID 5 (the file has 1, 2, 17, 4)");
  EXPECT_CONTAINS(ErrorOf([&] { ParseColmapCameras(text, "cams.txt", "cam0"); }),
                  "cams.txt: 'cam0' is not a COLMAP CAMERA_ID");
}

TEST(ColmapExport, UnsupportedModelsAndMalformedLinesNameTheLine) {
  struct Case {
    std::string text, expected;
  };
  const std::vector<Case> cases = {
      {"1 OPENCV_FISHEYE 640 480 500 500 320 240 0.1 0 0 0\n",
       "c.txt: line 1: COLMAP camera model OPENCV_FISHEYE is not supported: it has no exact "
       "equivalent among circlemetry's lens models (readable: SIMPLE_PINHOLE, PINHOLE, "
       "SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV)"},
      {"# c\n1 FULL_OPENCV 640 480 500 500 320 240 0.1 0 0 0 0 0 0\n",
       "c.txt: line 2: FULL_OPENCV needs 12 parameters (fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, "
       "k5, k6), got 11"},
      {"1 PINHOLE 640 480 500 five 320 240\n",
       "c.txt: line 1: parameter 2 'five' is not a finite "
       "number"},
      {"1 PINHOLE 640 480 500 500 320 nan\n", "c.txt: line 1: parameter 4 'nan' is not a finite"},
      {"1 PINHOLE 640 -480 500 500 320 240\n",
       "c.txt: line 1: WIDTH HEIGHT '640 -480' must be "
       "positive integers"},
      {"x PINHOLE 640 480 500 500 320 240\n", "c.txt: line 1: CAMERA_ID 'x' is not an integer"},
      {"1 PINHOLE 640 480 500 500 320 240\n1 PINHOLE 640 480 500 500 320 240\n",
       "c.txt: line 2: CAMERA_ID 1 repeats line 1"},
      {"1 PINHOLE 640\n", "c.txt: line 1: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS..., got 3"},
      {"# only comments\n\n", "c.txt: no camera line"},
      {"1 PINHOLE 640 480 5000000 500 320 240\n",
       "c.txt: line 1 (PINHOLE): focal length: fx 5e+06 px is not a focal length"},
      {std::string("1 PINHOLE 640 480 500 500 320 240\0", 34), "c.txt: not a text file"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    EXPECT_CONTAINS(ErrorOf([&] { ParseColmapCameras(c.text, "c.txt"); }), c.expected);
  }
  EXPECT_CONTAINS(ErrorOf([] { ColmapCamerasString(DefaultJobCamera(), -1); }),
                  "COLMAP camera id -1 is outside 0..4294967294");
}

// Kalibr camchain ------------------------------------------------------------------------------

TEST(KalibrExport, RadtanAndNoneRoundTripBitExactly) {
  for (LensModelId id : {LensModelId::kPinhole, LensModelId::kOpenCV5}) {
    const CameraFile original = HardCamera(id, /*zero_k3_and_up=*/true);
    const std::string text = KalibrCamchainString(original);
    ExpectSameCamera(original.camera, ParseKalibrCamchain(text, "camchain.yaml").camera);
  }
  // opencv8 with k3..k6 = 0 is radtan exactly, and reads back as the smallest model: opencv5.
  const CameraFile cv8 = HardCamera(LensModelId::kOpenCV8, /*zero_k3_and_up=*/true);
  const Camera back = ParseKalibrCamchain(KalibrCamchainString(cv8), "camchain.yaml").camera;
  EXPECT_EQ(back.model(), LensModelId::kOpenCV5);
  std::vector<double> expected(cv8.camera.params().begin(), cv8.camera.params().begin() + 9);
  EXPECT_EQ(back.params(), expected);
}

TEST(KalibrExport, WritesKalibrsLayoutWithFloatsKalibrAccepts) {
  CameraFile f;
  f.camera = Camera(LensModelId::kOpenCV5, 752, 480,
                    {458.654, 457.296, 367.215, 248.375, -0.28340811, 0.07395907, 0.00019359,
                     1.76187114e-05, 0.0});
  EXPECT_EQ(KalibrCamchainString(f, "/cam0/image_raw")
                .substr(KalibrCamchainString(f, "/cam0/image_raw").find("cam0:")),
            "cam0:\n"
            "  camera_model: pinhole\n"
            "  intrinsics: [458.654, 457.296, 367.215, 248.375]\n"
            "  distortion_model: radtan\n"
            "  distortion_coeffs: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]\n"
            "  resolution: [752, 480]\n"
            "  rostopic: \"/cam0/image_raw\"\n"
            "  cam_overlaps: []\n");
  CameraFile pin;
  pin.camera = Camera(LensModelId::kPinhole, 640, 480, {500.0, 500.0, 320.0, 240.0});
  EXPECT_CONTAINS(KalibrCamchainString(pin),
                  "  intrinsics: [500.0, 500.0, 320.0, 240.0]\n"
                  "  distortion_model: none\n"
                  "  distortion_coeffs: []\n");
  EXPECT_CONTAINS(KalibrCamchainString(pin), "  rostopic: \"/camera/image_raw\"\n");
}

TEST(KalibrExport, K3IsRefusedByNameAndNothingIsWritten) {
  const std::string msg = ErrorOf([] { KalibrCamchainString(DefaultJobCamera()); });
  EXPECT_CONTAINS(msg,
                  "lens model opencv5 cannot be written exactly as a Kalibr camchain: its "
                  "radtan distortion holds k1, k2, p1, p2 only, and k3 = 0.045 is not 0; ");
  bool has_opencv4 = false;
  for (const auto& m : AllLensModels())
    has_opencv4 |= std::string(m.mrcal_name) == "LENSMODEL_OPENCV4";
  if (has_opencv4) {
    EXPECT_CONTAINS(msg, "calibrate with --lens ");
  } else {
    EXPECT_CONTAINS(msg,
                    "the lens-model registry has no 4-coefficient (k1, k2, p1, p2) model to "
                    "calibrate with (--lens takes pinhole, opencv5, opencv8)");
  }
  // An opencv8 camera whose only extra coefficient is k5 names k5.
  CameraFile cv8 = HardCamera(LensModelId::kOpenCV8, true);
  cv8.camera.mutable_params()[10] = 1e-3;
  EXPECT_CONTAINS(ErrorOf([&] { KalibrCamchainString(cv8); }),
                  "lens model opencv8 cannot be written exactly as a Kalibr camchain: its radtan "
                  "distortion holds k1, k2, p1, p2 only, and k5 = 0.001 is not 0");
  CameraFile negative;
  negative.camera = Camera(LensModelId::kPinhole, 640, 480, {500.0, 500.0, -3.25, 240.0});
  EXPECT_CONTAINS(ErrorOf([&] { KalibrCamchainString(negative); }),
                  "a Kalibr camchain cannot hold principal point (-3.25, 240): Kalibr refuses "
                  "negative pu, pv");

  const std::string dir = testing::ScratchDir("exports_kalibr_refusal");
  EXPECT_THROW(WriteKalibrCamchain(dir + "/camchain.yaml", DefaultJobCamera()), InputError);
  EXPECT_TRUE(fs::is_empty(dir));
}

// As kalibr_calibrate_cameras writes a stereo pair.
constexpr const char* kKalibrStereo = R"(cam0:
  cam_overlaps: [1]
  camera_model: pinhole
  distortion_coeffs: [-0.2847798, 0.08245052, 0.00057507, -0.00018232]
  distortion_model: radtan
  intrinsics: [461.629, 460.152, 362.680, 246.049]
  resolution: [752, 480]
  rostopic: /cam0/image_raw
cam1:
  T_cn_cnm1:
  - [0.9999, 0.0023, -0.0003, -0.1101]
  - [-0.0023, 0.9999, -0.0141, 0.0003]
  - [0.0003, 0.0141, 0.9999, -0.0009]
  - [0.0, 0.0, 0.0, 1.0]
  cam_overlaps: [0]
  camera_model: pinhole
  distortion_coeffs: [-0.2834, 0.0739, -0.0001, 1.76e-05]
  distortion_model: radtan
  intrinsics: [460.0, 459.5, 379.5, 255.25]
  resolution: [752, 480]
  rostopic: /cam1/image_raw
)";

TEST(KalibrExport, ReadsAStereoCamchainBySelection) {
  EXPECT_CONTAINS(ErrorOf([] { ParseKalibrCamchain(kKalibrStereo, "stereo.yaml"); }),
                  "stereo.yaml: holds 2 cameras (cam0, cam1); select one by its key");
  const Camera cam1 = ParseKalibrCamchain(kKalibrStereo, "stereo.yaml", "cam1").camera;
  EXPECT_EQ(cam1.model(), LensModelId::kOpenCV5);
  EXPECT_EQ(cam1.params(), (std::vector<double>{460.0, 459.5, 379.5, 255.25, -0.2834, 0.0739,
                                                -0.0001, 1.76e-05, 0.0}));
  EXPECT_EQ(ParseKalibrCamchain(kKalibrStereo, "stereo.yaml", "cam0").camera.fx(), 461.629);
  EXPECT_CONTAINS(ErrorOf([] { ParseKalibrCamchain(kKalibrStereo, "stereo.yaml", "cam2"); }),
                  "stereo.yaml: no camera 'cam2' (the file has cam0, cam1)");
}

TEST(KalibrExport, UnsupportedModelsAndMalformedFilesNameTheKey) {
  struct Case {
    std::string from, to, expected;
  };
  const std::vector<Case> cases = {
      {"camera_model: pinhole", "camera_model: omni",
       "k.yaml: key 'cam0.camera_model': 'omni' is not supported: only pinhole"},
      {"distortion_model: radtan", "distortion_model: equidistant",
       "k.yaml: key 'cam0.distortion_model': 'equidistant' is not supported (radtan and none are"},
      {"distortion_model: radtan", "distortion_model: none",
       "k.yaml: key 'cam0.distortion_coeffs': expected 0 numbers (none: no coefficients), got 4"},
      {", -0.00018232]", "]",
       "k.yaml: key 'cam0.distortion_coeffs': expected 4 numbers (radtan: k1, k2, r1, r2), got 3 "
       "(line 4)"},
      {"intrinsics: [461.629, ", "intrinsics: [",
       "k.yaml: key 'cam0.intrinsics': expected 4 "
       "numbers (pinhole: fu, fv, pu, pv), got 3"},
      {"resolution: [752, 480]", "resolution: [752.5, 480]",
       "k.yaml: key 'cam0.resolution[0]': expected an integer, got '752.5'"},
      {"resolution: [752, 480]", "resolution: [752]",
       "k.yaml: key 'cam0.resolution': expected [width, height]"},
      {"  rostopic: /cam0/image_raw\n", "", ""},  // optional: reads fine (checked below)
      {"  intrinsics: [461.629, 460.152, 362.680, 246.049]\n", "",
       "k.yaml: missing key 'cam0.intrinsics'"},
  };
  const std::string mono =
      std::string(kKalibrStereo).substr(0, std::string(kKalibrStereo).find("cam1:"));
  for (const Case& c : cases) {
    SCOPED_TRACE(c.to);
    std::string text = mono;
    const size_t at = text.find(c.from);
    ASSERT_NE(at, std::string::npos) << c.from;
    text.replace(at, c.from.size(), c.to);
    if (c.expected.empty()) {
      EXPECT_EQ(ParseKalibrCamchain(text, "k.yaml").camera.fx(), 461.629);
    } else {
      EXPECT_CONTAINS(ErrorOf([&] { ParseKalibrCamchain(text, "k.yaml"); }), c.expected);
    }
  }
  EXPECT_CONTAINS(ErrorOf([] { ParseKalibrCamchain("cam0: 5\n", "k.yaml"); }),
                  "k.yaml: key 'cam0': expected a mapping (line 1)");
  EXPECT_CONTAINS(ErrorOf([] { ParseKalibrCamchain("imu0: {}\n", "k.yaml"); }),
                  "k.yaml: no camera (keys cam0, cam1, ...)");
}

// Every format through the files ----------------------------------------------------------------

TEST(CameraExports, ReadCameraAnyTellsEveryFormatApartAndReadsItBack) {
  const std::string dir = testing::ScratchDir("exports_any");
  const CameraFile radtan = HardCamera(LensModelId::kOpenCV5, true);
  struct Out {
    const char* name;
    CameraFileFormat format;
  };
  for (const Out& o :
       {Out{"camera.json", CameraFileFormat::kJson}, Out{"camera.yml", CameraFileFormat::kOpenCV},
        Out{"camera.xml", CameraFileFormat::kOpenCV},
        Out{"camera.cameramodel", CameraFileFormat::kMrcal},
        Out{"camera_info.yaml", CameraFileFormat::kRosCameraInfo},
        Out{"cameras.txt", CameraFileFormat::kColmap},
        Out{"camchain.yaml", CameraFileFormat::kKalibr}}) {
    SCOPED_TRACE(o.name);
    const std::string path = dir + "/" + o.name;
    CameraExportOptions options;
    options.opencv_xml = std::string(o.name) == "camera.xml";
    WriteFileAtomic(path, CameraFileString(radtan, o.format, options));
    EXPECT_EQ(DetectCameraFileFormat(path, ReadTextFile(path)), o.format);
    ExpectSameCamera(radtan.camera, ReadCameraAny(path).camera);
  }
  // A hand-written OpenCV YAML without the %YAML header still goes to the OpenCV reader.
  EXPECT_EQ(DetectCameraFileFormat("c.yaml", "image_width: 640\ncamera_matrix: {}\n"),
            CameraFileFormat::kOpenCV);
  EXPECT_EQ(DetectCameraFileFormat("c.YAML", "cam3: {camera_model: pinhole}\n"),
            CameraFileFormat::kKalibr);
  EXPECT_CONTAINS(ErrorOf([] { ReadCameraAny("/nonexistent/cam.ini"); }),
                  "/nonexistent/cam.ini: unknown camera file type '.ini' (expected .json, .yml, "
                  ".yaml, .xml, .cameramodel or COLMAP's .txt)");
  EXPECT_CONTAINS(ErrorOf([&] { ReadCameraFile(dir + "/camera.json", "cam1"); }),
                  "camera.json: a json camera file holds one camera; selecting 'cam1' applies to "
                  "COLMAP and Kalibr files only");
  EXPECT_CONTAINS(ErrorOf([] { ReadCameraAny("/nonexistent/cameras.txt"); }),
                  "/nonexistent/cameras.txt");
}

TEST(CameraExports, FormatNamesRoundTrip) {
  for (auto f :
       {CameraFileFormat::kJson, CameraFileFormat::kOpenCV, CameraFileFormat::kMrcal,
        CameraFileFormat::kRosCameraInfo, CameraFileFormat::kColmap, CameraFileFormat::kKalibr}) {
    EXPECT_EQ(CameraFileFormatFromName(CameraFileFormatName(f)), f);
  }
  EXPECT_EQ(ErrorOf([] { CameraFileFormatFromName("rviz"); }),
            "camera file format 'rviz': expected ros, colmap, kalibr, json, opencv or mrcal");
}

TEST(CameraExports, CommentsCarryTheCalibrationAndNeverTheParser) {
  CameraFile f = DefaultJobCamera();
  f.rms_px = 0.0512;
  f.method = "iterate";
  for (auto format : {CameraFileFormat::kRosCameraInfo, CameraFileFormat::kColmap}) {
    const std::string text = CameraFileString(f, format);
    EXPECT_CONTAINS(text, "# calibration: method iterate rms_px 0.0512\n");
    ExpectSameCamera(f.camera, ParseCameraFile(text, format, "x").camera);
  }
}

}  // namespace
}  // namespace circlemetry
