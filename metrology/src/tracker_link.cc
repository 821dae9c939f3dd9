#include "circlemetry/metrology/tracker_link.h"

#include <Eigen/Dense>
#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/file_util.h"
#include "circlemetry/core/option_checks.h"

namespace circlemetry {
namespace {

using json = nlohmann::ordered_json;

constexpr const char* kTargetsFormat = "circlemetry.targets/1";
constexpr const char* kLinkFormat = "circlemetry.link/1";

json Vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

json Mat(const Eigen::MatrixXd& m) {
  json a = json::array();
  for (int r = 0; r < m.rows(); ++r) a.push_back(Vec(m.row(r).transpose()));
  return a;
}

const json& Field(const json& obj, const std::string& key, const std::string& where) {
  if (!obj.is_object() || !obj.contains(key)) throw InputError(where + ": missing \"" + key + "\"");
  return obj.at(key);
}

double Number(const json& v, const std::string& where) {
  if (!v.is_number()) throw InputError(where + ": expected a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw InputError(where + ": not finite");
  return d;
}

Eigen::VectorXd ReadVec(const json& v, int n, const std::string& where) {
  if (!v.is_array() || static_cast<int>(v.size()) != n) {
    throw InputError(where + ": expected an array of " + std::to_string(n) + " numbers");
  }
  Eigen::VectorXd out(n);
  for (int i = 0; i < n; ++i) out[i] = Number(v[i], where + "[" + std::to_string(i) + "]");
  return out;
}

Eigen::MatrixXd ReadMat(const json& v, int rows, int cols, const std::string& where) {
  if (!v.is_array() || static_cast<int>(v.size()) != rows) {
    throw InputError(where + ": expected " + std::to_string(rows) + " rows");
  }
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    m.row(r) = ReadVec(v[r], cols, where + "[" + std::to_string(r) + "]").transpose();
  }
  return m;
}

json ParseJson(const std::string& text, const std::string& source) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, or out_of_range for 1e999
    throw InputError(source + ": not valid JSON: " + e.what());
  }
}

void CheckFormat(const json& j, const char* format, const std::string& source) {
  const json& f = Field(j, "format", source);
  if (!f.is_string() || f.get<std::string>() != format) {
    throw InputError(source + ": \"format\" must be \"" + std::string(format) + "\"");
  }
}

// Rotation of a direction by a Rodrigues vector, for numerical differentiation.
Eigen::Vector3d RotateBy(const Eigen::Vector3d& rvec, const Eigen::Vector3d& p) {
  return RigidTransform::FromRvecT(rvec, Eigen::Vector3d::Zero()).R * p;
}

// ∂(R(rvec) p)/∂rvec by central differences (the closed form has a removable singularity at 0).
Eigen::Matrix3d RotationJacobian(const Eigen::Vector3d& rvec, const Eigen::Vector3d& p) {
  Eigen::Matrix3d J;
  const double h = 1e-7;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d a = rvec, b = rvec;
    a[k] += h;
    b[k] -= h;
    J.col(k) = (RotateBy(a, p) - RotateBy(b, p)) / (2 * h);
  }
  return J;
}

}  // namespace

// --- targets.json -------------------------------------------------------------------------------

std::vector<TrackerTarget> ParseTargetsJson(const std::string& text, const std::string& source) {
  const json j = ParseJson(text, source);
  CheckFormat(j, kTargetsFormat, source);
  const json& arr = Field(j, "targets", source);
  if (!arr.is_array()) throw InputError(source + ": \"targets\" must be an array");
  std::vector<TrackerTarget> targets;
  std::set<std::string> names;
  for (size_t i = 0; i < arr.size(); ++i) {
    const std::string where = source + ": targets[" + std::to_string(i) + "]";
    TrackerTarget t;
    const json& name = Field(arr[i], "name", where);
    if (!name.is_string() || name.get<std::string>().empty()) {
      throw InputError(where + ".name: expected a non-empty string");
    }
    t.name = name.get<std::string>();
    if (!names.insert(t.name).second)
      throw InputError(where + ": duplicate name \"" + t.name + "\"");
    t.radius_mm = Number(Field(arr[i], "radius_mm", where), where + ".radius_mm");
    if (!(t.radius_mm > 0.0)) throw InputError(where + ".radius_mm: must be positive");
    t.tracker_mm = ReadVec(Field(arr[i], "tracker_mm", where), 3, where + ".tracker_mm");
    targets.push_back(t);
  }
  if (targets.size() < 3) {
    throw InputError(source + ": need at least 3 targets for a tracker link, got " +
                     std::to_string(targets.size()));
  }
  return targets;
}

std::vector<TrackerTarget> ReadTargetsJson(const std::string& path) {
  return ParseTargetsJson(ReadTextFile(path), path);
}

