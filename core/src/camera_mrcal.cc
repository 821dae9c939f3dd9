// mrcal's .cameramodel, read and written through libmrcal's own C API.
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "camera_codec.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/mrcal_c.h"

namespace circlemetry {
using namespace camera_codec;
namespace {

using json = nlohmann::json;

struct MrcalModelDeleter {
  void operator()(mrcal_cameramodel_t* m) const { mrcal_free_cameramodel(&m); }
};
using MrcalModelPtr = std::unique_ptr<mrcal_cameramodel_t, MrcalModelDeleter>;

}  // namespace

// -----------------------------------------------------------------------------------------------
// mrcal .cameramodel

CameraFile ParseMrcalCameraModel(const std::string& text, const std::string& source) {
  // libmrcal 2.2 (Debian 12) reads past the end of its buffer when the text ends inside a comment
  // or a quoted string: its lexer has no end-of-input rule for either (fixed upstream in 2.5). A
  // newline, then a comment holding a quote and a newline, ends both. To mrcal that is trailing
  // whitespace, and a string closed by that quote has nothing after it to complete a key or value
  // with, so a valid text means the same and an unfinished one stays an error.
  const std::string padded = text + "\n#'\n";
  if (padded.size() > static_cast<size_t>(INT_MAX)) throw InputError(source + ": file too large");
  MrcalModelPtr m(mrcal_read_cameramodel_string(padded.c_str(), static_cast<int>(padded.size())));
  if (!m) {
    throw InputError(source +
                     ": libmrcal cannot parse this .cameramodel (its reason is printed "
                     "above; it needs lensmodel, intrinsics, extrinsics, imagersize)");
  }
  char name_buf[1024];
  if (!mrcal_lensmodel_name(name_buf, sizeof(name_buf), &m->lensmodel)) {
    std::snprintf(name_buf, sizeof(name_buf), "%s",
                  mrcal_lensmodel_name_unconfigured(&m->lensmodel));
  }
  const std::string mrcal_name = name_buf;
  LensModelId model;
  switch (m->lensmodel.type) {
    case MRCAL_LENSMODEL_PINHOLE:
      model = LensModelId::kPinhole;
      break;
    case MRCAL_LENSMODEL_OPENCV4:
    case MRCAL_LENSMODEL_OPENCV5:
      model = LensModelId::kOpenCV5;
      break;
    case MRCAL_LENSMODEL_OPENCV8:
      model = LensModelId::kOpenCV8;
      break;
    default: {
      std::string supported;
      for (const auto& i : AllLensModels()) supported += std::string(i.mrcal_name) + ", ";
      throw InputError(source + ": lens model " + mrcal_name +
                       " is not supported (supported: " + supported + "LENSMODEL_OPENCV4)");
    }
  }
  const int n = mrcal_lensmodel_num_params(&m->lensmodel);
  std::vector<double> params(m->intrinsics, m->intrinsics + n);
  if (m->lensmodel.type == MRCAL_LENSMODEL_OPENCV4) params.push_back(0.0);  // k3 = 0
  if (m->imagersize[0] == 0 || m->imagersize[1] == 0 || m->imagersize[0] > INT_MAX ||
      m->imagersize[1] > INT_MAX) {
    throw InputError(source + ": key 'imagersize': width and height must be positive");
  }
  CameraFile f;
  f.camera = MakeCamera(source, {"imagersize", "intrinsics", "intrinsics", "intrinsics"}, model,
                        static_cast<int>(m->imagersize[0]), static_cast<int>(m->imagersize[1]),
                        std::move(params));
  if (std::any_of(m->rt_cam_ref, m->rt_cam_ref + 6, [](double v) { return v != 0.0; })) {
    json extra;
    extra["mrcal_rt_cam_ref"] = std::vector<double>(m->rt_cam_ref, m->rt_cam_ref + 6);
    f.extra_json = extra.dump();
  }
  return f;
}

CameraFile ReadMrcalCameraModel(const std::string& path) {
  return ParseMrcalCameraModel(ReadTextFile(path), path);
}

std::string MrcalCameraModelString(const CameraFile& file) {
  const Camera& cam = file.camera;
  std::vector<double> rt(6, 0.0);
  const json extra = ParseExtra(file.extra_json);
  if (extra.contains("mrcal_rt_cam_ref")) {
    const json& e = extra["mrcal_rt_cam_ref"];
    if (!e.is_array() || e.size() != 6) {
      throw std::invalid_argument("extra_json: mrcal_rt_cam_ref must hold 6 numbers");
    }
    for (int i = 0; i < 6; ++i) rt[i] = e[i].get<double>();
  }
  std::ostringstream s;
  s << "# Written by circlemetry " << CIRCLEMETRY_VERSION
    << " (numbers are exact: shortest decimals that read back to the same doubles)\n";
  if (file.method.size()) s << "# method: " << file.method << '\n';
  if (file.rms_px) s << "# rms_px: " << FormatDouble(*file.rms_px) << '\n';
  s << "{\n";
  s << "    'lensmodel':  '" << cam.info().mrcal_name << "',\n\n";
  s << "    # intrinsics are fx,fy,cx,cy,distortion0,distortion1,....\n";
  s << "    'intrinsics': [ " << FormatList(cam.params()) << ",],\n\n";
  s << "    # extrinsics are rt_fromref\n";
  s << "    'extrinsics': [ " << FormatList(rt) << ",],\n\n";
  s << "    'imagersize': [ " << cam.width() << ", " << cam.height() << ",],\n";
  s << "}\n";
  return s.str();
}

void WriteMrcalCameraModel(const std::string& path, const CameraFile& file) {
  WriteFileAtomic(path, MrcalCameraModelString(file));
}

}  // namespace circlemetry
