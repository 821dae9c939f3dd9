// camera.json: circlemetry's own camera file (docs/design.md, "Camera files").
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "camera_codec.h"
#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"

namespace circlemetry {
using namespace camera_codec;
namespace {

using json = nlohmann::json;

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
      case json::value_t::null:
        return "null";
      case json::value_t::boolean:
        return "a boolean";
      case json::value_t::string:
        return "a string";
      case json::value_t::array:
        return "an array";
      case json::value_t::object:
        return "an object";
      case json::value_t::number_float:
        return "a fractional number";
      default:
        return "a number";
    }
  }

  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

const std::set<std::string>& KnownJsonKeys() {
  static const std::set<std::string> keys = {
      "format", "image_size", "lens_model",     "K",           "distortion", "rms_px",
      "method", "views_used", "views_rejected", "uncertainty", "views",      "provenance"};
  return keys;
}

Eigen::Vector3d Vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

void ReadUncertainty(const JsonReader& rd, const json& u, const Camera& camera,
                     CalibrationUncertainty* out) {
  const std::string base = "uncertainty";
  rd.Object(u, base);
  const int n = camera.info().num_params;
  out->status = CalibrationUncertaintyStatus::kOk;
  out->sigma_px = rd.Number(rd.Require(u, "sigma_px", base + ".sigma_px"), base + ".sigma_px");
  if (u.contains("num_residuals"))
    out->num_residuals = rd.Integer(u["num_residuals"], base + ".num_residuals");
  if (u.contains("num_free_parameters"))
    out->num_free_parameters = rd.Integer(u["num_free_parameters"], base + ".num_free_parameters");
  const std::string why = std::string(camera.info().name) + " has " + std::to_string(n) +
                          " parameters: " + camera.info().params_info;
  const std::string cov_key = base + ".intrinsics_covariance";
  out->intrinsics_covariance =
      rd.Matrix(rd.Require(u, "intrinsics_covariance", cov_key), cov_key, n, n);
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
      pu.covariance =
          rd.Matrix(rd.Require(p, "covariance", k + ".covariance"), k + ".covariance", 2, 2);
      pu.worst_direction_stddev_px =
          rd.Number(rd.Require(p, "worst_direction_stddev_px", k + ".worst_direction_stddev_px"),
                    k + ".worst_direction_stddev_px");
      pu.rms_stddev_px =
          rd.Number(rd.Require(p, "rms_stddev_px", k + ".rms_stddev_px"), k + ".rms_stddev_px");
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

  const std::string model_name =
      rd.String(rd.Require(root, "lens_model", "lens_model"), "lens_model");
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

}  // namespace

namespace camera_codec {

// Parses extra_json; throws std::invalid_argument for a bad blob (a programming error: it is
// produced by our own code or by a tool, not read from a user's file).
nlohmann::json ParseExtra(const std::string& extra_json) {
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

}  // namespace camera_codec

// -----------------------------------------------------------------------------------------------
// camera.json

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
  if (u.ok()) {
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

}  // namespace circlemetry
