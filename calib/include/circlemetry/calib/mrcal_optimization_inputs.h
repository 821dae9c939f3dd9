// mrcal's `optimization_inputs`: the arguments of mrcal.optimize() at the optimum, stored in a
// `.cameramodel` so that mrcal's tools (mrcal-show-residuals, mrcal-show-projection-uncertainty,
// mrcal.projection_uncertainty) can re-evaluate the solve (docs/calibration.md#mrcal-interop).
//
// The format is python3-mrcal 2.2's (cameramodel.py, _serialize_optimization_inputs): a numpy
// .npz archive — a zip of one `<key>.npy` per dict entry, None stored as the empty string '' —
// encoded with Python's base64.b85encode and written as the bytes literal
// `'optimization_inputs': b'<base85>'` next to `'icam_intrinsics': 0`. mrcal compresses the zip;
// np.load reads stored (uncompressed) entries just as well, so we write them stored and need no
// deflate, only CRC-32.
//
// Only the kMrcal method's result has such inputs: they describe mrcal's problem (the projected
// circle centre fitted to the measured centre, with the method's weights and regularisation),
// whose optimum is exactly that method's solution. kIterate and kExact fit another measurement (the
// centre of the circle's distorted image), so mrcal re-solving "their" inputs would move to a
// different, biased camera and its uncertainties would describe that one, not ours.
//
// Usage:
//   std::string model = MrcalCameraModelWithOptimizationInputs(file, result, board, options);
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/calibrate.h"
#include "circlemetry/core/camera_io.h"

namespace circlemetry {

// The building blocks, exposed for tests.
namespace npz {

// CRC-32 of zip (ISO 3309 / ITU-T V.42, reflected polynomial 0xEDB88320).
uint32_t Crc32(const std::string& bytes);

// One .npy file, format version 1.0: magic, header dict {'descr', 'fortran_order': False,
// 'shape'} padded so the data start at a multiple of 64 bytes, then `data` (C order, as `descr`
// says, e.g. "<f8", "<i4", "|b1", "<U17"). `shape` empty = a 0-d array (a scalar).
std::string NpyFile(const std::string& descr, const std::vector<size_t>& shape,
                    const std::string& data);

// A zip archive of `files` (name, contents), every entry stored (method 0) with its CRC-32 and a
// fixed timestamp (1980-01-01) so the same inputs give the same bytes. Throws
// std::invalid_argument past zip's 32-bit sizes (we write no ZIP64).
std::string StoredZip(const std::vector<std::pair<std::string, std::string>>& files);

// Python's base64.b85encode (RFC 1924 alphabet, no padding of the last group).
std::string Base85Encode(const std::string& bytes);

}  // namespace npz

// The .npz of the optimization_inputs dict of a kMrcal `result` of `board`: intrinsics,
// frames_rt_toref (the views' camera_from_board), observations_board (mrcal's W×H grid, as
// mrcal_calibration.cc maps the board, each circle with its weight; missing circles (-1, -1,
// weight -1) as mrcal's own tools write them), indices_frame_camintrinsics_camextrinsics (the
// camera at the reference), imagersizes, calibration_object_spacing (mm, so mrcal's distances are
// in mm), lensmodel, calobject_warp (result.board_warp_mm, solved, when the board warp was
// estimated; else None, a flat board), the do_optimize_* flags of `options` (fixed groups),
// do_apply_regularization as options.mrcal_regularization and do_apply_outlier_rejection as
// options.mrcal_outlier_rejection. do_optimize_extrinsics is True although there are no extrinsics:
// mrcal's uncertainty refuses inputs without it.
//
// Throws InputError when `result` is not a usable kMrcal result or the board is hexagonal (no
// mrcal grid), naming what is wrong. With mrcal_outlier_rejection on, the circles mrcal rejected
// are not marked (the result does not record them), so a re-solve rejects them again itself.
std::string MrcalOptimizationInputsNpz(const CalibrationResult& result, const BoardSpec& board,
                                       const CalibrationOptions& options);

// MrcalCameraModelString(file) with 'icam_intrinsics': 0 and the base85 optimization_inputs of
// `result` added; libmrcal's C reader (ReadMrcalCameraModel) skips the blob. `file.camera` must
// be `result.camera`: the model's intrinsics are the optimum the inputs imply.
std::string MrcalCameraModelWithOptimizationInputs(const CameraFile& file,
                                                   const CalibrationResult& result,
                                                   const BoardSpec& board,
                                                   const CalibrationOptions& options);

}  // namespace circlemetry
