// What the camera-file codecs share (camera_io.cc dispatches to camera_json.cc,
// camera_opencv.cc and camera_mrcal.cc): numbers written so they read back to the same double,
// the extension rule, and the validation that turns a camera no lens could have into an
// InputError naming the file and the key. Private to core.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/camera_plausibility.h"

namespace circlemetry::camera_codec {

// The shortest decimal that reads back to the same double; negative zero keeps its sign.
std::string FormatDouble(double v);
std::string FormatList(const std::vector<double>& v, const std::string& sep = ", ");

// What each codec calls the parts of a camera, for messages that name the key to fix.
struct CameraKeys {
  const char* image_size;
  const char* focal;
  const char* principal;
  const char* distortion;

  const char* Of(CameraPart part) const {
    switch (part) {
      case CameraPart::kImageSize:
        return image_size;
      case CameraPart::kFocalLength:
        return focal;
      case CameraPart::kPrincipalPoint:
        return principal;
      case CameraPart::kDistortion:
        return distortion;
    }
    return image_size;
  }
};

// The Camera, or an InputError "<source>: <where(part)>: <why>" when its constructor refuses it or
// no lens could have it (camera_plausibility.h); `where` names the offending part the way the
// file's format does.
Camera CheckedCamera(const std::string& source, LensModelId model, int width, int height,
                     std::vector<double> params,
                     const std::function<std::string(CameraPart)>& where);

// CheckedCamera with the part named "key '<name>'" from `keys`.
Camera MakeCamera(const std::string& source, const CameraKeys& keys, LensModelId model, int width,
                  int height, std::vector<double> params);
// K must be [[fx,0,cx],[0,fy,cy],[0,0,1]] with positive focal lengths (no skew in our models).
void CheckK(const Eigen::Matrix3d& K, const std::string& source, const std::string& key);
// Our parameter vector: fx, fy, cx, cy, then the distortion.
std::vector<double> ParamsFromK(const Eigen::Matrix3d& K, const std::vector<double>& dist);

// CameraFile::extra_json as a JSON object; throws std::invalid_argument for a bad blob or one
// that repeats a standard camera.json key (it comes from our own code, not from a user's file).
nlohmann::json ParseExtra(const std::string& extra_json);

}  // namespace circlemetry::camera_codec
