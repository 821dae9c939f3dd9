#include "circlemetry/core/camera_io.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <climits>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>

#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/camera_plausibility.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/mrcal_c.h"

namespace circlemetry {
namespace {

using json = nlohmann::json;

// ---------------------------------------------------------------------------------------------
// Number formatting shared by all writers.

// The shortest decimal that reads back to the same double (std::to_chars guarantees the round
// trip; at most 17 significant digits). Negative zero keeps its sign and a decimal point, because
// JSON readers parse a bare "-0" as the integer 0.
std::string FormatDouble(double v) {
  if (!std::isfinite(v)) throw std::invalid_argument("cannot write a non-finite number");
  if (v == 0.0) return std::signbit(v) ? "-0.0" : "0";
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, res.ptr);
}

std::string FormatList(const std::vector<double>& v, const std::string& sep = ", ") {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) s += (i ? sep : "") + FormatDouble(v[i]);
  return s;
}

std::string JsonArray(const std::vector<double>& v) { return "[" + FormatList(v) + "]"; }
std::string JsonArray(const Eigen::Vector3d& v) {
  return JsonArray(std::vector<double>{v.x(), v.y(), v.z()});
}
std::string JsonArray(const Eigen::Vector2d& v) {
  return JsonArray(std::vector<double>{v.x(), v.y()});
}
std::string JsonString(const std::string& s) { return json(s).dump(); }

// Rows of a matrix, one per line, aligned under the first after `indent` columns.
std::string JsonMatrix(const Eigen::MatrixXd& m, size_t indent) {
  std::string s = "[";
  for (int r = 0; r < m.rows(); ++r) {
    std::vector<double> row(m.cols());
    for (int c = 0; c < m.cols(); ++c) row[c] = m(r, c);
    if (r) s += ",\n" + std::string(indent + 1, ' ');
    s += JsonArray(row);
  }
  return s + "]";
}

std::string JsonMatrixInline(const Eigen::MatrixXd& m) {
  std::string s = "[";
  for (int r = 0; r < m.rows(); ++r) {
    std::vector<double> row(m.cols());
    for (int c = 0; c < m.cols(); ++c) row[c] = m(r, c);
    s += (r ? ", " : "") + JsonArray(row);
  }
  return s + "]";
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Extension(const std::string& path) {
  return Lower(std::filesystem::path(path).extension().string());
}

// ---------------------------------------------------------------------------------------------
// Validation shared by the readers.

// What each codec calls the parts of a camera, for messages that name the key to fix.
struct CameraKeys {
  const char* image_size;
  const char* focal;
  const char* principal;
  const char* distortion;

  const char* Of(CameraPart part) const {
    switch (part) {
      case CameraPart::kImageSize: return image_size;
      case CameraPart::kFocalLength: return focal;
      case CameraPart::kPrincipalPoint: return principal;
      case CameraPart::kDistortion: return distortion;
    }
    return image_size;
  }
};

// Builds the Camera and refuses one no lens could have (camera_plausibility.h), turning every
// complaint into an InputError that names the file and the key.
Camera MakeCamera(const std::string& source, const CameraKeys& keys, LensModelId model,
                  int width, int height, std::vector<double> params) {
  Camera camera;
  try {
    camera = Camera(model, width, height, std::move(params));
  } catch (const std::invalid_argument& e) {
    throw InputError(source + ": " + e.what());
  }
  if (const auto bad = FindImplausibility(camera)) {
    throw InputError(source + ": key '" + keys.Of(bad->part) + "': " + bad->reason);
  }
  return camera;
}

// K must be [[fx,0,cx],[0,fy,cy],[0,0,1]]: circlemetry's models have no skew.
void CheckK(const Eigen::Matrix3d& K, const std::string& source, const std::string& key) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(K(r, c))) {
        throw InputError(source + ": key '" + key + "': element [" + std::to_string(r) + "][" +
                         std::to_string(c) + "] is not finite");
      }
  if (K(0, 1) != 0.0 || K(1, 0) != 0.0 || K(2, 0) != 0.0 || K(2, 1) != 0.0 || K(2, 2) != 1.0) {
    std::ostringstream s;
    s.precision(17);
    s << source << ": key '" << key
      << "': must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (no skew), got [[" << K(0, 0) << ", "
      << K(0, 1) << ", " << K(0, 2) << "], [" << K(1, 0) << ", " << K(1, 1) << ", " << K(1, 2)
      << "], [" << K(2, 0) << ", " << K(2, 1) << ", " << K(2, 2) << "]]";
    throw InputError(s.str());
  }
  if (!(K(0, 0) > 0.0) || !(K(1, 1) > 0.0)) {
    throw InputError(source + ": key '" + key + "': focal lengths fx, fy must be positive");
  }
}

