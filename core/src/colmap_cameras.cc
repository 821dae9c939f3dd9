// COLMAP cameras.txt (camera_exports.h). COLMAP's pixel convention puts the image's top-left
// corner at (0, 0), ours the centre of the top-left pixel: its cx, cy are ours + 0.5.
#include <charconv>
#include <cmath>
#include <cstdint>
#include <map>
#include <sstream>

#include "camera_exports_internal.h"
#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry {
namespace {

// COLMAP's camera_t is a uint32 whose largest value means "invalid".
constexpr long long kMaxColmapCameraId = 4294967294LL;
constexpr double kHalfPixel = 0.5;

// The COLMAP models that are special cases of ours, with COLMAP's parameter names.
struct ColmapModel {
  const char* name;
  const char* params_info;
};
constexpr ColmapModel kReadable[] = {
    {"SIMPLE_PINHOLE", "f, cx, cy"},
    {"PINHOLE", "fx, fy, cx, cy"},
    {"SIMPLE_RADIAL", "f, cx, cy, k"},
    {"RADIAL", "f, cx, cy, k1, k2"},
    {"OPENCV", "fx, fy, cx, cy, k1, k2, p1, p2"},
    {"FULL_OPENCV", "fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6"},
};

int CountOf(const char* params_info) {
  int n = 1;
  for (const char* c = params_info; *c; ++c) n += *c == ',';
  return n;
}

struct Line {
  int number = 0;  // 1-based
  long long id = 0;
  std::string model;
  long long width = 0, height = 0;
  std::vector<double> params;
};

std::vector<std::string> Tokens(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream s(line);
  std::string t;
  while (s >> t) out.push_back(t);
  return out;
}

bool ParseInteger(const std::string& s, long long* v) {
  const auto res = std::from_chars(s.data(), s.data() + s.size(), *v);
  return res.ec == std::errc() && res.ptr == s.data() + s.size();
}

bool ParseNumber(const std::string& s, double* v) {
  const auto res = std::from_chars(s.data(), s.data() + s.size(), *v);
  return res.ec == std::errc() && res.ptr == s.data() + s.size() && std::isfinite(*v);
}

std::string IdList(const std::vector<Line>& lines) {
  std::string s;
  for (size_t i = 0; i < lines.size() && i < 10; ++i) {
    s += (i ? ", " : "") + std::to_string(lines[i].id);
  }
  if (lines.size() > 10) s += ", ...";
  return s;
}

}  // namespace

std::string ColmapCamerasString(const CameraFile& file, long long camera_id) {
  if (camera_id < 0 || camera_id > kMaxColmapCameraId) {
    throw InputError("COLMAP camera id " + std::to_string(camera_id) + " is outside 0.." +
                     std::to_string(kMaxColmapCameraId));
  }
  const Camera& cam = file.camera;
  const std::vector<double> d = cam.distortion();
  std::string model;
  std::vector<double> params = {cam.fx(), cam.fy(), cam.cx() + kHalfPixel, cam.cy() + kHalfPixel};
  switch (cam.model()) {
    case LensModelId::kPinhole:
      model = "PINHOLE";
      break;
    case LensModelId::kOpenCV5:
      // OPENCV stops at p2; FULL_OPENCV with k4 = k5 = k6 = 0 is opencv5 exactly.
      model = d[4] == 0.0 ? "OPENCV" : "FULL_OPENCV";
      break;
    case LensModelId::kOpenCV8:
      model = "FULL_OPENCV";
      break;
  }
  if (model.empty()) {
    throw InputError(std::string("lens model ") + cam.info().name +
                     " has no COLMAP camera model that reproduces it exactly");
  }
  std::vector<double> dist = exports::PaddedDistortion(cam, 8);
  dist.resize(model == "OPENCV" ? 4 : 8);  // OPENCV: k3 is 0 (the switch above)
  if (model != "PINHOLE") params.insert(params.end(), dist.begin(), dist.end());

  std::ostringstream s;
  s << exports::CommentHeader(file, "COLMAP cameras.txt");
  s << "# The principal point is in COLMAP's convention (the centre of the top-left pixel is\n"
       "# (0.5, 0.5)): circlemetry's (OpenCV's) cx, cy + 0.5.\n";
  s << "# Camera list with one line of data per camera:\n";
  s << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n";
  s << "# Number of cameras: 1\n";
  s << camera_id << ' ' << model << ' ' << cam.width() << ' ' << cam.height();
  for (double p : params) s << ' ' << exports::ShortestDouble(p);
  s << '\n';
  return s.str();
}

void WriteColmapCameras(const std::string& path, const CameraFile& file, long long camera_id) {
  WriteFileAtomic(path, ColmapCamerasString(file, camera_id));
}