std::string TargetsJsonString(const std::vector<TrackerTarget>& targets) {
  json arr = json::array();
  for (const auto& t : targets) {
    arr.push_back(
        {{"name", t.name}, {"radius_mm", t.radius_mm}, {"tracker_mm", Vec(t.tracker_mm)}});
  }
  return json{{"format", kTargetsFormat}, {"targets", arr}}.dump(2) + "\n";
}

void WriteTargetsJson(const std::string& path, const std::vector<TrackerTarget>& targets) {
  WriteFileAtomic(path, TargetsJsonString(targets));
}

// --- link.json ----------------------------------------------------------------------------------

std::string LinkJsonString(const TrackerLink& link) {
  json targets = json::array(), residuals = json::array();
  for (const auto& t : link.targets) {
    targets.push_back({{"name", t.name},
                       {"radius_mm", t.radius_mm},
                       {"tracker_mm", Vec(t.tracker_mm)},
                       {"camera_mm", Vec(t.camera_mm)},
                       {"center_px", Vec(t.center_px)},
                       {"residual_mm", Vec(t.residual_mm)},
                       {"camera_cov_mm2", Mat(t.camera_cov_mm2)}});
    residuals.push_back(Vec(t.residual_mm));
  }
  json j = {{"format", kLinkFormat},
            {"method", link.method},
            {"tracker_from_camera",
             {{"R", Mat(link.tracker_from_camera.R)}, {"t", Vec(link.tracker_from_camera.t)}}},
            {"rvec", Vec(link.tracker_from_camera.rvec())},
            {"covariance", link.covariance_ok ? Mat(link.covariance) : json(nullptr)},
            {"residuals_mm", residuals},
            {"rms_mm", link.rms_mm},
            {"rms_px", link.rms_px},
            {"targets", targets}};
  return j.dump(2) + "\n";
}

void WriteLinkJson(const std::string& path, const TrackerLink& link) {
  WriteFileAtomic(path, LinkJsonString(link));
}

TrackerLink ParseLinkJson(const std::string& text, const std::string& source) {
  const json j = ParseJson(text, source);
  CheckFormat(j, kLinkFormat, source);
  TrackerLink link;
  if (j.contains("method") && j["method"].is_string()) link.method = j["method"].get<std::string>();
  const json& T = Field(j, "tracker_from_camera", source);
  link.tracker_from_camera.R = ReadMat(Field(T, "R", source + ": tracker_from_camera"), 3, 3,
                                       source + ": tracker_from_camera.R");
  link.tracker_from_camera.t = ReadVec(Field(T, "t", source + ": tracker_from_camera"), 3,
                                       source + ": tracker_from_camera.t");
  const Eigen::Matrix3d& R = link.tracker_from_camera.R;
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() > 1e-6 || R.determinant() < 0.0) {
    throw InputError(source + ": tracker_from_camera.R is not a rotation matrix");
  }
  if (j.contains("covariance") && !j["covariance"].is_null()) {
    link.covariance = ReadMat(j["covariance"], 6, 6, source + ": covariance");
    link.covariance_ok = true;
  }
  if (j.contains("rms_mm")) link.rms_mm = Number(j["rms_mm"], source + ": rms_mm");
  if (j.contains("rms_px")) link.rms_px = Number(j["rms_px"], source + ": rms_px");
  if (j.contains("targets") && j["targets"].is_array()) {
    for (size_t i = 0; i < j["targets"].size(); ++i) {
      const json& t = j["targets"][i];
      const std::string where = source + ": targets[" + std::to_string(i) + "]";
      LinkedTarget lt;
      if (t.contains("name") && t["name"].is_string()) lt.name = t["name"].get<std::string>();
      if (t.contains("radius_mm")) lt.radius_mm = Number(t["radius_mm"], where + ".radius_mm");
      if (t.contains("tracker_mm"))
        lt.tracker_mm = ReadVec(t["tracker_mm"], 3, where + ".tracker_mm");
      if (t.contains("camera_mm")) lt.camera_mm = ReadVec(t["camera_mm"], 3, where + ".camera_mm");
      if (t.contains("center_px")) lt.center_px = ReadVec(t["center_px"], 2, where + ".center_px");
      if (t.contains("residual_mm"))
        lt.residual_mm = ReadVec(t["residual_mm"], 3, where + ".residual_mm");
      if (t.contains("camera_cov_mm2")) {
        lt.camera_cov_mm2 = ReadMat(t["camera_cov_mm2"], 3, 3, where + ".camera_cov_mm2");
      }
      link.targets.push_back(lt);
    }
  }
  return link;
}

TrackerLink ReadLinkJson(const std::string& path) {
  return ParseLinkJson(ReadTextFile(path), path);
}

