// Camera files: circlemetry's camera.json, OpenCV's FileStorage YAML/XML and mrcal's .cameramodel.
//
// camera.json (docs/design.md#camera; written by calib_circles, read by everything else):
//
//   {"format": "circlemetry.camera/1", "image_size": [w, h], "lens_model": "opencv5",
//    "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], "distortion": [k1, k2, p1, p2, k3],
//    "rms_px": 0.05, "method": "iterate", "views_used": 10, "views_rejected": [], ...}
//
// format, image_size, lens_model, K and distortion are required; the calibration metadata
// (rms_px, method, views_used, views_rejected) and the optional blocks "uncertainty", "views" and
// "provenance" are read when present. Keys this reader does not know are kept in
// CameraFile::extra_json and written back unchanged, so tools can add their own.
//
// Every writer is lossless: a double is written as the shortest decimal that reads back to the
// same bits (at most 17 significant digits), and the file is replaced atomically
// (WriteFileAtomic), so a failed write never leaves a partial file. Every reader validates
// everything and throws InputError naming the file and the key (missing key, wrong type,
// non-finite number, wrong format tag, K not [[fx,0,cx],[0,fy,cy],[0,0,1]], distortion length not
// matching the lens model, unsupported lens model).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/camera_uncertainty.h"

namespace circlemetry {

inline constexpr const char* kCameraFormatTag = "circlemetry.camera/1";

// A view that the calibration did not use, and why.
struct RejectedView {
  std::string source;  // image file (or view name)
  std::string reason;
};

// One calibration view's outcome ("views" in camera.json).
struct ViewRecord {
  std::string source;
  bool used = true;
  std::string rejection_reason;   // when !used
  double rms_px = 0.0;            // OpenCV's per-point RMS of this view
  Eigen::Vector3d rvec{0, 0, 0};  // camera_from_board, Rodrigues
  Eigen::Vector3d tvec{0, 0, 0};  // mm
};

// Who wrote the file ("provenance" in camera.json).
struct Provenance {
  std::string tool;     // e.g. "calib_circles"
  std::string version;  // circlemetry version
  std::string date;     // ISO 8601, UTC
  std::string command_line;
};

// Provenance for now: version CIRCLEMETRY_VERSION, date = current UTC time.
Provenance MakeProvenance(const std::string& tool, const std::string& command_line = "");

struct CameraFile {
  Camera camera;

  // Calibration metadata (docs/design.md#camera); unset/empty when unknown (e.g. a hand-written
  // camera).
  std::optional<double> rms_px;  // OpenCV's per-point RMS reprojection error
  std::string method;            // "zhang", "iterate", "exact", "mrcal", ...
  std::optional<int> views_used;
  std::vector<RejectedView> views_rejected;

  // Optional blocks. !uncertainty.ok() means "absent" (not written).
  CalibrationUncertainty uncertainty;
  std::vector<ViewRecord> views;
  std::optional<Provenance> provenance;

  // Any further top-level keys, as the text of one JSON object ("" or "{}" for none). Keys must
  // not clash with the ones above (writing throws std::invalid_argument if they do).
  std::string extra_json;
};

// camera.json ---------------------------------------------------------------------------------
// `source` names the input in error messages.
CameraFile ParseCameraJson(const std::string& text, const std::string& source = "camera.json");
CameraFile ReadCameraJson(const std::string& path);
std::string CameraJsonString(const CameraFile& file);
void WriteCameraJson(const std::string& path, const CameraFile& file);

// OpenCV FileStorage (.yml/.yaml/.xml), as OpenCV's calibration sample writes it: image_width,
// image_height, camera_matrix (3x3), distortion_coefficients (4, 5 or 8 values as a 1xN or Nx1
// matrix; absent or all-zero with lens_model pinhole). We also write "lens_model" (ignored by
// OpenCV) so that a pinhole camera reads back as pinhole; without it the model follows from the
// number of coefficients (Camera::FromKAndDistortion). Other keys are ignored on read; only the
// camera is written (rms_px as avg_reprojection_error when known). OpenCV writes doubles with
// "%.16e", which is lossless.
CameraFile ReadOpenCVCamera(const std::string& path);
// The same from the file's text (YAML, XML or JSON: cv::FileStorage tells them apart by content);
// `source` names the input in error messages.
CameraFile ParseOpenCVCamera(const std::string& text, const std::string& source = "camera.yml");
// The file's text: YAML, or XML when `xml` (WriteOpenCVCamera picks it from the extension).
std::string OpenCVCameraString(const CameraFile& file, bool xml = false);
void WriteOpenCVCamera(const std::string& path, const CameraFile& file);

// mrcal .cameramodel: read with libmrcal (mrcal_read_cameramodel_string), so any file mrcal
// accepts is accepted; LENSMODEL_PINHOLE, _OPENCV4 (read as opencv5 with k3 = 0), _OPENCV5 and
// _OPENCV8 are supported, other models (splined, CAHVOR, ...) are an InputError naming the model.
// Non-zero extrinsics are kept in extra_json as "mrcal_rt_cam_ref" (our cameras have none).
// Written by us (mrcal's C writer keeps only 6 decimals) with lensmodel, intrinsics, zero
// extrinsics and imagersize; libmrcal reads it back bit-exactly.
CameraFile ReadMrcalCameraModel(const std::string& path);
CameraFile ParseMrcalCameraModel(const std::string& text, const std::string& source);
std::string MrcalCameraModelString(const CameraFile& file);
void WriteMrcalCameraModel(const std::string& path, const CameraFile& file);

// By extension: .json → camera.json; .yml, .yaml, .xml → OpenCV; .cameramodel → mrcal. Anything
// else is an InputError naming the path and listing the extensions. Reading also takes the
// exports of camera_exports.h: COLMAP cameras.txt (.txt), and ROS camera_info or Kalibr camchain
// YAML, which DetectCameraFileFormat tells from OpenCV's by their content.
CameraFile ReadCameraAny(const std::string& path);
void WriteCameraAny(const std::string& path, const CameraFile& file);
// Convenience: just the camera.
Camera ReadCamera(const std::string& path);

}  // namespace circlemetry