std::vector<double> ParamsFromK(const Eigen::Matrix3d& K, const std::vector<double>& dist) {
  std::vector<double> p = {K(0, 0), K(1, 1), K(0, 2), K(1, 2)};
  p.insert(p.end(), dist.begin(), dist.end());
  return p;
}

// ---------------------------------------------------------------------------------------------
// camera.json reading: typed access with error messages that name the file and the key path.

class JsonReader {
 public:
  explicit JsonReader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void Fail(const std::string& key, const std::string& what) const {
    throw InputError(source_ + ": key '" + key + "': " + what);
  }

  const json& Require(const json& obj, const std::string& key, const std::string& path) const {
    auto it = obj.find(key);
    if (it == obj.end()) throw InputError(source_ + ": missing key '" + path + "'");
    return *it;
  }

  double Number(const json& v, const std::string& path) const {
    if (!v.is_number()) Fail(path, "expected a number, got " + Describe(v));
    const double d = v.get<double>();
    if (!std::isfinite(d)) Fail(path, "is not finite");
    return d;
  }

  int Integer(const json& v, const std::string& path) const {
    if (!v.is_number_integer()) Fail(path, "expected an integer, got " + Describe(v));
    const auto i = v.get<long long>();
    if (i < INT_MIN || i > INT_MAX) Fail(path, "integer out of range");
    return static_cast<int>(i);
  }

  std::string String(const json& v, const std::string& path) const {
    if (!v.is_string()) Fail(path, "expected a string, got " + Describe(v));
    return v.get<std::string>();
  }

  bool Bool(const json& v, const std::string& path) const {
    if (!v.is_boolean()) Fail(path, "expected true or false, got " + Describe(v));
    return v.get<bool>();
  }

  const json& Array(const json& v, const std::string& path) const {
    if (!v.is_array()) Fail(path, "expected an array, got " + Describe(v));
    return v;
  }

  const json& Object(const json& v, const std::string& path) const {
    if (!v.is_object()) Fail(path, "expected an object, got " + Describe(v));
    return v;
  }

  // An array of numbers; expected_size < 0 accepts any length.
  std::vector<double> Numbers(const json& v, const std::string& path, int expected_size = -1,
                              const std::string& size_reason = "") const {
    Array(v, path);
    if (expected_size >= 0 && static_cast<int>(v.size()) != expected_size) {
      Fail(path, "expected " + std::to_string(expected_size) + " numbers" +
                     (size_reason.empty() ? "" : " (" + size_reason + ")") + ", got " +
                     std::to_string(v.size()));
    }
    std::vector<double> out;
    for (size_t i = 0; i < v.size(); ++i) out.push_back(Number(v[i], Index(path, i)));
    return out;
  }

  Eigen::MatrixXd Matrix(const json& v, const std::string& path, int rows, int cols) const {
    Array(v, path);
    if (static_cast<int>(v.size()) != rows) {
      Fail(path, "expected " + std::to_string(rows) + " rows of " + std::to_string(cols) +
                     " numbers, got " + std::to_string(v.size()) + " rows");
    }
    Eigen::MatrixXd m(rows, cols);
    for (int r = 0; r < rows; ++r) {
      const std::string row_path = Index(path, r);
      if (!v[r].is_array() || static_cast<int>(v[r].size()) != cols) {
        Fail(row_path, "expected a row of " + std::to_string(cols) + " numbers");
      }
      for (int c = 0; c < cols; ++c) m(r, c) = Number(v[r][c], Index(row_path, c));
    }
    return m;
  }

  static std::string Index(const std::string& path, size_t i) {
    return path + "[" + std::to_string(i) + "]";
  }