// --- Solving the link ---------------------------------------------------------------------------

LinkTrackerResult LinkTrackerFromSilhouettes(
    const std::vector<std::vector<Eigen::Vector2d>>& silhouettes, const Eigen::Matrix3d& K,
    const std::vector<TrackerTarget>& targets, const LinkTrackerOptions& options) {
  options.Validate();
  LinkTrackerResult result;
  if (targets.size() < 3) {
    throw InputError("tracker link: need at least 3 targets, got " +
                     std::to_string(targets.size()));
  }
  const int D = static_cast<int>(silhouettes.size());
  if (D < 3) {
    result.status = LinkTrackerStatus::kTooFewSpheres;
    result.message = "found " + std::to_string(D) + " sphere(s); the link needs at least 3";
    return result;
  }
  if (D > static_cast<int>(targets.size())) {
    result.status = LinkTrackerStatus::kTooManySpheres;
    result.message = "found " + std::to_string(D) + " spheres but targets lists only " +
                     std::to_string(targets.size());
    return result;
  }
  // The sphere centre depends on the radius assumed, so estimate it once per distinct radius.
  std::vector<double> radii;
  for (const auto& t : targets) {
    bool seen = false;
    for (double r : radii) seen = seen || std::abs(r - t.radius_mm) < 1e-12;
    if (!seen) radii.push_back(t.radius_mm);
  }
  std::vector<std::vector<SphereCenterEstimate>> est(D);  // [detection][radius index]
  auto radius_index = [&](double r) {
    for (size_t k = 0; k < radii.size(); ++k) {
      if (std::abs(radii[k] - r) < 1e-12) return static_cast<int>(k);
    }
    return -1;
  };
  for (int d = 0; d < D; ++d) {
    for (double r : radii) {
      est[d].push_back(EstimateSphereCenter(silhouettes[d], K, r));
      if (!est[d].back().ok()) {
        result.status = LinkTrackerStatus::kSphereFailed;
        result.message = "sphere " + std::to_string(d) + ": " + est[d].back().center.message;
        return result;
      }
    }
  }
  result.match = MatchPointsToTargets(
      D,
      [&] {
        std::vector<Eigen::Vector3d> p;
        for (const auto& t : targets) p.push_back(t.tracker_mm);
        return p;
      }(),
      [&](int d, int t) { return est[d][radius_index(targets[t].radius_mm)].center.center_mm; },
      options.matching);
  if (result.match.ambiguous) {
    result.status = LinkTrackerStatus::kAmbiguousMatch;
    result.message = "matching spheres to targets: " + result.match.message;
    return result;
  }

  std::vector<Eigen::Vector3d> from, to;
  AbsoluteOrientationOptions ao;
  TrackerLink& link = result.link;
  for (int d = 0; d < D; ++d) {
    const int t = result.match.target_of_detection[d];
    const SphereCenterEstimate& e = est[d][radius_index(targets[t].radius_mm)];
    from.push_back(e.center.center_mm);
    to.push_back(targets[t].tracker_mm);
    if (options.weight_by_covariance) {
      // Covariance scales with σ²: rescale to the floored σ (recompute for an exact silhouette).
      const double s = std::max(e.sigma_px, options.min_edge_sigma_px);
      ao.from_covariance.push_back(
          e.sigma_px > 0.0
              ? Eigen::Matrix3d(e.center_cov_mm2 * (s * s) / (e.sigma_px * e.sigma_px))
              : EstimateSphereCenter(silhouettes[d], K, targets[t].radius_mm, s).center_cov_mm2);
      if (options.tracker_sigma_mm > 0.0) {
        ao.to_covariance.push_back(Eigen::Matrix3d::Identity() * options.tracker_sigma_mm *
                                   options.tracker_sigma_mm);
      }
    }
    LinkedTarget lt;
    lt.name = targets[t].name;
    lt.radius_mm = targets[t].radius_mm;
    lt.tracker_mm = targets[t].tracker_mm;
    lt.camera_mm = e.center.center_mm;
    lt.center_px = e.center.center_px;
    lt.camera_cov_mm2 = e.center_cov_mm2;
    link.targets.push_back(lt);
  }
  const AbsoluteOrientationSummary s = FitAbsoluteOrientation(from, to, ao);
  link.method = "absolute_orientation";
  link.tracker_from_camera = s.to_from_from;
  link.covariance = s.covariance;
  link.covariance_ok = s.covariance_ok;
  link.rms_mm = s.rms_mm;
  for (int d = 0; d < D; ++d) link.targets[d].residual_mm = s.residuals_mm[d];
  result.status = LinkTrackerStatus::kOk;
  std::ostringstream msg;
  msg.precision(4);
  msg << D << " spheres linked, RMS " << s.rms_mm << " mm (" << result.match.message << ")";
  result.message = msg.str();
  return result;
}

