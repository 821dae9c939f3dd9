#include "circlemetry/metrology/gear_report.h"

#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "circlemetry/core/gray_levels.h"
#include "circlemetry/core/math_constants.h"

namespace circlemetry {
namespace {

nlohmann::json Vec(const Eigen::VectorXd& v) {
  nlohmann::json j = nlohmann::json::array();
  for (int i = 0; i < v.size(); ++i) j.push_back(v(i));
  return j;
}

nlohmann::json Mat3(const Eigen::Matrix3d& m) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) j.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return j;
}

// σ of a unit-vector estimate in degrees: √trace of its (rank-2) covariance.
double NormalSigmaDeg(const Eigen::Matrix3d& cov) {
  return std::sqrt(std::max(0.0, cov.trace())) * 180.0 / kPi;
}

// The integrity checks: every check with its value and limit, the one that refused, the imaging
// measured on the frame and the arcs without a used corner.
void AddIntegrity(const GearMeasurement& m, nlohmann::json* j) {
  const GearIntegrity& g = m.integrity;
  if (g.checks.empty()) return;
  nlohmann::json checks = nlohmann::json::object();
  for (const IntegrityCheck& c : g.checks)
    checks[c.name] = {{"passed", c.passed},
                      {"refuses", c.refuses},
                      {"value", c.value},
                      {"limit", c.limit},
                      {"detail", c.detail}};
  (*j)["checks"] = checks;
  (*j)["refused_by"] =
      m.refused_by.empty() ? nlohmann::json(nullptr) : nlohmann::json(m.refused_by);
  nlohmann::json warnings = nlohmann::json::array();
  for (const IntegrityCheck& c : g.checks)
    if (!c.passed && !c.refuses) warnings.push_back(c.name + ": " + c.detail);
  (*j)["warnings"] = warnings;
  (*j)["blur_px"] = m.blur_px;
  (*j)["whole_tooth_tip_model"] = m.whole_tooth_tip_model;
  (*j)["resampling"] = m.resampling;
  (*j)["noise_dn"] = m.noise_dn;
  (*j)["blur_anisotropy_px"] = m.blur_anisotropy_px;
  (*j)["blur_anisotropic"] = m.blur_anisotropic;
  (*j)["blur_major_px"] = m.blur_major_px;
  (*j)["blur_minor_px"] = m.blur_minor_px;
  // A direction only means something where the frame's PSF showed one.
  (*j)["blur_direction_deg"] =
      m.blur_anisotropic ? nlohmann::json(m.blur_direction_deg) : nlohmann::json(nullptr);
  (*j)["blur_motion_length_px"] = m.blur_motion_length_px > 0
                                      ? nlohmann::json(m.blur_motion_length_px)
                                      : nlohmann::json(nullptr);
  (*j)["tip_land_deg"] = 2 * g.tip_half_angle_rad * 180.0 / kPi;
  (*j)["largest_uncovered_arc_deg"] = g.largest_gap_deg;
  nlohmann::json arcs = nlohmann::json::array();
  for (const auto& a : g.uncovered_arcs_deg) arcs.push_back({a[0], a[1]});
  (*j)["uncovered_arcs_deg"] = arcs;
  (*j)["residual_lag1"] = g.residual_lag1;
  (*j)["residual_excess"] = g.residual_excess;
  (*j)["sigma_inflation"] = g.sigma_inflation;
  (*j)["teeth_off_circle"] = g.teeth_off_circle;
}

}  // namespace

std::string GearFailureJsonLine(const std::string& frame, const std::string& error) {
  nlohmann::json j;
  j["frame"] = frame;
  j["ok"] = false;
  j["error"] = error;
  for (const char* k : {"center_mm", "normal", "center_px", "ellipse"}) j[k] = nullptr;
  j["corners_used"] = 0;
  return j.dump();
}