  static std::string Describe(const json& v) {
    switch (v.type()) {
      case json::value_t::null: return "null";
      case json::value_t::boolean: return "a boolean";
      case json::value_t::string: return "a string";
      case json::value_t::array: return "an array";
      case json::value_t::object: return "an object";
      case json::value_t::number_float: return "a fractional number";
      default: return "a number";
    }
  }

  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

const std::set<std::string>& KnownJsonKeys() {
  static const std::set<std::string> keys = {
      "format", "image_size", "lens_model", "K", "distortion", "rms_px", "method",
      "views_used", "views_rejected", "uncertainty", "views", "provenance"};
  return keys;
}

Eigen::Vector3d Vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

void ReadUncertainty(const JsonReader& rd, const json& u, const Camera& camera,
                     CalibrationUncertainty* out) {
  const std::string base = "uncertainty";
  rd.Object(u, base);
  const int n = camera.info().num_params;
  out->ok = true;
  out->sigma_px = rd.Number(rd.Require(u, "sigma_px", base + ".sigma_px"), base + ".sigma_px");
  if (u.contains("num_residuals"))
    out->num_residuals = rd.Integer(u["num_residuals"], base + ".num_residuals");
  if (u.contains("num_free_parameters"))
    out->num_free_parameters = rd.Integer(u["num_free_parameters"], base + ".num_free_parameters");
  const std::string why = std::string(camera.info().name) + " has " + std::to_string(n) +
                          " parameters: " + camera.info().params_info;
  const std::string cov_key = base + ".intrinsics_covariance";
  out->intrinsics_covariance = rd.Matrix(rd.Require(u, "intrinsics_covariance", cov_key), cov_key,
                                         n, n);
  const std::string sd_key = base + ".intrinsics_stddev";
  out->intrinsics_stddev = rd.Numbers(rd.Require(u, "intrinsics_stddev", sd_key), sd_key, n, why);
  out->projection.clear();
  if (u.contains("projection")) {
    const std::string pkey = base + ".projection";
    const json& arr = rd.Array(u["projection"], pkey);
    for (size_t i = 0; i < arr.size(); ++i) {
      const std::string k = JsonReader::Index(pkey, i);
      const json& p = rd.Object(arr[i], k);
      ProjectionUncertainty pu;
      pu.where = rd.String(rd.Require(p, "where", k + ".where"), k + ".where");
      const auto px = rd.Numbers(rd.Require(p, "pixel", k + ".pixel"), k + ".pixel", 2);
      pu.pixel = {px[0], px[1]};
      pu.depth_mm = rd.Number(rd.Require(p, "depth_mm", k + ".depth_mm"), k + ".depth_mm");
      pu.covariance = rd.Matrix(rd.Require(p, "covariance", k + ".covariance"), k + ".covariance",
                                2, 2);
      pu.worst_direction_stddev_px =
          rd.Number(rd.Require(p, "worst_direction_stddev_px", k + ".worst_direction_stddev_px"),
                    k + ".worst_direction_stddev_px");
      pu.rms_stddev_px = rd.Number(rd.Require(p, "rms_stddev_px", k + ".rms_stddev_px"),
                                   k + ".rms_stddev_px");
      out->projection.push_back(pu);
    }
  }
}

CameraFile FromJson(const json& root, const JsonReader& rd) {
  if (!root.is_object()) {
    throw InputError(rd.source() + ": expected a JSON object with the camera keys");
  }
  const std::string format = rd.String(rd.Require(root, "format", "format"), "format");
  if (format != kCameraFormatTag) {
    rd.Fail("format", "expected \"" + std::string(kCameraFormatTag) + "\", got \"" + format + "\"");
  }

  const auto size = rd.Require(root, "image_size", "image_size");
  if (!size.is_array() || size.size() != 2) rd.Fail("image_size", "expected [width, height]");
  const int width = rd.Integer(size[0], "image_size[0]");
  const int height = rd.Integer(size[1], "image_size[1]");
  if (width <= 0 || height <= 0) rd.Fail("image_size", "width and height must be positive");

  const std::string model_name = rd.String(rd.Require(root, "lens_model", "lens_model"),
                                           "lens_model");
  LensModelId model;
  try {
    model = LensModelFromName(model_name);
  } catch (const std::invalid_argument& e) {
    rd.Fail("lens_model", e.what());
  }
  const LensModelInfo& info = GetLensModelInfo(model);

  const Eigen::Matrix3d K = rd.Matrix(rd.Require(root, "K", "K"), "K", 3, 3);
  CheckK(K, rd.source(), "K");
  const std::vector<double> dist =
      rd.Numbers(rd.Require(root, "distortion", "distortion"), "distortion", info.num_distortion,
                 std::string("lens model ") + info.name + ": " + info.params_info);

  CameraFile f;
  f.camera = MakeCamera(rd.source(), {"image_size", "K", "K", "distortion"}, model, width, height,
                        ParamsFromK(K, dist));

  if (root.contains("rms_px")) {
    f.rms_px = rd.Number(root["rms_px"], "rms_px");
    if (*f.rms_px < 0.0) rd.Fail("rms_px", "must not be negative");
  }
  if (root.contains("method")) f.method = rd.String(root["method"], "method");
  if (root.contains("views_used")) {
    f.views_used = rd.Integer(root["views_used"], "views_used");
    if (*f.views_used < 0) rd.Fail("views_used", "must not be negative");
  }
  if (root.contains("views_rejected")) {
    const json& arr = rd.Array(root["views_rejected"], "views_rejected");
    for (size_t i = 0; i < arr.size(); ++i) {
      const std::string k = JsonReader::Index("views_rejected", i);
      RejectedView rv;
      if (arr[i].is_string()) {  // a bare file name is accepted too
        rv.source = arr[i].get<std::string>();
      } else {
        const json& o = rd.Object(arr[i], k);
        rv.source = rd.String(rd.Require(o, "source", k + ".source"), k + ".source");
        if (o.contains("reason")) rv.reason = rd.String(o["reason"], k + ".reason");
      }
      f.views_rejected.push_back(rv);
    }
  }
  if (root.contains("uncertainty")) {
    ReadUncertainty(rd, root["uncertainty"], f.camera, &f.uncertainty);
  }
  if (root.contains("views")) {
    const json& arr = rd.Array(root["views"], "views");
    for (size_t i = 0; i < arr.size(); ++i) {
      const std::string k = JsonReader::Index("views", i);
      const json& o = rd.Object(arr[i], k);
      ViewRecord v;
      v.source = rd.String(rd.Require(o, "source", k + ".source"), k + ".source");
      v.used = rd.Bool(rd.Require(o, "used", k + ".used"), k + ".used");
      if (o.contains("rejection_reason"))
        v.rejection_reason = rd.String(o["rejection_reason"], k + ".rejection_reason");
      if (o.contains("rms_px")) v.rms_px = rd.Number(o["rms_px"], k + ".rms_px");
      if (o.contains("rvec")) v.rvec = Vec3(rd.Numbers(o["rvec"], k + ".rvec", 3));
      if (o.contains("tvec")) v.tvec = Vec3(rd.Numbers(o["tvec"], k + ".tvec", 3));
      f.views.push_back(v);
    }
  }
  if (root.contains("provenance")) {
    const json& o = rd.Object(root["provenance"], "provenance");
    Provenance p;
    auto opt = [&](const char* key, std::string* out) {
      if (o.contains(key)) *out = rd.String(o[key], std::string("provenance.") + key);
    };
    opt("tool", &p.tool);
    opt("version", &p.version);
    opt("date", &p.date);
    opt("command_line", &p.command_line);
    f.provenance = p;
  }

  json extra = json::object();
  for (auto it = root.begin(); it != root.end(); ++it) {
    if (!KnownJsonKeys().count(it.key())) extra[it.key()] = it.value();
  }
  if (!extra.empty()) f.extra_json = extra.dump();
  return f;
}

// Parses extra_json; throws std::invalid_argument for a bad blob (a programming error: it is
// produced by our own code or by a tool, not read from a user's file).
json ParseExtra(const std::string& extra_json) {
  if (extra_json.empty()) return json::object();
  json extra;
  try {
    extra = json::parse(extra_json);
  } catch (const json::exception& e) {
    throw std::invalid_argument(std::string("CameraFile::extra_json is not valid JSON: ") +
                                e.what());
  }
  if (!extra.is_object()) throw std::invalid_argument("CameraFile::extra_json must be an object");
  for (auto it = extra.begin(); it != extra.end(); ++it) {
    if (KnownJsonKeys().count(it.key())) {
      throw std::invalid_argument("CameraFile::extra_json repeats the standard key '" + it.key() +
                                  "'");
    }
  }
  return extra;
}

// Extra values are written by nlohmann (its doubles round-trip too), re-indented to our layout.
std::string IndentedDump(const json& v, const std::string& indent) {
  std::string s = v.dump(2);
  std::string out;
  for (char c : s) {
    out += c;
    if (c == '\n') out += indent;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// OpenCV FileStorage

// Largest side of a matrix ParseOpenCVCamera reads (camera_matrix is 3x3, distortion at most 8).
constexpr int kMaxOpenCVMatrixSide = 16;

int FileStorageFormat(const std::string& path) {
  const std::string ext = Extension(path);
  if (ext == ".xml") return cv::FileStorage::FORMAT_XML;
  return cv::FileStorage::FORMAT_YAML;
}

// OpenCV 4.6's XML reader dereferences a null pointer when the text ends inside a tag, a comment
// or an element it has not closed (later releases check). So before it sees XML, the text must be
// complete as far as that reader goes: every tag ended by its '>' (attribute values by their
// quote), every comment by "-->", and the elements balanced. Throws InputError naming `source`.
void CheckXmlComplete(const std::string& text, const std::string& source) {
  auto fail = [&](const std::string& what) {
    throw InputError(source + ": malformed OpenCV FileStorage file: XML: " + what);
  };
  std::vector<std::string> open;
  size_t i = 0;
  while ((i = text.find('<', i)) != std::string::npos) {
    if (text.compare(i, 4, "<!--") == 0) {
      const size_t end = text.find("-->", i + 4);
      if (end == std::string::npos) fail("a comment is not closed by -->");
      i = end + 3;
      continue;
    }
    size_t j = i + 1;
    for (char quote = 0; j < text.size() && (quote || text[j] != '>'); ++j) {
      if (quote && text[j] == quote) {
        quote = 0;
      } else if (!quote && (text[j] == '"' || text[j] == '\'')) {
        quote = text[j];
      }
    }
    if (j >= text.size()) fail("a tag is not closed by >");
    const std::string tag = text.substr(i + 1, j - i - 1);
    i = j + 1;
    if (tag.empty() || tag[0] == '?' || tag[0] == '!' || tag.back() == '/') continue;
    const bool closing = tag[0] == '/';
    const size_t start = closing ? 1 : 0;
    const std::string name = tag.substr(start, tag.find_first_of(" \t\r\n", start) - start);
    if (!closing) {
      open.push_back(name);
    } else if (open.empty() || open.back() != name) {
      fail("</" + name + "> does not close the element that is open");
    } else {
      open.pop_back();
    }
  }
  if (!open.empty()) fail("<" + open.back() + "> is not closed");
}

// OpenCV 4.6's YAML reader loops forever when a document ends (at a line indented less than its
// first key) and the next line starts with '-' but not with "---": it neither reads nor refuses
// that line. A document that is a mapping with its keys at column 0 never ends that way (a '-'
// at column 0 is then a key, which the reader refuses), so every document must start at column 0
// of a line of its own: not indented, not a flow collection, nothing after "---".
void CheckYamlDocuments(const std::string& text, const std::string& source) {
  bool document_start = true;
  size_t line_number = 0;
  for (size_t begin = 0; begin < text.size(); ++line_number) {
    size_t end = text.find('\n', begin);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(begin, end - begin);
    begin = end + 1;
    const size_t content = line.find_first_not_of(" \t\r");
    if (content == std::string::npos || line[content] == '#' || line[0] == '%') continue;
    auto fail = [&](const std::string& what) {
      throw InputError(source + ": malformed OpenCV FileStorage file: line " +
                       std::to_string(line_number + 1) + ": " + what);
    };
    if (line.compare(0, 3, "---") == 0) {
      const size_t rest = line.find_first_not_of(" \t\r", 3);
      if (rest != std::string::npos && line[rest] != '#') {
        fail("the document must start on the line after '---'");
      }
      document_start = true;
    } else if (document_start) {
      if (content != 0 || line[0] == '-' || line[0] == '[' || line[0] == '{') {
        fail("a document must be a block mapping with its keys at column 0");
      }
      document_start = false;
    }
  }
}

// mrcal model lifetime.
struct MrcalModelDeleter {
  void operator()(mrcal_cameramodel_t* m) const { mrcal_free_cameramodel(&m); }
};
using MrcalModelPtr = std::unique_ptr<mrcal_cameramodel_t, MrcalModelDeleter>;

}  // namespace

// -----------------------------------------------------------------------------------------------
// camera.json

Provenance MakeProvenance(const std::string& tool, const std::string& command_line) {
  Provenance p;
  p.tool = tool;
  p.version = CIRCLEMETRY_VERSION;
  p.command_line = command_line;
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  p.date = buf;
  return p;
}

CameraFile ParseCameraJson(const std::string& text, const std::string& source) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::exception& e) {  // parse_error, or out_of_range for 1e999
    throw InputError(source + ": malformed JSON: " + e.what());
  }
  return FromJson(root, JsonReader(source));
}

