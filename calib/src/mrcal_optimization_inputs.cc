// mrcal's optimization_inputs blob (mrcal_optimization_inputs.h): .npy v1.0 arrays in a stored
// zip, base85-encoded. Written here rather than through Python so calib_circles stays a
// self-contained C++ tool; the format is python3-mrcal 2.2's (docs/calibration.md#mrcal-interop).
#include "circlemetry/calib/mrcal_optimization_inputs.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <stdexcept>

#include "circlemetry/core/errors.h"

namespace circlemetry {
namespace npz {
namespace {

// Little-endian writers: numpy's '<' dtypes and zip's fields are little-endian whatever the host.
void PutLE(std::string* out, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
void PutU16(std::string* out, uint64_t v) { PutLE(out, v, 2); }
void PutU32(std::string* out, uint64_t v) { PutLE(out, v, 4); }

std::array<uint32_t, 256> MakeCrcTable() {
  std::array<uint32_t, 256> table{};
  for (uint32_t n = 0; n < 256; ++n) {
    uint32_t c = n;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    table[n] = c;
  }
  return table;
}

}  // namespace

uint32_t Crc32(const std::string& bytes) {
  static const std::array<uint32_t, 256> table = MakeCrcTable();
  uint32_t c = 0xFFFFFFFFu;
  for (unsigned char b : bytes) c = table[(c ^ b) & 0xff] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

std::string NpyFile(const std::string& descr, const std::vector<size_t>& shape,
                    const std::string& data) {
  std::string shape_text = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    shape_text += (i ? ", " : "") + std::to_string(shape[i]);
  }
  if (shape.size() == 1) shape_text += ",";  // Python's one-element tuple
  shape_text += ")";
  std::string header =
      "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape_text + ", }";
  // Magic (6) + version (2) + header length (2) + header, padded with spaces and ended by '\n'
  // so the data are 64-byte aligned, as numpy writes it.
  const size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  if (header.size() > 0xffff) throw std::invalid_argument("npy header too long for format 1.0");
  std::string out("\x93NUMPY\x01\x00", 8);
  PutU16(&out, header.size());
  out += header;
  out += data;
  return out;
}

std::string StoredZip(const std::vector<std::pair<std::string, std::string>>& files) {
  // DOS date 1980-01-01 (year 0, month 1, day 1), time 00:00: a fixed stamp keeps output stable.
  constexpr uint32_t kDosDate = (1 << 5) | 1, kDosTime = 0;
  constexpr uint64_t kMax32 = 0xFFFFFFFFull;
  if (files.size() >= 0xffff) throw std::invalid_argument("zip: too many entries without ZIP64");
  std::string out, central;
  for (const auto& file : files) {
    // Not a structured binding: C++17 lambdas cannot capture one (clang refuses).
    const std::string& name = file.first;
    const std::string& contents = file.second;
    if (contents.size() >= kMax32 || out.size() + contents.size() + 30 + name.size() >= kMax32) {
      throw std::invalid_argument("zip: entry '" + name + "' exceeds 4 GiB (ZIP64 not written)");
    }
    const uint32_t crc = Crc32(contents);
    const uint64_t offset = out.size();
    auto common = [&](std::string* s) {  // version needed .. name length, shared by both headers
      PutU16(s, 20);                     // version needed: 2.0
      PutU16(s, 0);                      // flags
      PutU16(s, 0);                      // method: stored
      PutU16(s, kDosTime);
      PutU16(s, kDosDate);
      PutU32(s, crc);
      PutU32(s, contents.size());  // compressed size
      PutU32(s, contents.size());  // uncompressed size
      PutU16(s, name.size());
      PutU16(s, 0);  // extra field length
    };
    PutU32(&out, 0x04034b50);  // local file header
    common(&out);
    out += name;
    out += contents;

    PutU32(&central, 0x02014b50);  // central directory entry
    PutU16(&central, 20);          // version made by (MS-DOS attributes)
    common(&central);
    PutU16(&central, 0);  // comment length
    PutU16(&central, 0);  // disk number
    PutU16(&central, 0);  // internal attributes
    PutU32(&central, 0);  // external attributes
    PutU32(&central, offset);
    central += name;
  }
  const uint64_t central_offset = out.size();
  if (central_offset + central.size() + 22 >= kMax32) {
    throw std::invalid_argument("zip: archive exceeds 4 GiB (ZIP64 not written)");
  }
  out += central;
  PutU32(&out, 0x06054b50);  // end of central directory
  PutU16(&out, 0);
  PutU16(&out, 0);
  PutU16(&out, files.size());
  PutU16(&out, files.size());
  PutU32(&out, central.size());
  PutU32(&out, central_offset);
  PutU16(&out, 0);  // comment length
  return out;
}

std::string Base85Encode(const std::string& bytes) {
  static const char kAlphabet[] =
      "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz!#$%&()*+-;<=>?@^_`{|}~";
  std::string out;
  out.reserve((bytes.size() + 3) / 4 * 5);
  for (size_t i = 0; i < bytes.size(); i += 4) {
    const size_t n = std::min<size_t>(4, bytes.size() - i);
    uint32_t v = 0;
    for (size_t k = 0; k < 4; ++k) {  // big-endian groups, the last one padded with zeros
      v = (v << 8) | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    }
    char group[5];
    for (int k = 4; k >= 0; --k) {
      group[k] = kAlphabet[v % 85];
      v /= 85;
    }
    out.append(group, n + 1);  // n bytes need n + 1 digits; b85decode restores the rest
  }
  return out;
}

}  // namespace npz

namespace {

std::string Doubles(const std::vector<double>& v) {
  std::string out;
  out.reserve(8 * v.size());
  for (double d : v) {
    uint64_t bits;
    std::memcpy(&bits, &d, sizeof bits);
    npz::PutLE(&out, bits, 8);
  }
  return out;
}

std::string Int32s(const std::vector<int32_t>& v) {
  std::string out;
  for (int32_t i : v) npz::PutLE(&out, static_cast<uint32_t>(i), 4);
  return out;
}

// numpy's 0-d arrays for the dict's Python scalars, and '' for None (mrcal's convention: np.save
// without pickling cannot store None).
std::string Bool(bool b) { return npz::NpyFile("|b1", {}, std::string(1, b ? '\1' : '\0')); }
std::string Double(double d) { return npz::NpyFile("<f8", {}, Doubles({d})); }
std::string Unicode(const std::string& ascii) {
  // '<U n' is UTF-32LE; '' is stored as numpy does, one NUL character.
  const size_t n = std::max<size_t>(1, ascii.size());
  std::string data;
  for (size_t i = 0; i < n; ++i) {
    npz::PutLE(&data, i < ascii.size() ? static_cast<unsigned char>(ascii[i]) : 0u, 4);
  }
  return npz::NpyFile("<U" + std::to_string(n), {}, data);
}
std::string None() { return Unicode(""); }

bool Has(const std::vector<ParamGroup>& groups, ParamGroup g) {
  return std::find(groups.begin(), groups.end(), g) != groups.end();
}

}  // namespace

std::string MrcalOptimizationInputsNpz(const CalibrationResult& result, const BoardSpec& board,
                                       const CalibrationOptions& options) {
  const std::string what = "mrcal optimization_inputs: ";
  if (result.method != CalibrationMethod::kMrcal) {
    throw InputError(what + "the calibration's method is " + ToString(result.method) +
                     "; only the mrcal method solves mrcal's problem, so only its result has "
                     "mrcal optimization inputs");
  }
  if (result.status == CalibrationStatus::kFailed) {
    throw InputError(what + "the mrcal calibration failed (" + result.message + ")");
  }
  if (board.pattern == BoardPattern::kHexagonalCircles) {
    throw InputError(what + "a " + ToString(board.pattern) + " board is no mrcal grid");
  }
  const Camera& camera = result.camera;
  const LensModelInfo& info = camera.info();
  if (static_cast<int>(camera.params().size()) != info.num_params) {
    throw InputError(what + "the calibration has no camera");
  }

  // The board on mrcal's single-spacing grid, exactly as mrcal_calibration.cc builds it.
  const bool asymmetric = board.pattern == BoardPattern::kAsymmetricCircles;
  const size_t W = asymmetric ? 2 * board.cols : board.cols;
  const size_t H = board.rows;
  std::vector<double> frames, observations;
  std::vector<int32_t> indices;
  int32_t frame = 0;
  for (const ViewResult& view : result.views) {
    if (!view.used) continue;
    for (int k = 0; k < 3; ++k) frames.push_back(view.rvec[k]);
    for (int k = 0; k < 3; ++k) frames.push_back(view.tvec[k]);
    const size_t first = observations.size();
    // Missing points as mrcal's own tools write them: (-1, -1) with weight -1 ("ignore").
    observations.resize(first + 3 * W * H, -1.0);
    for (const CircleResidual& c : view.circles) {
      if (c.index < 0 || c.index >= board.NumCircles()) {
        throw InputError(what + "view '" + view.source + "' has circle " + std::to_string(c.index) +
                         ", which the board does not have");
      }
      const size_t i = c.index / board.cols, j = c.index % board.cols;
      const size_t col = asymmetric ? 2 * j + i % 2 : j;
      double* p = &observations[first + 3 * (i * W + col)];
      p[0] = c.observed_px.x();
      p[1] = c.observed_px.y();
      p[2] = c.weight;
    }
    indices.insert(indices.end(), {frame++, 0, -1});  // the one camera sits at the reference
  }
  if (frame == 0) throw InputError(what + "the calibration used no view");

  const bool fix_core = Has(options.fixed_groups, ParamGroup::kFocal) ||
                        Has(options.fixed_groups, ParamGroup::kPrincipalPoint);
  const bool fix_distortion = Has(options.fixed_groups, ParamGroup::kDistortion);
  const size_t F = frame;
  const std::vector<double> warp = {result.board_warp_mm.x(), result.board_warp_mm.y()};
  const std::vector<std::pair<std::string, std::string>> entries = {
      {"intrinsics", npz::NpyFile("<f8", {1, camera.params().size()}, Doubles(camera.params()))},
      {"extrinsics_rt_fromref", npz::NpyFile("<f8", {0, 6}, "")},
      {"frames_rt_toref", npz::NpyFile("<f8", {F, 6}, Doubles(frames))},
      {"points", None()},
      {"observations_board", npz::NpyFile("<f8", {F, H, W, 3}, Doubles(observations))},
      {"indices_frame_camintrinsics_camextrinsics", npz::NpyFile("<i4", {F, 3}, Int32s(indices))},
      {"observations_point", None()},
      {"indices_point_camintrinsics_camextrinsics", None()},
      {"lensmodel", Unicode(info.mrcal_name)},
      {"imagersizes", npz::NpyFile("<i4", {1, 2}, Int32s({camera.width(), camera.height()}))},
      // The mrcal method passes the warp to libmrcal as its calobject_warp (x2, y2), so the
      // fitted values are mrcal's own; without the option the board is flat and mrcal has None.
      {"calobject_warp",
       result.board_warp_estimated ? npz::NpyFile("<f8", {2}, Doubles(warp)) : None()},
      {"do_optimize_intrinsics_core", Bool(!fix_core)},
      {"do_optimize_intrinsics_distortions", Bool(!fix_distortion)},
      {"do_optimize_extrinsics", Bool(true)},
      {"do_optimize_frames", Bool(true)},
      {"do_optimize_calobject_warp", Bool(result.board_warp_estimated)},
      {"calibration_object_spacing", Double(board.spacing_mm)},
      {"do_apply_outlier_rejection", Bool(options.mrcal_outlier_rejection)},
      {"do_apply_regularization", Bool(options.mrcal_regularization)},
      {"verbose", Bool(false)},
  };
  std::vector<std::pair<std::string, std::string>> files;
  for (const auto& [key, npy] : entries) files.emplace_back(key + ".npy", npy);
  return npz::StoredZip(files);
}

std::string MrcalCameraModelWithOptimizationInputs(const CameraFile& file,
                                                   const CalibrationResult& result,
                                                   const BoardSpec& board,
                                                   const CalibrationOptions& options) {
  if (file.camera.params() != result.camera.params()) {
    throw InputError(
        "mrcal optimization_inputs: the camera file's intrinsics are not the "
        "calibration's, so the inputs would not describe its optimum");
  }
  const std::string blob = npz::Base85Encode(MrcalOptimizationInputsNpz(result, board, options));
  std::string model = MrcalCameraModelString(file);
  const size_t end = model.rfind('}');
  if (end == std::string::npos) throw std::logic_error("MrcalCameraModelString wrote no dict");
  // base85's alphabet has neither quote nor backslash, so the blob is a bytes literal as it is.
  const std::string entries =
      "\n    'icam_intrinsics': 0,\n\n"
      "    # mrcal.optimize()'s arguments at this optimum (mrcal's own format: a numpy .npz,\n"
      "    # base85-encoded), for mrcal-show-residuals and mrcal-show-projection-uncertainty.\n"
      "    # New intrinsics invalidate them.\n"
      "    'optimization_inputs': b'" +
      blob + "',\n";
  model.insert(end, entries);
  return model;
}

}  // namespace circlemetry
