// ROS camera_info YAML, the layout of camera_calibration_parsers (camera_exports.h).
#include <climits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "camera_exports_internal.h"
#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry {
namespace {

using exports::YamlDouble;
using exports::YamlList;
using exports::YamlReader;

std::string Matrix(const char* key, int rows, int cols, const std::vector<double>& data) {
  std::ostringstream s;
  s << key << ":\n  rows: " << rows << "\n  cols: " << cols << "\n  data: " << YamlList(data)
    << "\n";
  return s.str();
}

// A {rows, cols, data} block of exactly rows x cols numbers, row-major.
std::vector<double> ReadMatrix(const YamlReader& rd, const YAML::Node& root, const char* key,
                               int rows, int cols) {
  const std::string k = key;
  const YAML::Node m = rd.Map(rd.Require(root, k, k), k);
  const long long r = rd.Integer(rd.Require(m, "rows", k + ".rows"), k + ".rows");
  const long long c = rd.Integer(rd.Require(m, "cols", k + ".cols"), k + ".cols");
  if (r != rows || c != cols) {
    rd.Fail(k, m,
            "expected " + std::to_string(rows) + "x" + std::to_string(cols) + ", got " +
                std::to_string(r) + "x" + std::to_string(c));
  }
  return rd.Numbers(rd.Require(m, "data", k + ".data"), k + ".data", rows * cols,
                    std::to_string(rows) + "x" + std::to_string(cols) + ", row by row");
}

}  // namespace

std::string RosCameraInfoString(const CameraFile& file, const std::string& camera_name) {
  const Camera& cam = file.camera;
  std::string model;
  std::vector<double> d;
  switch (cam.model()) {
    case LensModelId::kPinhole:
    case LensModelId::kOpenCV5:
      model = "plumb_bob";
      d = exports::PaddedDistortion(cam, 5);
      break;
    case LensModelId::kOpenCV8:
      model = "rational_polynomial";
      d = exports::PaddedDistortion(cam, 8);
      break;
  }
  if (model.empty()) {
    throw InputError(std::string("lens model ") + cam.info().name +
                     " has no ROS camera_info distortion model that reproduces it exactly");
  }
  const double fx = cam.fx(), fy = cam.fy(), cx = cam.cx(), cy = cam.cy();
  std::ostringstream s;
  s << exports::CommentHeader(file, "ROS camera_info (camera_calibration_parsers)");
  s << "image_width: " << cam.width() << "\n";
  s << "image_height: " << cam.height() << "\n";
  s << "camera_name: " << exports::YamlQuoted(exports::CameraName(file, camera_name)) << "\n";
  s << Matrix("camera_matrix", 3, 3, {fx, 0, cx, 0, fy, cy, 0, 0, 1});
  s << "distortion_model: " << model << "\n";
  s << Matrix("distortion_coefficients", 1, static_cast<int>(d.size()), d);
  s << Matrix("rectification_matrix", 3, 3, {1, 0, 0, 0, 1, 0, 0, 0, 1});
  s << Matrix("projection_matrix", 3, 4, {fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0});
  return s.str();
}

void WriteRosCameraInfo(const std::string& path, const CameraFile& file,
                        const std::string& camera_name) {
  WriteFileAtomic(path, RosCameraInfoString(file, camera_name));
}

