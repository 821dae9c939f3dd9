// Kalibr camchain YAML (camera_exports.h): pinhole cameras with radtan (k1, k2, p1, p2) or no
// distortion, in OpenCV's pixel convention.
#include <algorithm>
#include <climits>
#include <sstream>

#include "camera_exports_internal.h"
#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry {
namespace {

using exports::YamlReader;

bool IsCameraKey(const std::string& key) {
  return key.size() > 3 && key.compare(0, 3, "cam") == 0 &&
         std::all_of(key.begin() + 3, key.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// What to do about a k3 that radtan cannot hold: calibrate with a model that has none, if the
// registry has one.
std::string FourCoefficientAdvice() {
  std::string all;
  for (const LensModelInfo& m : AllLensModels()) {
    if (std::string(m.mrcal_name) == "LENSMODEL_OPENCV4") {
      return std::string("calibrate with --lens ") + m.name +
             " (k1, k2, p1, p2) to get a camera Kalibr can hold";
    }
    all += std::string(all.empty() ? "" : ", ") + m.name;
  }
  return "the lens-model registry has no 4-coefficient (k1, k2, p1, p2) model to calibrate with "
         "(--lens takes " +
         all + "); ROS camera_info and COLMAP hold this camera exactly";
}

}  // namespace

std::string KalibrCamchainString(const CameraFile& file, const std::string& rostopic) {
  const Camera& cam = file.camera;
  std::string model;
  std::vector<double> coeffs;
  switch (cam.model()) {
    case LensModelId::kPinhole:
      model = "none";
      break;
    case LensModelId::kOpenCV5:
    case LensModelId::kOpenCV8: {
      const std::vector<double> d = cam.distortion();
      const std::vector<std::string> names = ParamNames(cam.model());
      for (size_t i = 4; i < d.size(); ++i) {
        if (d[i] != 0.0) {
          throw InputError(std::string("lens model ") + cam.info().name +
                           " cannot be written exactly as a Kalibr camchain: its radtan "
                           "distortion holds k1, k2, p1, p2 only, and " +
                           names[4 + i] + " = " + exports::ShortestDouble(d[i]) + " is not 0; " +
                           FourCoefficientAdvice());
        }
      }
      model = "radtan";
      coeffs.assign(d.begin(), d.begin() + 4);
      break;
    }
  }
  if (model.empty()) {
    throw InputError(std::string("lens model ") + cam.info().name +
                     " has no Kalibr camera and distortion model that reproduce it exactly");
  }
  if (cam.cx() < 0.0 || cam.cy() < 0.0) {
    throw InputError("a Kalibr camchain cannot hold principal point (" +
                     exports::ShortestDouble(cam.cx()) + ", " + exports::ShortestDouble(cam.cy()) +
                     "): Kalibr refuses negative pu, pv");
  }
  const std::string topic =
      rostopic.empty() ? "/" + exports::CameraName(file, "") + "/image_raw" : rostopic;
  std::ostringstream s;
  s << exports::CommentHeader(file, "Kalibr camchain");
  s << "cam0:\n";
  s << "  camera_model: pinhole\n";
  s << "  intrinsics: " << exports::YamlList({cam.fx(), cam.fy(), cam.cx(), cam.cy()}) << "\n";
  s << "  distortion_model: " << model << "\n";
  s << "  distortion_coeffs: " << exports::YamlList(coeffs) << "\n";
  s << "  resolution: [" << cam.width() << ", " << cam.height() << "]\n";
  s << "  rostopic: " << exports::YamlQuoted(topic) << "\n";
  s << "  cam_overlaps: []\n";
  return s.str();
}

void WriteKalibrCamchain(const std::string& path, const CameraFile& file,
                         const std::string& rostopic) {
  WriteFileAtomic(path, KalibrCamchainString(file, rostopic));
}

CameraFile ParseKalibrCamchain(const std::string& text, const std::string& source,
                               const std::string& select) {
  const YamlReader rd(source);
  const YAML::Node root = rd.Load(text);
  if (!root.IsMap()) throw InputError(source + ": expected a YAML mapping of cam0, cam1, ...");
  std::vector<std::string> keys;
  for (const auto& kv : root) {
    if (kv.first.IsScalar() && IsCameraKey(kv.first.Scalar())) keys.push_back(kv.first.Scalar());
  }
  std::string listed;
  for (const std::string& k : keys) listed += (listed.empty() ? "" : ", ") + k;
  std::string key = select;
  if (key.empty()) {
    if (keys.empty()) throw InputError(source + ": no camera (keys cam0, cam1, ...)");
    if (keys.size() > 1) {
      throw InputError(source + ": holds " + std::to_string(keys.size()) + " cameras (" + listed +
                       "); select one by its key");
    }
    key = keys[0];
  } else if (std::find(keys.begin(), keys.end(), key) == keys.end()) {
    throw InputError(source + ": no camera '" + key + "'" +
                     (keys.empty() ? "" : " (the file has " + listed + ")"));
  }
  const YAML::Node cam = rd.Map(root[key], key);
  auto path = [&](const char* field) { return key + "." + field; };

  const std::string camera_model =
      rd.String(rd.Require(cam, "camera_model", path("camera_model")), path("camera_model"));
  if (camera_model != "pinhole") {
    rd.Fail(path("camera_model"), cam["camera_model"],
            "'" + camera_model +
                "' is not supported: only pinhole has an exact equivalent "
                "among circlemetry's lens models (omni, eucm and ds have none)");
  }
  const std::vector<double> in = rd.Numbers(rd.Require(cam, "intrinsics", path("intrinsics")),
                                            path("intrinsics"), 4, "pinhole: fu, fv, pu, pv");
  // Kalibr's own reader refuses it, and taking it would give a camera our writer cannot write
  // back (fuzz/corpus/camera_exports/regress_kalibr_negative_pu.yaml).
  if (in[2] < 0.0 || in[3] < 0.0) {
    rd.Fail(path("intrinsics"), cam["intrinsics"],
            "principal point (" + exports::ShortestDouble(in[2]) + ", " +
                exports::ShortestDouble(in[3]) + "): Kalibr refuses negative pu, pv");
  }
  const std::string dmodel = rd.String(
      rd.Require(cam, "distortion_model", path("distortion_model")), path("distortion_model"));
  int n = 0;
  if (dmodel == "radtan") {
    n = 4;
  } else if (dmodel != "none") {
    rd.Fail(path("distortion_model"), cam["distortion_model"],
            "'" + dmodel +
                "' is not supported (radtan and none are; equidistant and fov have "
                "no exact equivalent among circlemetry's lens models)");
  }
  // Kalibr requires the key even for "none" (with no coefficients); so do we.
  const std::vector<double> d = rd.Numbers(
      rd.Require(cam, "distortion_coeffs", path("distortion_coeffs")), path("distortion_coeffs"), n,
      n ? "radtan: k1, k2, r1, r2" : "none: no coefficients");
  const YAML::Node res = rd.Require(cam, "resolution", path("resolution"));
  rd.Sequence(res, path("resolution"));
  if (res.size() != 2) rd.Fail(path("resolution"), res, "expected [width, height]");
  int size[2];
  for (int i = 0; i < 2; ++i) {
    const long long v = rd.Integer(res[i], path("resolution") + "[" + std::to_string(i) + "]");
    if (v <= 0 || v > INT_MAX) rd.Fail(path("resolution"), res, "must be positive");
    size[i] = static_cast<int>(v);
  }
  CameraFile f;
  f.camera = exports::MakeCamera(
      source,
      {"key '" + path("resolution") + "'", "key '" + path("intrinsics") + "'",
       "key '" + path("intrinsics") + "'", "key '" + path("distortion_coeffs") + "'"},
      size[0], size[1], in[0], in[1], in[2], in[3], d);
  return f;
}

CameraFile ReadKalibrCamchain(const std::string& path, const std::string& select) {
  return ParseKalibrCamchain(ReadTextFile(path), path, select);
}

}  // namespace circlemetry