CameraFile ParseColmapCameras(const std::string& text, const std::string& source,
                              const std::string& select) {
  if (text.find('\0') != std::string::npos) {
    throw InputError(source + ": not a text file (it contains a NUL byte)");
  }
  std::vector<Line> lines;
  std::map<long long, int> seen;  // id -> line number
  std::istringstream in(text);
  std::string raw;
  for (int number = 1; std::getline(in, raw); ++number) {
    const std::vector<std::string> t = Tokens(raw);
    if (t.empty() || t[0][0] == '#') continue;
    const std::string at = source + ": line " + std::to_string(number);
    if (t.size() < 4) {
      throw InputError(at + ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS..., got " +
                       std::to_string(t.size()) + " fields");
    }
    Line l;
    l.number = number;
    if (!ParseInteger(t[0], &l.id) || l.id < 0 || l.id > kMaxColmapCameraId) {
      throw InputError(at + ": CAMERA_ID '" + t[0] + "' is not an integer in 0.." +
                       std::to_string(kMaxColmapCameraId));
    }
    if (const auto it = seen.find(l.id); it != seen.end()) {
      throw InputError(at + ": CAMERA_ID " + t[0] + " repeats line " + std::to_string(it->second));
    }
    seen[l.id] = number;
    l.model = t[1];
    if (!ParseInteger(t[2], &l.width) || !ParseInteger(t[3], &l.height) || l.width <= 0 ||
        l.height <= 0 || l.width > INT32_MAX || l.height > INT32_MAX) {
      throw InputError(at + ": WIDTH HEIGHT '" + t[2] + " " + t[3] + "' must be positive integers");
    }
    for (size_t i = 4; i < t.size(); ++i) {
      double v;
      if (!ParseNumber(t[i], &v)) {
        throw InputError(at + ": parameter " + std::to_string(i - 3) + " '" + t[i] +
                         "' is not a finite number");
      }
      l.params.push_back(v);
    }
    lines.push_back(std::move(l));
  }
  if (lines.empty()) {
    throw InputError(source + ": no camera line (CAMERA_ID MODEL WIDTH HEIGHT PARAMS...)");
  }

  const Line* chosen = nullptr;
  if (select.empty()) {
    if (lines.size() > 1) {
      throw InputError(source + ": holds " + std::to_string(lines.size()) + " cameras (CAMERA_ID " +
                       IdList(lines) + "); select one by its CAMERA_ID");
    }
    chosen = &lines[0];
  } else {
    long long id;
    if (!ParseInteger(select, &id)) {
      throw InputError(source + ": '" + select + "' is not a COLMAP CAMERA_ID (an integer)");
    }
    for (const Line& l : lines)
      if (l.id == id) chosen = &l;
    if (!chosen) {
      throw InputError(source + ": no camera with CAMERA_ID " + select + " (the file has " +
                       IdList(lines) + ")");
    }
  }
  const Line& l = *chosen;
  const std::string at = source + ": line " + std::to_string(l.number);

  const ColmapModel* model = nullptr;
  for (const ColmapModel& m : kReadable)
    if (l.model == m.name) model = &m;
  if (!model) {
    std::string readable;
    for (const ColmapModel& m : kReadable)
      readable += std::string(readable.empty() ? "" : ", ") + m.name;
    throw InputError(at + ": COLMAP camera model " + l.model +
                     " is not supported: it has no exact equivalent among circlemetry's lens "
                     "models (readable: " +
                     readable + ")");
  }
  const int n = CountOf(model->params_info);
  if (static_cast<int>(l.params.size()) != n) {
    throw InputError(at + ": " + l.model + " needs " + std::to_string(n) + " parameters (" +
                     model->params_info + "), got " + std::to_string(l.params.size()));
  }
  const std::vector<double>& p = l.params;
  const std::string name = l.model;
  const bool one_focal = name == "SIMPLE_PINHOLE" || name == "SIMPLE_RADIAL" || name == "RADIAL";
  const double fx = p[0];
  const double fy = one_focal ? p[0] : p[1];
  const size_t c = one_focal ? 1 : 2;  // index of cx
  std::vector<double> dist(p.begin() + c + 2, p.end());
  const std::string where = "line " + std::to_string(l.number) + " (" + name + ")";
  CameraFile f;
  f.camera = exports::MakeCamera(source,
                                 {where + ": WIDTH HEIGHT", where + ": focal length",
                                  where + ": principal point", where + ": distortion"},
                                 static_cast<int>(l.width), static_cast<int>(l.height), fx, fy,
                                 p[c] - kHalfPixel, p[c + 1] - kHalfPixel, dist);
  return f;
}

CameraFile ReadColmapCameras(const std::string& path, const std::string& select) {
  return ParseColmapCameras(ReadTextFile(path), path, select);
}

}  // namespace circlemetry