CameraFile ParseRosCameraInfo(const std::string& text, const std::string& source) {
  const YamlReader rd(source);
  const YAML::Node root = rd.Load(text);
  if (!root.IsMap()) throw InputError(source + ": expected a YAML mapping of camera_info keys");

  auto size = [&](const char* key) {
    const long long v = rd.Integer(rd.Require(root, key, key), key);
    if (v <= 0 || v > INT_MAX) rd.Fail(key, root[key], "must be a positive image size");
    return static_cast<int>(v);
  };
  const int width = size("image_width");
  const int height = size("image_height");

  const std::vector<double> K = ReadMatrix(rd, root, "camera_matrix", 3, 3);
  if (K[1] != 0.0 || K[3] != 0.0 || K[6] != 0.0 || K[7] != 0.0 || K[8] != 1.0) {
    rd.Fail("camera_matrix", root["camera_matrix"],
            "must be [fx, 0, cx, 0, fy, cy, 0, 0, 1] (no skew), got " + YamlList(K));
  }
  // Read for their shape only: a stereo camera's R and P describe its rectified image, while
  // K and D alone are the raw camera.
  ReadMatrix(rd, root, "rectification_matrix", 3, 3);
  ReadMatrix(rd, root, "projection_matrix", 3, 4);

  // camera_calibration_parsers assumes plumb_bob when the key is absent.
  std::string model = "plumb_bob";
  if (YamlReader::Has(root, "distortion_model")) {
    model = rd.String(root["distortion_model"], "distortion_model");
  }
  int n = 0;
  if (model == "plumb_bob") {
    n = 5;
  } else if (model == "rational_polynomial") {
    n = 8;
  } else {
    rd.Fail("distortion_model", root["distortion_model"],
            "'" + model + "' is not supported (plumb_bob and rational_polynomial are; " +
                (model == "equidistant" ? "equidistant is a fisheye model, which circlemetry's "
                                          "lens models do not include)"
                                        : "so are none of ROS's other models)"));
  }
  const std::string dk = "distortion_coefficients";
  const YAML::Node dn = rd.Map(rd.Require(root, dk, dk), dk);
  const long long rows = rd.Integer(rd.Require(dn, "rows", dk + ".rows"), dk + ".rows");
  const long long cols = rd.Integer(rd.Require(dn, "cols", dk + ".cols"), dk + ".cols");
  if (!((rows == 1 && cols == n) || (rows == n && cols == 1))) {
    rd.Fail(dk, dn,
            model + " needs 1x" + std::to_string(n) + " coefficients, got " + std::to_string(rows) +
                "x" + std::to_string(cols));
  }
  const std::vector<double> d =
      rd.Numbers(rd.Require(dn, "data", dk + ".data"), dk + ".data", n,
                 n == 5 ? "plumb_bob: k1, k2, p1, p2, k3"
                        : "rational_polynomial: k1, k2, p1, p2, k3, k4, k5, k6");

  for (const char* key : {"binning_x", "binning_y"}) {
    if (YamlReader::Has(root, key)) {
      const long long b = rd.Integer(root[key], key);
      if (b != 0 && b != 1) {
        rd.Fail(key, root[key],
                "binning " + std::to_string(b) +
                    " is not supported: K must describe the image as it is");
      }
    }
  }
  if (YamlReader::Has(root, "roi")) {
    const YAML::Node roi = rd.Map(root["roi"], "roi");
    long long v[4] = {0, 0, 0, 0};
    const char* names[4] = {"x_offset", "y_offset", "width", "height"};
    for (int i = 0; i < 4; ++i) {
      if (YamlReader::Has(roi, names[i])) {
        v[i] = rd.Integer(roi[names[i]], std::string("roi.") + names[i]);
      }
    }
    const bool whole =
        v[0] == 0 && v[1] == 0 && ((v[2] == 0 && v[3] == 0) || (v[2] == width && v[3] == height));
    if (!whole) {
      rd.Fail("roi", roi, "a region of interest smaller than the image is not supported");
    }
  }

  CameraFile f;
  f.camera = exports::MakeCamera(
      source,
      {"key 'image_width'", "key 'camera_matrix'", "key 'camera_matrix'", "key '" + dk + "'"},
      width, height, K[0], K[4], K[2], K[5], d);
  if (YamlReader::Has(root, "camera_name")) {
    nlohmann::json extra;
    extra["camera_name"] = rd.String(root["camera_name"], "camera_name");
    try {
      f.extra_json = extra.dump();
    } catch (const nlohmann::json::exception&) {
      rd.Fail("camera_name", root["camera_name"], "is not valid UTF-8");
    }
  }
  return f;
}

CameraFile ReadRosCameraInfo(const std::string& path) {
  return ParseRosCameraInfo(ReadTextFile(path), path);
}

}  // namespace circlemetry
