// The export codecs' shared helpers (camera_exports_internal.h) and the dispatch over every
// camera file format (camera_exports.h).
#include "circlemetry/core/camera_exports.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <climits>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "camera_codec.h"
#include "camera_exports_internal.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/option_checks.h"

namespace circlemetry {
namespace exports {

std::string ShortestDouble(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("cannot write a non-finite number");
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string YamlDouble(double v) {
  std::string s = ShortestDouble(v);
  const size_t e = s.find('e');
  const std::string mantissa = s.substr(0, e);
  if (mantissa.find('.') == std::string::npos) {
    s.insert(e == std::string::npos ? s.size() : e, ".0");
  }
  return s;  // to_chars always signs the exponent ("e-04", "e+20")
}

std::string YamlList(const std::vector<double>& v) {
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + YamlDouble(v[i]);
  return s + "]";
}

std::string YamlQuoted(const std::string& s) {
  try {
    return nlohmann::json(s).dump();
  } catch (const nlohmann::json::exception&) {  // invalid UTF-8
    throw InputError("'" + s + "' is not valid UTF-8, so no YAML file can hold it");
  }
}

std::string CommentHeader(const CameraFile& file, const std::string& what) {
  std::string s = "# " + what + ", written by circlemetry " + CIRCLEMETRY_VERSION + "\n";
  if (!file.method.empty() || file.rms_px) {
    s += "# calibration:";
    if (!file.method.empty()) s += " method " + file.method;
    if (file.rms_px) s += " rms_px " + ShortestDouble(*file.rms_px);
    s += "\n";
  }
  return s;
}

std::vector<double> PaddedDistortion(const Camera& camera, size_t n) {
  std::vector<double> d = camera.distortion();
  if (d.size() > n) throw std::logic_error("PaddedDistortion: more coefficients than requested");
  d.resize(n, 0.0);
  return d;
}

std::string CameraName(const CameraFile& file, const std::string& given) {
  if (!given.empty()) return given;
  if (!file.extra_json.empty()) {
    const auto extra = nlohmann::json::parse(file.extra_json, nullptr, false);
    if (extra.is_object() && extra.contains("camera_name") && extra["camera_name"].is_string()) {
      const std::string name = extra["camera_name"].get<std::string>();
      if (!name.empty()) return name;
    }
  }
  return "camera";
}

Camera MakeCamera(const std::string& source, const PartKeys& keys, int width, int height, double fx,
                  double fy, double cx, double cy, const std::vector<double>& dist) {
  if (dist.size() > 8) throw std::logic_error("MakeCamera: more than 8 coefficients");
  size_t needed = 0;  // coefficients up to the last non-zero one
  for (size_t i = 0; i < dist.size(); ++i)
    if (dist[i] != 0.0) needed = i + 1;
  const LensModelId model = needed == 0   ? LensModelId::kPinhole
                            : needed <= 5 ? LensModelId::kOpenCV5
                                          : LensModelId::kOpenCV8;
  std::vector<double> params = {fx, fy, cx, cy};
  std::vector<double> d = dist;
  d.resize(GetLensModelInfo(model).num_distortion, 0.0);
  params.insert(params.end(), d.begin(), d.end());
  return camera_codec::CheckedCamera(source, model, width, height, std::move(params),
                                     [&](CameraPart part) -> std::string {
                                       switch (part) {
                                         case CameraPart::kImageSize:
                                           return keys.image_size;
                                         case CameraPart::kFocalLength:
                                           return keys.focal;
                                         case CameraPart::kPrincipalPoint:
                                           return keys.principal;
                                         case CameraPart::kDistortion:
                                           return keys.distortion;
                                       }
                                       return keys.image_size;
                                     });
}

// YamlReader -----------------------------------------------------------------------------------

YAML::Node YamlReader::Load(const std::string& text) const {
  if (text.find('\0') != std::string::npos) {
    throw InputError(source_ + ": not a text file (it contains a NUL byte)");
  }
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(source_ + ": malformed YAML: " + e.what());
  }
}

void YamlReader::Fail(const std::string& key, const YAML::Node& at, const std::string& what) const {
  std::string where;
  if (at.IsDefined() && at.Mark().line >= 0)
    where = " (line " + std::to_string(at.Mark().line + 1) + ")";
  throw InputError(source_ + ": key '" + key + "': " + what + where);
}

bool YamlReader::Has(const YAML::Node& map, const std::string& key) {
  if (!map.IsMap()) return false;
  const YAML::Node v = map[key];
  return v.IsDefined() && !v.IsNull();
}

YAML::Node YamlReader::Require(const YAML::Node& map, const std::string& key,
                               const std::string& path) const {
  if (!Has(map, key)) throw InputError(source_ + ": missing key '" + path + "'");
  return map[key];
}

const YAML::Node& YamlReader::Map(const YAML::Node& v, const std::string& path) const {
  if (!v.IsMap()) Fail(path, v, "expected a mapping");
  return v;
}

const YAML::Node& YamlReader::Sequence(const YAML::Node& v, const std::string& path) const {
  if (!v.IsSequence()) Fail(path, v, "expected a list");
  return v;
}

std::string YamlReader::String(const YAML::Node& v, const std::string& path) const {
  if (!v.IsScalar()) Fail(path, v, "expected a string");
  return v.Scalar();
}

namespace {
// A plain scalar, or one tagged as a number: a quoted "1.5" is a string to every other YAML
// reader, so it must not be a number to us.
bool NumberTag(const YAML::Node& v) {
  const std::string& tag = v.Tag();
  return tag == "?" || tag == "tag:yaml.org,2002:float" || tag == "tag:yaml.org,2002:int";
}

std::string Shown(const std::string& s) {
  return s.size() > 40 ? "'" + s.substr(0, 40) + "...'" : "'" + s + "'";
}
}  // namespace

double YamlReader::Number(const YAML::Node& v, const std::string& path) const {
  if (!v.IsScalar() || !NumberTag(v)) Fail(path, v, "expected a number");
  std::string s = v.Scalar();
  const char* begin = s.data();
  const char* end = s.data() + s.size();
  if (begin != end && *begin == '+') ++begin;
  double d = 0.0;
  const auto res = std::from_chars(begin, end, d);
  if (res.ec == std::errc::result_out_of_range) Fail(path, v, "number out of range: " + Shown(s));
  if (res.ec != std::errc() || res.ptr != end || begin == end) {
    Fail(path, v, "expected a number, got " + Shown(s));
  }
  if (!std::isfinite(d)) Fail(path, v, "is not finite");
  return d;
}

long long YamlReader::Integer(const YAML::Node& v, const std::string& path) const {
  if (!v.IsScalar() || !NumberTag(v)) Fail(path, v, "expected an integer");
  const std::string& s = v.Scalar();
  long long i = 0;
  const auto res = std::from_chars(s.data(), s.data() + s.size(), i);
  if (res.ec == std::errc::result_out_of_range) Fail(path, v, "integer out of range");
  if (res.ec != std::errc() || res.ptr != s.data() + s.size() || s.empty()) {
    Fail(path, v, "expected an integer, got " + Shown(s));
  }
  return i;
}

std::vector<double> YamlReader::Numbers(const YAML::Node& v, const std::string& path, int expected,
                                        const std::string& what) const {
  Sequence(v, path);
  if (expected >= 0 && static_cast<int>(v.size()) != expected) {
    Fail(path, v,
         "expected " + std::to_string(expected) + " numbers" +
             (what.empty() ? "" : " (" + what + ")") + ", got " + std::to_string(v.size()));
  }
  std::vector<double> out;
  for (size_t i = 0; i < v.size(); ++i) {
    out.push_back(Number(v[i], path + "[" + std::to_string(i) + "]"));
  }
  return out;
}

}  // namespace exports

// Dispatch ------------------------------------------------------------------------------------

namespace {

bool IsKalibrCameraKey(const std::string& key) {
  return key.size() > 3 && key.compare(0, 3, "cam") == 0 &&
         std::all_of(key.begin() + 3, key.end(),
                     [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
}

}  // namespace

std::string CameraFileFormatName(CameraFileFormat format) { return EnumName(format); }

CameraFileFormat CameraFileFormatFromName(std::string_view name) {
  return EnumFromName<CameraFileFormat>(std::string(name));
}

CameraFileFormat DetectCameraFileFormat(const std::string& path, const std::string& text) {
  const std::string ext = LowercaseExtension(path);
  if (ext == ".json") return CameraFileFormat::kJson;
  if (ext == ".cameramodel") return CameraFileFormat::kMrcal;
  if (ext == ".xml") return CameraFileFormat::kOpenCV;
  if (ext == ".txt") return CameraFileFormat::kColmap;
  if (ext != ".yml" && ext != ".yaml") {
    throw InputError(path + ": unknown camera file type '" + ext +
                     "' (expected .json, .yml, .yaml, .xml, .cameramodel or COLMAP's .txt)");
  }
  const size_t bom = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
  if (text.compare(bom, 6, "%YAML:") == 0) return CameraFileFormat::kOpenCV;
  if (text.find('\0') != std::string::npos) return CameraFileFormat::kOpenCV;
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception&) {
    // Not YAML to yaml-cpp, so not ROS's or Kalibr's; OpenCV's reader has the last word (and a
    // message of its own).
    return CameraFileFormat::kOpenCV;
  }
  if (!root.IsMap()) return CameraFileFormat::kOpenCV;
  for (const auto& kv : root) {
    if (kv.first.IsScalar() && IsKalibrCameraKey(kv.first.Scalar()) && kv.second.IsMap()) {
      return CameraFileFormat::kKalibr;
    }
  }
  for (const char* key :
       {"distortion_model", "rectification_matrix", "projection_matrix", "camera_name"}) {
    if (root[key].IsDefined()) return CameraFileFormat::kRosCameraInfo;
  }
  return CameraFileFormat::kOpenCV;
}

std::string CameraFileString(const CameraFile& file, CameraFileFormat format,
                             const CameraExportOptions& options) {
  options.Validate();
  switch (format) {
    case CameraFileFormat::kJson:
      return CameraJsonString(file);
    case CameraFileFormat::kOpenCV:
      return OpenCVCameraString(file, options.opencv_xml);
    case CameraFileFormat::kMrcal:
      return MrcalCameraModelString(file);
    case CameraFileFormat::kRosCameraInfo:
      return RosCameraInfoString(file, options.camera_name);
    case CameraFileFormat::kColmap:
      return ColmapCamerasString(file, options.colmap_camera_id);
    case CameraFileFormat::kKalibr: {
      std::string topic = options.kalibr_rostopic;
      if (topic.empty() && !options.camera_name.empty()) {
        topic = "/" + options.camera_name + "/image_raw";
      }
      return KalibrCamchainString(file, topic);
    }
  }
  throw std::logic_error("CameraFileString: unknown format");
}

CameraFile ParseCameraFile(const std::string& text, CameraFileFormat format,
                           const std::string& source, const std::string& select) {
  if (!select.empty() && format != CameraFileFormat::kColmap &&
      format != CameraFileFormat::kKalibr) {
    throw InputError(source + ": a " + CameraFileFormatName(format) +
                     " camera file holds one camera; selecting '" + select +
                     "' applies to COLMAP and Kalibr files only");
  }
  switch (format) {
    case CameraFileFormat::kJson:
      return ParseCameraJson(text, source);
    case CameraFileFormat::kOpenCV:
      return ParseOpenCVCamera(text, source);
    case CameraFileFormat::kMrcal:
      return ParseMrcalCameraModel(text, source);
    case CameraFileFormat::kRosCameraInfo:
      return ParseRosCameraInfo(text, source);
    case CameraFileFormat::kColmap:
      return ParseColmapCameras(text, source, select);
    case CameraFileFormat::kKalibr:
      return ParseKalibrCamchain(text, source, select);
  }
  throw std::logic_error("ParseCameraFile: unknown format");
}

CameraFile ReadCameraFile(const std::string& path, const std::string& select) {
  // The extension is checked before the file is read, so a wrong name is named as such even
  // when the file does not exist.
  DetectCameraFileFormat(path, "");
  const std::string text = ReadTextFile(path);
  return ParseCameraFile(text, DetectCameraFileFormat(path, text), path, select);
}

void CameraExportOptions::Validate() const {
  // COLMAP numbers its cameras from 1 and reads the id as a 32-bit integer.
  OptionChecks("camera export options")
      .IntWithin(colmap_camera_id, 1, 2147483647LL, "colmap_camera_id");
}

}  // namespace circlemetry