CameraFile ReadCameraJson(const std::string& path) {
  return ParseCameraJson(ReadTextFile(path), path);
}

std::string CameraJsonString(const CameraFile& file) {
  const Camera& cam = file.camera;
  const json extra = ParseExtra(file.extra_json);
  std::ostringstream s;
  s << "{\n";
  s << "  \"format\": " << JsonString(kCameraFormatTag) << ",\n";
  s << "  \"image_size\": [" << cam.width() << ", " << cam.height() << "],\n";
  s << "  \"lens_model\": " << JsonString(cam.info().name) << ",\n";
  s << "  \"K\": " << JsonMatrix(cam.K(), 7) << ",\n";
  s << "  \"distortion\": " << JsonArray(cam.distortion());
  if (file.rms_px) s << ",\n  \"rms_px\": " << FormatDouble(*file.rms_px);
  if (!file.method.empty()) s << ",\n  \"method\": " << JsonString(file.method);
  if (file.views_used) s << ",\n  \"views_used\": " << *file.views_used;
  if (file.rms_px || !file.method.empty() || file.views_used || !file.views_rejected.empty()) {
    s << ",\n  \"views_rejected\": [";
    for (size_t i = 0; i < file.views_rejected.size(); ++i) {
      const RejectedView& r = file.views_rejected[i];
      s << (i ? ",\n    " : "\n    ") << "{\"source\": " << JsonString(r.source)
        << ", \"reason\": " << JsonString(r.reason) << "}";
    }
    s << (file.views_rejected.empty() ? "]" : "\n  ]");
  }
  const CalibrationUncertainty& u = file.uncertainty;
  if (u.ok) {
    const int n = cam.info().num_params;
    if (u.intrinsics_covariance.rows() != n || u.intrinsics_covariance.cols() != n ||
        static_cast<int>(u.intrinsics_stddev.size()) != n) {
      throw std::invalid_argument("camera.json: uncertainty sizes do not match the " +
                                  std::string(cam.info().name) + " model's " + std::to_string(n) +
                                  " parameters");
    }
    json names = ParamNames(cam.model());
    s << ",\n  \"uncertainty\": {\n";
    s << "    \"sigma_px\": " << FormatDouble(u.sigma_px) << ",\n";
    s << "    \"num_residuals\": " << u.num_residuals << ",\n";
    s << "    \"num_free_parameters\": " << u.num_free_parameters << ",\n";
    s << "    \"parameter_names\": " << names.dump() << ",\n";
    s << "    \"intrinsics_stddev\": " << JsonArray(u.intrinsics_stddev) << ",\n";
    s << "    \"intrinsics_covariance\": " << JsonMatrix(u.intrinsics_covariance, 29);
    s << ",\n    \"projection\": [";
    for (size_t i = 0; i < u.projection.size(); ++i) {
      const ProjectionUncertainty& p = u.projection[i];
      s << (i ? "," : "") << "\n      {\"where\": " << JsonString(p.where)
        << ", \"pixel\": " << JsonArray(p.pixel) << ", \"depth_mm\": " << FormatDouble(p.depth_mm)
        << ", \"covariance\": " << JsonMatrixInline(p.covariance)
        << ", \"worst_direction_stddev_px\": " << FormatDouble(p.worst_direction_stddev_px)
        << ", \"rms_stddev_px\": " << FormatDouble(p.rms_stddev_px) << "}";
    }
    s << (u.projection.empty() ? "]" : "\n    ]") << "\n  }";
  }
  if (!file.views.empty()) {
    s << ",\n  \"views\": [";
    for (size_t i = 0; i < file.views.size(); ++i) {
      const ViewRecord& v = file.views[i];
      s << (i ? "," : "") << "\n    {\"source\": " << JsonString(v.source)
        << ", \"used\": " << (v.used ? "true" : "false")
        << ", \"rejection_reason\": " << JsonString(v.rejection_reason)
        << ", \"rms_px\": " << FormatDouble(v.rms_px) << ", \"rvec\": " << JsonArray(v.rvec)
        << ", \"tvec\": " << JsonArray(v.tvec) << "}";
    }
    s << "\n  ]";
  }
  if (file.provenance) {
    const Provenance& p = *file.provenance;
    s << ",\n  \"provenance\": {\"tool\": " << JsonString(p.tool)
      << ", \"version\": " << JsonString(p.version) << ", \"date\": " << JsonString(p.date)
      << ", \"command_line\": " << JsonString(p.command_line) << "}";
  }
  for (auto it = extra.begin(); it != extra.end(); ++it) {
    s << ",\n  " << JsonString(it.key()) << ": " << IndentedDump(it.value(), "  ");
  }
  s << "\n}\n";
  return s.str();
}