std::string GearMeasurementJsonLine(const std::string& frame, const GearMeasurement& m,
                                    const TrackerLink* link) {
  if (!m.ok()) {
    nlohmann::json j = nlohmann::json::parse(GearFailureJsonLine(frame, m.message));
    j["corners_detected"] = m.corners_detected;
    AddIntegrity(m, &j);
    if (!j.contains("refused_by")) j["refused_by"] = nullptr;
    return j.dump();
  }
  nlohmann::json j;
  j["frame"] = frame;
  j["ok"] = true;
  j["error"] = nullptr;
  j["center_mm"] = Vec(m.center_mm);
  j["normal"] = Vec(m.normal);
  j["center_px"] = Vec(m.center_px);
  j["ellipse"] = {{"cx", m.ellipse_ideal.cx},
                  {"cy", m.ellipse_ideal.cy},
                  {"a", m.ellipse_ideal.a},
                  {"b", m.ellipse_ideal.b},
                  {"angle_deg", m.ellipse_ideal.angle_rad * 180.0 / kPi},
                  {"pixels", "ideal"}};
  j["ellipse_center_px"] = Vec(m.ellipse_center_px);
  j["corners_detected"] = m.corners_detected;
  j["corners_used"] = m.corners_used;
  const Eigen::Vector3d sc = m.covariance.center_cov_mm2.diagonal().cwiseMax(0.0).cwiseSqrt();
  j["sigma"] = {{"center_mm", Vec(sc)},
                {"normal_deg", NormalSigmaDeg(m.covariance.normal_cov)},
                {"corner_px", m.sigma_px}};
  j["center_cov_mm2"] = Mat3(m.covariance.center_cov_mm2);
  j["ambiguous"] = m.ambiguous;
  j["disambiguation"] = m.disambiguation;
  j["normal_candidates"] = {Vec(m.pose.candidates[0].normal), Vec(m.pose.candidates[1].normal)};
  j["center_candidates_mm"] = {Vec(m.pose.candidates[0].center_mm),
                               Vec(m.pose.candidates[1].center_mm)};
  // The root-circle cue (only run when no prior and no occlusion cue decided).
  j["root_corners_used"] = m.root_corners_used;
  if (m.root_diameter_mm > 0)
    j["root_diameter_mm"] = m.root_diameter_mm;
  else
    j["root_diameter_mm"] = nullptr;
  j["fit_rms_px"] = m.fit_rms_px;
  j["teeth_coherence"] = m.teeth_coherence;
  AddIntegrity(m, &j);
  {
    // Per used corner: its signed distance to the fitted conic (px, outside > 0) in the order of
    // the used corners, so a pattern around the turn can be seen.
    nlohmann::json r = nlohmann::json::array();
    for (double v : m.corner_residuals_px) r.push_back(v);
    j["corner_residuals_px"] = r;
  }
  j["timing_ms"] = {{"detect", m.timings.detect_ms},
                    {"fit", m.timings.fit_ms},
                    {"pose", m.timings.pose_ms},
                    {"root", m.timings.root_ms},
                    {"total", m.timings.total_ms}};
  if (link) {
    CirclePose pose;
    pose.center_mm = m.center_mm;
    pose.normal = m.normal;
    const TrackerCirclePose t = TransformCirclePoseToTracker(*link, pose, m.covariance);
    j["tracker"] = {{"center_mm", Vec(t.center_mm)},
                    {"normal", Vec(t.normal)},
                    {"center_sigma_mm", Vec(t.center_cov_mm2.diagonal().cwiseMax(0.0).cwiseSqrt())},
                    {"normal_sigma_deg", NormalSigmaDeg(t.normal_cov)}};
    if (m.ambiguous) {
      CirclePose other = m.pose.candidates[1 - m.chosen];
      const TrackerCirclePose t2 = TransformCirclePoseToTracker(*link, other);
      j["tracker"]["normal_candidates"] = {Vec(t.normal), Vec(t2.normal)};
    }
  }
  return j.dump();
}

