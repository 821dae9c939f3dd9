// What the three export codecs (ros_camera_info.cc, colmap_cameras.cc, kalibr_camchain.cc)
// share: number formatting, the model choice on reading, checked camera construction and typed
// YAML access with messages that name the file, the key and the line.
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/camera_plausibility.h"

namespace circlemetry::exports {

// The shortest decimal that reads back to the same double (std::to_chars), as C++ streams and
// COLMAP read it.
std::string ShortestDouble(double v);

// The same digits in a form that YAML 1.1 readers resolve as a float: PyYAML (Kalibr's reader)
// needs a '.' and a signed exponent, or it returns "5e-04" and "1167" as a string and an int.
std::string YamlDouble(double v);
std::string YamlList(const std::vector<double>& v);

// A YAML double-quoted scalar (JSON's escapes are YAML's); InputError when `s` is not UTF-8.
std::string YamlQuoted(const std::string& s);

// "# Written by circlemetry <version>" and, when known, the method and its RMS, as comment lines.
std::string CommentHeader(const CameraFile& file, const std::string& what);

// The camera's distortion in OpenCV's order (k1, k2, p1, p2, k3, k4, k5, k6), padded with zeros to
// n values. std::logic_error when it has more than n coefficients (a caller's bug).
std::vector<double> PaddedDistortion(const Camera& camera, size_t n);

// The name our camera has in ROS / Kalibr: `given`, else extra_json's "camera_name", else
// "camera".
std::string CameraName(const CameraFile& file, const std::string& given);

// Which key or line of a file holds each part of the camera, for the plausibility messages.
struct PartKeys {
  std::string image_size, focal, principal, distortion;
};

// The smallest registry model that reproduces fx, fy, cx, cy and `dist` (OpenCV's order, at most
// 8, the rest zero) exactly: pinhole when every coefficient is zero, opencv5 up to k3, else
// opencv8. Builds and checks the camera (camera_plausibility.h); InputError naming `source` and
// the key otherwise.
Camera MakeCamera(const std::string& source, const PartKeys& keys, int width, int height, double fx,
                  double fy, double cx, double cy, const std::vector<double>& dist);

// Typed access to a parsed YAML document. Messages: "<source>: key 'a.b[2]': <what> (line N)".
class YamlReader {
 public:
  explicit YamlReader(std::string source) : source_(std::move(source)) {}

  // Parses `text`; InputError "<source>: malformed YAML: ..." on a syntax error.
  YAML::Node Load(const std::string& text) const;

  [[noreturn]] void Fail(const std::string& key, const YAML::Node& at,
                         const std::string& what) const;
  // The value of `key` in `map`; InputError "missing key" when absent or null.
  YAML::Node Require(const YAML::Node& map, const std::string& key, const std::string& path) const;
  // Present and not null.
  static bool Has(const YAML::Node& map, const std::string& key);

  const YAML::Node& Map(const YAML::Node& v, const std::string& path) const;
  const YAML::Node& Sequence(const YAML::Node& v, const std::string& path) const;
  std::string String(const YAML::Node& v, const std::string& path) const;
  // A finite number written as a plain decimal (no YAML special floats, no numbers in quotes).
  double Number(const YAML::Node& v, const std::string& path) const;
  long long Integer(const YAML::Node& v, const std::string& path) const;
  // A sequence of numbers; expected < 0 accepts any length. `what` explains the expected count.
  std::vector<double> Numbers(const YAML::Node& v, const std::string& path, int expected,
                              const std::string& what = "") const;

  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

}  // namespace circlemetry::exports
