// Exports of a calibrated camera to the formats other tools read, and readers for them, so that
// a camera goes from circlemetry to ROS, COLMAP or Kalibr (and back) without anyone retyping it:
//
//   ROS camera_info YAML   what camera_calibration_parsers (camera_info_manager, the ROS
//                          calibrator) reads and writes
//   COLMAP cameras.txt     one line per camera: CAMERA_ID MODEL WIDTH HEIGHT PARAMS...
//   Kalibr camchain YAML   cam0: {camera_model, intrinsics, distortion_model, ...}
//
// Exact or refused. A format gets the camera only when one of its models reproduces every pixel
// of ours exactly; otherwise the writer throws InputError naming our lens model, the format and
// the coefficient it has no place for. Nothing is ever dropped or rounded to fit.
//
//   lens model  ROS camera_info              COLMAP                     Kalibr camchain
//   pinhole     plumb_bob, 5 zeros           PINHOLE                    pinhole / none
//   opencv5     plumb_bob                    OPENCV when k3 = 0,        pinhole / radtan when
//                                            else FULL_OPENCV           k3 = 0, else refused
//                                            (k4 = k5 = k6 = 0)
//   opencv8     rational_polynomial          FULL_OPENCV                pinhole / radtan when
//                                                                       k3..k6 = 0, else refused
//
// All three use OpenCV's distortion (k1, k2, p1, p2[, k3[, k4, k5, k6]], the same polynomial and
// the same order; checked against their sources). ROS and Kalibr put the centre of the top-left
// pixel at (0, 0) like circlemetry (docs/conventions.md); COLMAP puts the image's top-left
// *corner* at (0, 0), so the centre of that pixel is (0.5, 0.5) and COLMAP's principal point is
// ours + 0.5 in x and y (focal lengths and distortion are unchanged). The writer adds the half
// pixel and the reader takes it off; that is the only conversion anywhere in this file.
//
// Numbers are written as the shortest decimal that reads back to the same double, in a form every
// YAML 1.1 reader (PyYAML, which Kalibr uses) takes for a float: always with a '.', and an
// exponent with its sign ("5.0e-04", "1167.0"). Readers return the smallest lens model that
// reproduces the file exactly (all-zero distortion: pinhole; k4 = k5 = k6 = 0: opencv5), so a
// calibrated camera reads back as itself, bit for bit (only a model whose trailing coefficients
// are exactly 0 comes back as the smaller one, with the same numbers). The one exception is
// COLMAP's cx, cy when adding the half pixel crosses a power of two and rounds (by half an ulp:
// < 2e-11 px for any plausible cx).
//
// Readers validate the whole file against the format's schema and throw InputError naming the
// file and the key (or line), then check the camera like every other reader
// (camera_plausibility.h). A file that holds several cameras (a COLMAP model of several, a
// Kalibr stereo camchain) needs `select`: the COLMAP CAMERA_ID or the Kalibr key ("cam1").
#pragma once

#include <string>
#include <string_view>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/enum_names.h"
#include "circlemetry/core/errors.h"