cv::Mat RenderGearOverlay(const cv::Mat& image, const Camera& camera, const GearMeasurement& m,
                          int max_side) {
  const double scale =
      std::max(1.0, std::ceil(std::max(image.cols, image.rows) / static_cast<double>(max_side)));
  // In the data's real range: a 12-bit frame in a 16-bit container divided by 257 is black.
  const cv::Mat gray = ToWorking8(image, MeasureGrayLevels(image));
  cv::Mat small;
  cv::resize(gray, small,
             cv::Size(static_cast<int>(image.cols / scale), static_cast<int>(image.rows / scale)),
             0, 0, cv::INTER_AREA);
  cv::Mat out;
  cv::cvtColor(small, out, cv::COLOR_GRAY2BGR);
  // Full-resolution pixel → overlay pixel (OpenCV convention, u_s = (u + 0.5)/s − 0.5), with
  // 4 bits of sub-pixel precision for the drawing functions.
  constexpr int kShift = 4;
  auto P = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround(((p.x() + 0.5) / scale - 0.5) * (1 << kShift))),
                     static_cast<int>(std::lround(((p.y() + 0.5) / scale - 0.5) * (1 << kShift))));
  };
  const int r = std::max(2, static_cast<int>(8 / scale)) << kShift;
  for (const auto& q : m.detection.other_css_corners)
    cv::circle(out, P(q), 1 << kShift, cv::Scalar(128, 128, 128), 1, cv::LINE_AA, kShift);
  for (const auto& q : m.rejected_corners_px)
    cv::circle(out, P(q), r, cv::Scalar(0, 0, 255), 1, cv::LINE_AA, kShift);
  for (const auto& q : m.used_corners_px)
    cv::circle(out, P(q), r, cv::Scalar(0, 200, 0), 1, cv::LINE_AA, kShift);
  for (const auto& q : m.root_corners_px)
    cv::circle(out, P(q), r / 2 + (1 << kShift), cv::Scalar(0, 140, 255), 1, cv::LINE_AA, kShift);
  if (m.ok()) {
    // The fitted ellipse lives in ideal pixels: map samples of it back into the frame.
    std::vector<cv::Point> poly;
    const EllipseParams& e = m.ellipse_ideal;
    for (int k = 0; k < 720; ++k) {
      const double t = 2 * kPi * k / 720;
      const double x = e.a * std::cos(t), y = e.b * std::sin(t);
      const Eigen::Vector2d ideal(e.cx + std::cos(e.angle_rad) * x - std::sin(e.angle_rad) * y,
                                  e.cy + std::sin(e.angle_rad) * x + std::cos(e.angle_rad) * y);
      poly.push_back(P(camera.DistortPixel(ideal)));
    }
    cv::polylines(out, poly, true, cv::Scalar(0, 220, 220), 1, cv::LINE_AA, kShift);
    const int arm = std::max(6, static_cast<int>(40 / scale)) << kShift;
    auto cross = [&](const Eigen::Vector2d& p, const cv::Scalar& color) {
      const cv::Point c = P(p);
      cv::line(out, c - cv::Point(arm, 0), c + cv::Point(arm, 0), color, 1, cv::LINE_AA, kShift);
      cv::line(out, c - cv::Point(0, arm), c + cv::Point(0, arm), color, 1, cv::LINE_AA, kShift);
    };
    cross(m.ellipse_center_px, cv::Scalar(255, 0, 255));
    cross(m.center_px, cv::Scalar(0, 255, 0));
  }
  const std::string text = m.ok() ? "corners " + std::to_string(m.corners_used) + "/" +
                                        std::to_string(m.corners_detected)
                                  : "FAILED: " + m.message;
  cv::putText(out, text, cv::Point(10, 30), cv::FONT_HERSHEY_SIMPLEX, 0.8,
              m.ok() ? cv::Scalar(0, 200, 0) : cv::Scalar(0, 0, 255), 2, cv::LINE_AA);
  return out;
}

}  // namespace circlemetry