LinkTrackerResult LinkTrackerFromImage(const cv::Mat& image, const Camera& camera,
                                       const std::vector<TrackerTarget>& targets,
                                       const LinkTrackerOptions& options) {
  options.Validate();
  std::vector<DetectedSphere> detections = DetectSpheres(image, camera, options.detector);
  std::vector<std::vector<Eigen::Vector2d>> silhouettes;
  for (const auto& d : detections) silhouettes.push_back(d.edge_ideal_px);
  LinkTrackerResult result = LinkTrackerFromSilhouettes(silhouettes, camera.K(), targets, options);
  if (result.ok()) {
    for (auto& t : result.link.targets) t.center_px = camera.DistortPixel(t.center_px);
  }
  result.detections = std::move(detections);
  return result;
}

TrackerLink LinkTrackerByPnP(const std::vector<Eigen::Vector2d>& pixels, const Camera& camera,
                             const std::vector<TrackerTarget>& points) {
  if (pixels.size() != points.size()) {
    throw InputError("PnP link: " + std::to_string(pixels.size()) + " pixels but " +
                     std::to_string(points.size()) + " tracker points");
  }
  std::vector<Eigen::Vector3d> object;
  std::vector<Eigen::Vector2d> ideal;
  for (size_t i = 0; i < points.size(); ++i) {
    object.push_back(points[i].tracker_mm);
    ideal.push_back(camera.UndistortPixel(pixels[i]));
  }
  const PnpSummary s = SolvePnPRefined(object, ideal, camera.K());
  TrackerLink link;
  link.method = "pnp";
  link.tracker_from_camera = s.camera_from_object.Inverse();
  link.rms_px = s.rms_px;
  // Covariance of the inverse: tracker_from_camera = (R', t') = (Rᵀ, −Rᵀ t); first order by
  // differentiating the inversion numerically in (rvec, t).
  if (s.covariance_ok) {
    auto invert = [](const Eigen::Matrix<double, 6, 1>& x) {
      const RigidTransform inv = RigidTransform::FromRvecT(x.head<3>(), x.tail<3>()).Inverse();
      Eigen::Matrix<double, 6, 1> y;
      y << inv.rvec(), inv.t;
      return y;
    };
    Eigen::Matrix<double, 6, 1> x;
    x << s.camera_from_object.rvec(), s.camera_from_object.t;
    Eigen::Matrix<double, 6, 6> J;
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 6, 1> a = x, b = x;
      const double h = 1e-7 * std::max(1.0, std::abs(x[k]));
      a[k] += h;
      b[k] -= h;
      J.col(k) = (invert(a) - invert(b)) / (2 * h);
    }
    link.covariance = J * s.covariance * J.transpose();
    link.covariance_ok = true;
  }
  for (size_t i = 0; i < points.size(); ++i) {
    LinkedTarget lt;
    lt.name = points[i].name;
    lt.radius_mm = points[i].radius_mm;
    lt.tracker_mm = points[i].tracker_mm;
    lt.camera_mm = s.camera_from_object * points[i].tracker_mm;
    lt.center_px = pixels[i];
    link.targets.push_back(lt);
  }
  return link;
}

TrackerCirclePose TransformCirclePoseToTracker(const TrackerLink& link, const CirclePose& pose,
                                               const CirclePoseCovariance& cov) {
  const RigidTransform& T = link.tracker_from_camera;
  TrackerCirclePose out;
  out.center_mm = T * pose.center_mm;
  out.normal = (T.R * pose.normal).normalized();
  out.center_cov_mm2 = T.R * cov.center_cov_mm2 * T.R.transpose();
  out.normal_cov = T.R * cov.normal_cov * T.R.transpose();
  if (link.covariance_ok) {
    const Eigen::Vector3d rvec = T.rvec();
    Eigen::Matrix<double, 3, 6> Jc;
    Jc << RotationJacobian(rvec, pose.center_mm), Eigen::Matrix3d::Identity();
    const Eigen::Matrix3d Jn = RotationJacobian(rvec, pose.normal);
    out.center_cov_mm2 += Jc * link.covariance * Jc.transpose();
    out.normal_cov += Jn * link.covariance.topLeftCorner<3, 3>() * Jn.transpose();
  }
  return out;
}

void LinkTrackerOptions::Validate() const {
  detector.Validate();
  matching.Validate();
  const OptionChecks check("tracker link options");
  check.NonNegative(min_edge_sigma_px, "min_edge_sigma_px");
  check.NonNegative(tracker_sigma_mm, "tracker_sigma_mm");
}

}  // namespace circlemetry