namespace circlemetry {

// ROS camera_info ------------------------------------------------------------------------------
//
//   image_width: 2304
//   image_height: 1750
//   camera_name: "camera"
//   camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}   (block style)
//   distortion_model: plumb_bob          # or rational_polynomial
//   distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}   (8 for rational)
//   rectification_matrix: {rows: 3, cols: 3, data: identity}          (a mono camera)
//   projection_matrix: {rows: 3, cols: 4, data: [fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0]}
//
// Reading: image_width, image_height, camera_matrix, distortion_coefficients,
// rectification_matrix and projection_matrix are required (camera_calibration_parsers needs them
// too); distortion_model defaults to plumb_bob as there. R and P of a stereo camera are accepted
// (the raw camera is K and D alone); equidistant (fisheye) and other models, binning other than 1
// and a region of interest smaller than the image are refused. camera_name is kept in
// CameraFile::extra_json as "camera_name", and the writer uses it when `camera_name` is empty.
std::string RosCameraInfoString(const CameraFile& file, const std::string& camera_name = "");
void WriteRosCameraInfo(const std::string& path, const CameraFile& file,
                        const std::string& camera_name = "");
CameraFile ParseRosCameraInfo(const std::string& text,
                              const std::string& source = "camera_info.yaml");
CameraFile ReadRosCameraInfo(const std::string& path);

// COLMAP cameras.txt ---------------------------------------------------------------------------
//
//   # Camera list with one line of data per camera:
//   #   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
//   1 FULL_OPENCV 2304 1750 fx fy cx+0.5 cy+0.5 k1 k2 p1 p2 k3 k4 k5 k6
//
// Reading also takes SIMPLE_PINHOLE (f, cx, cy), SIMPLE_RADIAL (f, cx, cy, k) and RADIAL
// (f, cx, cy, k1, k2), which are special cases of ours; fisheye and thin-prism models are
// refused by name. `select` is a CAMERA_ID; empty: the file must hold exactly one camera.
// pycolmap reads what we write (tests/python/test_camera_exports.py).
std::string ColmapCamerasString(const CameraFile& file, long long camera_id = 1);
void WriteColmapCameras(const std::string& path, const CameraFile& file, long long camera_id = 1);
CameraFile ParseColmapCameras(const std::string& text, const std::string& source = "cameras.txt",
                              const std::string& select = "");
CameraFile ReadColmapCameras(const std::string& path, const std::string& select = "");

// Kalibr camchain ------------------------------------------------------------------------------
//
//   cam0:
//     camera_model: pinhole
//     intrinsics: [fu, fv, pu, pv]
//     distortion_model: radtan            # none for a pinhole camera
//     distortion_coeffs: [k1, k2, r1, r2]
//     resolution: [w, h]
//     rostopic: /camera/image_raw
//     cam_overlaps: []
//
// radtan has no k3: a camera whose k3 (or k4..k6) is not zero is refused, naming the
// coefficient, with the advice to calibrate with a 4-coefficient lens model when the registry has
// one. Kalibr also refuses a negative principal point, so the writer does. `rostopic` empty:
// "/<camera name>/image_raw", the name as for ROS ("camera" when unknown).
// Reading: camera_model pinhole with distortion_model radtan or none; omni, eucm, ds,
// equidistant and fov are refused by name. `select` is a key ("cam1"); empty: the file must hold
// exactly one camera. Further keys (T_cn_cnm1, T_cam_imu, timeshift_cam_imu, ...) are ignored.
std::string KalibrCamchainString(const CameraFile& file, const std::string& rostopic = "");
void WriteKalibrCamchain(const std::string& path, const CameraFile& file,
                         const std::string& rostopic = "");
CameraFile ParseKalibrCamchain(const std::string& text, const std::string& source = "camchain.yaml",
                               const std::string& select = "");
CameraFile ReadKalibrCamchain(const std::string& path, const std::string& select = "");

// Every format, for tools that convert between them ---------------------------------------------

enum class CameraFileFormat { kJson, kOpenCV, kMrcal, kRosCameraInfo, kColmap, kKalibr };
// The names convert_camera --to takes; the exports first, as its --help lists them.
template <>
struct EnumNameTable<CameraFileFormat> {
  static constexpr std::string_view kWhat = "camera file format";
  static constexpr std::array<std::pair<CameraFileFormat, std::string_view>, 6> kNames = {{
      {CameraFileFormat::kRosCameraInfo, "ros"},
      {CameraFileFormat::kColmap, "colmap"},
      {CameraFileFormat::kKalibr, "kalibr"},
      {CameraFileFormat::kJson, "json"},
      {CameraFileFormat::kOpenCV, "opencv"},
      {CameraFileFormat::kMrcal, "mrcal"},
  }};
};

// EnumName / EnumFromName of the table above (InputError naming `name` and listing the names).
std::string CameraFileFormatName(CameraFileFormat format);
CameraFileFormat CameraFileFormatFromName(std::string_view name);

// What a file holds. By extension: .json camera.json, .cameramodel mrcal, .xml OpenCV, .txt COLMAP
// cameras.txt. A .yml / .yaml file by its content: OpenCV's FileStorage starts with "%YAML:"; a
// mapping with a cam<N> key is a Kalibr camchain; one with distortion_model,
// rectification_matrix, projection_matrix or camera_name is ROS camera_info; anything else goes
// to the OpenCV reader, as before these exports existed. InputError naming the path for another
// extension.
CameraFileFormat DetectCameraFileFormat(const std::string& path, const std::string& text);

// Options of the writers that have any.
struct CameraExportOptions {
  std::string camera_name;         // ROS camera_name; empty: the file's, else "camera"
  long long colmap_camera_id = 1;  // COLMAP CAMERA_ID
  std::string kalibr_rostopic;     // Kalibr rostopic; empty: "/<camera name>/image_raw"
  bool opencv_xml = false;         // OpenCV FileStorage as XML instead of YAML

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

// The file's text in `format`; InputError when the format cannot hold the camera exactly.
std::string CameraFileString(const CameraFile& file, CameraFileFormat format,
                             const CameraExportOptions& options = {});
// `text` parsed as `format`; `source` names it in messages; `select` as for the readers above
// (only COLMAP and Kalibr files can hold several cameras).
CameraFile ParseCameraFile(const std::string& text, CameraFileFormat format,
                           const std::string& source, const std::string& select = "");
// Any camera file (DetectCameraFileFormat); ReadCameraAny is ReadCameraFile(path).
CameraFile ReadCameraFile(const std::string& path, const std::string& select = "");

}  // namespace circlemetry