void WriteCameraJson(const std::string& path, const CameraFile& file) {
  WriteFileAtomic(path, CameraJsonString(file));
}

// -----------------------------------------------------------------------------------------------
// OpenCV FileStorage

CameraFile ReadOpenCVCamera(const std::string& path) {
  return ParseOpenCVCamera(ReadTextFile(path), path);
}

// `path` names the input in the messages (a file name, or the caller's `source`).
CameraFile ParseOpenCVCamera(const std::string& text, const std::string& path) {
  // cv::FileStorage reads its memory buffer as a C string and tells XML by this signature.
  if (text.find('\0') != std::string::npos) {
    throw InputError(path + ": not a text file (it contains a NUL byte)");
  }
  const size_t bom = text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
  if (text.compare(bom, 5, "<?xml") == 0) CheckXmlComplete(text, path);
  if (text.compare(bom, 5, "%YAML") == 0) CheckYamlDocuments(text.substr(bom), path);
  cv::FileStorage fs;
  try {
    fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
  } catch (const cv::Exception& e) {
    throw InputError(path + ": malformed OpenCV FileStorage file: " + e.err);
  } catch (const std::exception& e) {  // OpenCV's YAML reader can throw std::length_error too
    throw InputError(path + ": malformed OpenCV FileStorage file (" + e.what() + ")");
  }
  if (!fs.isOpened()) throw InputError(path + ": not an OpenCV FileStorage (YAML/XML) file");
  if (!fs.root().isMap()) throw InputError(path + ": expected a mapping of camera keys");

  auto fail = [&](const std::string& key, const std::string& what) {
    throw InputError(path + ": key '" + key + "': " + what);
  };
  auto require = [&](const char* key) {
    cv::FileNode n = fs[key];
    if (n.empty() || n.isNone()) {
      throw InputError(path + ": missing key '" + std::string(key) + "'");
    }
    return n;
  };
  auto read_int = [&](const char* key) {
    cv::FileNode n = require(key);
    if (!n.isInt()) fail(key, "expected an integer");
    return static_cast<int>(n);
  };
  auto read_matrix = [&](const char* key, cv::FileNode n, bool allow_empty) {
    // OpenCV allocates rows x cols before it reads the data, so a file announcing a huge matrix
    // would take gigabytes: check the size first (ours are 3x3 and at most 8 coefficients).
    if (!n.isMap() || !n["rows"].isInt() || !n["cols"].isInt()) {
      fail(key, "expected an !!opencv-matrix (rows, cols, dt, data)");
    }
    const int rows = static_cast<int>(n["rows"]), cols = static_cast<int>(n["cols"]);
    if (rows < 0 || cols < 0 || rows > kMaxOpenCVMatrixSide || cols > kMaxOpenCVMatrixSide) {
      fail(key, "rows and cols must be in 0.." + std::to_string(kMaxOpenCVMatrixSide) + ", got " +
                    std::to_string(rows) + "x" + std::to_string(cols));
    }
    cv::Mat m;
    try {
      n >> m;
    } catch (const cv::Exception& e) {
      fail(key, "expected an !!opencv-matrix: " + e.err);
    }
    if (m.empty() && !allow_empty) fail(key, "expected an !!opencv-matrix (rows, cols, dt, data)");
    if (m.channels() != 1) fail(key, "expected a single-channel matrix");
    cv::Mat d;
    m.convertTo(d, CV_64F);
    for (int r = 0; r < d.rows; ++r)
      for (int c = 0; c < d.cols; ++c)
        if (!std::isfinite(d.at<double>(r, c))) fail(key, "contains a non-finite value");
    return d;
  };

  CameraFile f;
  const int width = read_int("image_width");
  const int height = read_int("image_height");
  const cv::Mat Kcv = read_matrix("camera_matrix", require("camera_matrix"), false);
  if (Kcv.rows != 3 || Kcv.cols != 3) {
    fail("camera_matrix", "expected 3x3, got " + std::to_string(Kcv.rows) + "x" +
                              std::to_string(Kcv.cols));
  }
  Eigen::Matrix3d K;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K(r, c) = Kcv.at<double>(r, c);
  CheckK(K, path, "camera_matrix");

  std::vector<double> dist;
  cv::FileNode dn = fs["distortion_coefficients"];
  if (!dn.empty() && !dn.isNone()) {
    const cv::Mat D = read_matrix("distortion_coefficients", dn, true);
    if (!D.empty() && D.rows != 1 && D.cols != 1) {
      fail("distortion_coefficients", "expected a 1xN or Nx1 matrix");
    }
    for (int i = 0; i < static_cast<int>(D.total()); ++i) dist.push_back(D.at<double>(i));
  }

  std::optional<LensModelId> model;
  cv::FileNode mn = fs["lens_model"];
  if (!mn.empty() && !mn.isNone()) {
    if (!mn.isString()) fail("lens_model", "expected a string");
    try {
      model = LensModelFromName(static_cast<std::string>(mn));
    } catch (const std::invalid_argument& e) {
      fail("lens_model", e.what());
    }
  }
  const int n = static_cast<int>(dist.size());
  if (!model) {
    if (n == 0) {
      model = LensModelId::kPinhole;
    } else if (n == 4 || n == 5) {
      model = LensModelId::kOpenCV5;
    } else if (n == 8) {
      model = LensModelId::kOpenCV8;
    } else {
      fail("distortion_coefficients",
           std::to_string(n) + " coefficients are not supported (4 or 5: opencv5, 8: opencv8; "
                               "OpenCV's 12/14-coefficient thin-prism/tilt models are not)");
    }
  }
  const LensModelInfo& info = GetLensModelInfo(*model);
  if (*model == LensModelId::kPinhole) {
    if (std::any_of(dist.begin(), dist.end(), [](double d) { return d != 0.0; })) {
      fail("distortion_coefficients", "lens_model pinhole needs zero distortion");
    }
    dist.clear();
  } else if (*model == LensModelId::kOpenCV5 && n == 4) {
    dist.push_back(0.0);  // k3 = 0
  } else if (n != info.num_distortion) {
    fail("distortion_coefficients", "lens model " + std::string(info.name) + " needs " +
                                        std::to_string(info.num_distortion) + " coefficients (" +
                                        info.params_info + "), got " + std::to_string(n));
  }
  f.camera = MakeCamera(path,
                        {"image_width", "camera_matrix", "camera_matrix", "distortion_coefficients"},
                        *model, width, height, ParamsFromK(K, dist));

  cv::FileNode rms = fs["avg_reprojection_error"];
  if (!rms.empty() && !rms.isNone()) {
    if (!rms.isReal() && !rms.isInt()) fail("avg_reprojection_error", "expected a number");
    const double v = static_cast<double>(rms);
    if (!std::isfinite(v) || v < 0) fail("avg_reprojection_error", "must be finite, >= 0");
    f.rms_px = v;
  }
  return f;
}

