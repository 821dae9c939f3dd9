#include "circlemetry/core/camera_io.h"

#include <cctype>
#include <charconv>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <sstream>

#include "camera_codec.h"
#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry {
namespace camera_codec {

// ---------------------------------------------------------------------------------------------
// Number formatting shared by all writers.

// The shortest decimal that reads back to the same double (std::to_chars guarantees the round
// trip; at most 17 significant digits). Negative zero keeps its sign and a decimal point, because
// JSON readers parse a bare "-0" as the integer 0.
std::string FormatDouble(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("cannot write a non-finite number");
  if (v == 0.0) return std::signbit(v) ? "-0.0" : "0";
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string FormatList(const std::vector<double>& v, const std::string& sep) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + FormatDouble(v[i]);
  return s;
}

// ---------------------------------------------------------------------------------------------
// Validation shared by the readers.

// What each codec calls the parts of a camera, for messages that name the key to fix.

Camera CheckedCamera(const std::string& source, LensModelId model, int width, int height,
                     std::vector<double> params,
                     const std::function<std::string(CameraPart)>& where) {
  Camera camera;
  try {
    camera = Camera(model, width, height, std::move(params));
  } catch (const std::invalid_argument& e) {
    throw InputError(source + ": " + e.what());
  }
  if (const auto bad = FindImplausibility(camera)) {
    throw InputError(source + ": " + where(bad->part) + ": " + bad->reason);
  }
  return camera;
}

Camera MakeCamera(const std::string& source, const CameraKeys& keys, LensModelId model, int width,
                  int height, std::vector<double> params) {
  return CheckedCamera(source, model, width, height, std::move(params),
                       [&](CameraPart part) { return "key '" + std::string(keys.Of(part)) + "'"; });
}

// K must be [[fx,0,cx],[0,fy,cy],[0,0,1]]: circlemetry's models have no skew.
void CheckK(const Eigen::Matrix3d& K, const std::string& source, const std::string& key) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(K(r, c))) {
        throw InputError(source + ": key '" + key + "': element [" + std::to_string(r) + "][" +
                         std::to_string(c) + "] is not finite");
      }
  if (K(0, 1) != 0.0 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    std::ostringstream s;
    s.precision(17);
    s << source << ": key '" << key
      << "': must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew), got [[" << K(0, 0) << ", "
      << K(0, 1) << ", " << K(0, 2) << "], [" << K(1, 0) << ", " << K(1, 1) << ", " << K(1, 2)
      << "], [" << K(2, 0) << ", " << K(2, 1) << ", " << K(2, 2) << "]]";
    throw InputError(s.str());
  }
  if (!(K(0, 0) > 0.0) || !(K(1, 1) > 0.0)) {
    throw InputError(source + ": key '" + key + "': focal lengths fx, fy must be positive");
  }
}

std::vector<double> ParamsFromK(const Eigen::Matrix3d& K, const std::vector<double>& dist) {
  std::vector<double> p = {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
  p.insert(p.end(), dist.begin(), dist.end());
  return p;
}

}  // namespace camera_codec

Provenance MakeProvenance(const std::string& tool, const std::string& command_line) {
  Provenance p;
  p.tool = tool;
  p.version = CIRCLEMETRY_VERSION;
  p.command_line = command_line;
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  p.date = buf;
  return p;
}

// -----------------------------------------------------------------------------------------------
// Dispatch

namespace {
enum class CameraFormat { kJson, kOpenCV, kMrcal };

CameraFormat FormatFromPath(const std::string& path) {
  const std::string ext = LowercaseExtension(path);
  if (ext == ".json") return CameraFormat::kJson;
  if (ext == ".yml" || ext == ".yaml" || ext == ".xml") return CameraFormat::kOpenCV;
  if (ext == ".cameramodel") return CameraFormat::kMrcal;
  throw InputError(path + ": unknown camera file type '" + ext +
                   "' (expected .json, .yml, .yaml, .xml or .cameramodel)");
}
}  // namespace

// The exports (camera_exports.h) read back too: COLMAP's .txt, and ROS camera_info and Kalibr
// camchain YAML told from OpenCV's by their keys.
CameraFile ReadCameraAny(const std::string& path) { return ReadCameraFile(path); }

void WriteCameraAny(const std::string& path, const CameraFile& file) {
  switch (FormatFromPath(path)) {
    case CameraFormat::kJson:
      return WriteCameraJson(path, file);
    case CameraFormat::kOpenCV:
      return WriteOpenCVCamera(path, file);
    case CameraFormat::kMrcal:
      return WriteMrcalCameraModel(path, file);
  }
}

Camera ReadCamera(const std::string& path) { return ReadCameraAny(path).camera; }

}  // namespace circlemetry