// Written by hand in exactly the layout cv::FileStorage produces, because cv::FileStorage writes
// -0.0 as "0." (every other double it writes as "%.16e", which is lossless).
std::string OpenCVCameraString(const CameraFile& file, bool xml) {
  const Camera& cam = file.camera;
  auto number = [](double v) {
    if (!std::isfinite(v)) throw std::invalid_argument("cannot write a non-finite number");
    char buf[40];
    std::snprintf(buf, sizeof(buf), "%.16e", v);
    return std::string(buf);
  };
  std::ostringstream s;
  auto scalar = [&](const std::string& key, const std::string& value) {
    if (xml) {
      s << '<' << key << '>' << value << "</" << key << ">\n";
    } else {
      s << key << ": " << value << '\n';
    }
  };
  auto matrix = [&](const std::string& key, const std::vector<double>& data, int rows, int cols) {
    std::string values;
    for (size_t i = 0; i < data.size(); ++i) {
      if (xml) {
        values += (i % 4 == 0 ? "\n    " : " ") + number(data[i]);
      } else {
        values += (i ? (i % 4 == 0 ? ",\n       " : ", ") : "") + number(data[i]);
      }
    }
    if (xml) {
      s << '<' << key << " type_id=\"opencv-matrix\">\n  <rows>" << rows << "</rows>\n  <cols>"
        << cols << "</cols>\n  <dt>d</dt>\n  <data>" << values << "</data></" << key << ">\n";
    } else {
      s << key << ": !!opencv-matrix\n   rows: " << rows << "\n   cols: " << cols
        << "\n   dt: d\n   data: [ " << values << " ]\n";
    }
  };

  s << (xml ? "<?xml version=\"1.0\"?>\n<opencv_storage>\n" : "%YAML:1.0\n---\n");
  if (file.provenance && !file.provenance->date.empty()) {
    scalar("calibration_time", "\"" + file.provenance->date + "\"");
  }
  scalar("image_width", std::to_string(cam.width()));
  scalar("image_height", std::to_string(cam.height()));
  const Eigen::Matrix3d K = cam.K();
  std::vector<double> k;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k.push_back(K(r, c));
  matrix("camera_matrix", k, 3, 3);
  // Like OpenCV's calibration sample: an Nx1 matrix; a pinhole camera gets five zeros (and our
  // lens_model key says it is pinhole).
  std::vector<double> dist = cam.distortion();
  if (dist.empty()) dist.assign(5, 0.0);
  matrix("distortion_coefficients", dist, static_cast<int>(dist.size()), 1);
  if (file.rms_px) scalar("avg_reprojection_error", number(*file.rms_px));
  scalar("lens_model", cam.info().name);
  if (xml) s << "</opencv_storage>\n";
  return s.str();
}

void WriteOpenCVCamera(const std::string& path, const CameraFile& file) {
  WriteFileAtomic(path,
                  OpenCVCameraString(file, FileStorageFormat(path) == cv::FileStorage::FORMAT_XML));
}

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
    throw InputError(source + ": libmrcal cannot parse this .cameramodel (its reason is printed "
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
    case MRCAL_LENSMODEL_PINHOLE: model = LensModelId::kPinhole; break;
    case MRCAL_LENSMODEL_OPENCV4:
    case MRCAL_LENSMODEL_OPENCV5: model = LensModelId::kOpenCV5; break;
    case MRCAL_LENSMODEL_OPENCV8: model = LensModelId::kOpenCV8; break;
    default: {
      std::string supported;
      for (const auto& i : AllLensModels()) supported += std::string(i.mrcal_name) + ", ";
      throw InputError(source + ": lens model " + mrcal_name + " is not supported (supported: " +
                       supported + "LENSMODEL_OPENCV4)");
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
                        static_cast<int>(m->imagersize[0]),
                        static_cast<int>(m->imagersize[1]), std::move(params));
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

// -----------------------------------------------------------------------------------------------
// Dispatch

namespace {
enum class CameraFormat { kJson, kOpenCV, kMrcal };

CameraFormat FormatFromPath(const std::string& path) {
  const std::string ext = Extension(path);
  if (ext == ".json") return CameraFormat::kJson;
  if (ext == ".yml" || ext == ".yaml" || ext == ".xml") return CameraFormat::kOpenCV;
  if (ext == ".cameramodel") return CameraFormat::kMrcal;
  throw InputError(path + ": unknown camera file type '" + ext +
                   "' (expected .json, .yml, .yaml, .xml or .cameramodel)");
}
}  // namespace

// The exports (camera_exports.h) read back too: COLMAP's .txt, and ROS camera_info and Kalibr
// camchain YAML told from OpenCV's by their keys.
CameraFile ReadCameraAny(const std::string& path) { return ReadCameraFile(path); }

void WriteCameraAny(const std::string& path, const CameraFile& file) {
  switch (FormatFromPath(path)) {
    case CameraFormat::kJson: return WriteCameraJson(path, file);
    case CameraFormat::kOpenCV: return WriteOpenCVCamera(path, file);
    case CameraFormat::kMrcal: return WriteMrcalCameraModel(path, file);
  }
}

Camera ReadCamera(const std::string& path) { return ReadCameraAny(path).camera; }

}  // namespace circlemetry
