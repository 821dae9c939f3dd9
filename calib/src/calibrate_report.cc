#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "circlemetry/calib/calibration_report.h"
#include "circlemetry/core/gray_levels.h"

namespace circlemetry {
namespace {

using nlohmann::json;

json Vec(const Eigen::Vector2d& v) { return json::array({v.x(), v.y()}); }
json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json UncertaintyJson(const CalibrationUncertainty& u, LensModelId model) {
  json j;
  j["ok"] = u.ok();
  j["status"] = EnumName(u.status);
  if (!u.ok()) {
    j["reason"] = u.message;
    return j;
  }
  j["sigma_px"] = u.sigma_px;
  j["num_residuals"] = u.num_residuals;
  j["num_free_parameters"] = u.num_free_parameters;
  const auto names = ParamNames(model);
  json sd = json::object();
  for (size_t k = 0; k < names.size() && k < u.intrinsics_stddev.size(); ++k) {
    sd[names[k]] = u.intrinsics_stddev[k];
  }
  j["stddev"] = sd;
  json cov = json::array();
  for (int r = 0; r < u.intrinsics_covariance.rows(); ++r) {
    json row = json::array();
    for (int c = 0; c < u.intrinsics_covariance.cols(); ++c)
      row.push_back(u.intrinsics_covariance(r, c));
    cov.push_back(row);
  }
  j["covariance"] = cov;
  json proj = json::array();
  for (const auto& p : u.projection) {
    proj.push_back(
        {{"where", p.where},
         {"pixel", Vec(p.pixel)},
         {"depth_mm", p.depth_mm},
         {"worst_direction_stddev_px", p.worst_direction_stddev_px},
         {"rms_stddev_px", p.rms_stddev_px},
         {"intrinsics_only_worst_direction_stddev_px", p.intrinsics_only_worst_direction_stddev_px},
         {"intrinsics_only_rms_stddev_px", p.intrinsics_only_rms_stddev_px}});
  }
  // Which definition the unprefixed numbers follow (uncertainty.h, docs/calibration.md).
  j["projection_rule"] =
      "mrcal: mean over the board frames, with the poses' and intrinsics' "
      "covariance; intrinsics_only_*: camera-frame point, intrinsics alone";
  j["projection"] = proj;
  return j;
}

json ResultJson(const CalibrationResult& r) {
  json j;
  j["method"] = ToString(r.method);
  j["status"] = ToString(r.status);
  j["message"] = r.message;
  j["rms_px"] = r.rms_px;
  j["num_observations"] = r.num_observations;
  j["views_used"] = r.views_used();
  j["solve_time_s"] = r.solve_time_s;
  j["solver_iterations"] = r.solver_iterations;
  if (!r.start_params.empty()) {
    // Where the solve began (docs/calibration.md, "The start"), so a report shows what the
    // method itself moved.
    j["start"] = {
        {"params", r.start_params}, {"rms_px", r.start_rms_px}, {"time_s", r.start_time_s}};
  }
  if (!r.unseeded_opencv.note.empty()) {
    // CalibrationOptions::check_unseeded_opencv: whether OpenCV alone would have found this
    // minimum.
    const UnseededOpenCvRun& u = r.unseeded_opencv;
    j["unseeded_opencv"] = {{"run", u.run},       {"reached_minimum", u.reached_minimum},
                            {"rms_px", u.rms_px}, {"params", u.params},
                            {"time_s", u.time_s}, {"note", u.note}};
  }
  if (r.board_warp_estimated) {
    // (k_x, k_y) of CalibrationOptions::estimate_board_warp: sags at the board's centre lines.
    j["board_warp_mm"] = json::array({r.board_warp_mm.x(), r.board_warp_mm.y()});
    j["board_warp_stddev_mm"] =
        json::array({r.board_warp_stddev_mm.x(), r.board_warp_stddev_mm.y()});
  }
  if (r.status != CalibrationStatus::kFailed) {
    j["lens_model"] = r.camera.info().name;
    j["image_size"] = json::array({r.camera.width(), r.camera.height()});
    const auto names = ParamNames(r.camera.model());
    json params = json::object();
    for (size_t k = 0; k < names.size(); ++k) params[names[k]] = r.camera.params()[k];
    j["params"] = params;
  }
  j["uncertainty"] = UncertaintyJson(r.uncertainty, r.camera.model());
  json history = json::array();
  for (const auto& h : r.history) {
    history.push_back({{"iteration", h.iteration},
                       {"params", h.params},
                       {"rms_px", h.rms_px},
                       {"max_offset_change_px", h.max_offset_change_px},
                       {"mean_offset_px", h.mean_offset_px}});
  }
  j["history"] = history;
  json views = json::array();
  for (const auto& v : r.views) {
    json jv = {{"source", v.source}, {"used", v.used}};
    if (!v.used) {
      jv["rejection_reason"] = v.rejection_reason;
    } else {
      jv["rvec"] = Vec(v.rvec);
      jv["tvec"] = Vec(v.tvec);
      jv["rms_px"] = v.rms_px;
      json circles = json::array();
      for (const auto& c : v.circles) {
        circles.push_back({{"index", c.index},
                           {"observed_px", Vec(c.observed_px)},
                           {"predicted_px", Vec(c.predicted_px)},
                           {"residual_px", Vec(c.residual_px)},
                           {"eccentricity_px", Vec(c.eccentricity_px)}});
      }
      jv["circles"] = circles;
    }
    views.push_back(jv);
  }
  j["views"] = views;
  return j;
}

}  // namespace

std::string FormatCalibrationComparison(const std::vector<CalibrationResult>& results) {
  if (results.empty()) return "";
  const CalibrationResult& ours = results[0];
  const auto names = ParamNames(ours.camera.model());
  std::ostringstream out;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-8s", "param");
  out << buf;
  for (const auto& r : results) {
    std::snprintf(buf, sizeof buf, " %16s %10s", ToString(r.method).c_str(), "sigma");
    out << buf;
    if (&r != &ours) {
      std::snprintf(buf, sizeof buf, " %11s", ("-" + ToString(ours.method)).c_str());
      out << buf;
    }
  }
  out << "\n";
  auto cell = [&](double v, bool core) {
    std::snprintf(buf, sizeof buf, core ? " %16.4f" : " %16.8f", v);
    return std::string(buf);
  };
  for (size_t k = 0; k < names.size(); ++k) {
    const bool core = k < 4;
    std::snprintf(buf, sizeof buf, "%-8s", names[k].c_str());
    out << buf;
    for (const auto& r : results) {
      const bool have = r.status != CalibrationStatus::kFailed && r.camera.params().size() > k;
      out << (have ? cell(r.camera.params()[k], core) : std::string(17 - 3, ' ') + "n/a");
      if (r.uncertainty.ok() && k < r.uncertainty.intrinsics_stddev.size()) {
        std::snprintf(buf, sizeof buf, " %10.2e", r.uncertainty.intrinsics_stddev[k]);
      } else {
        std::snprintf(buf, sizeof buf, " %10s", "-");
      }
      out << buf;
      if (&r != &ours) {
        if (have && ours.camera.params().size() > k) {
          std::snprintf(buf, sizeof buf, core ? " %11.4f" : " %11.2e",
                        r.camera.params()[k] - ours.camera.params()[k]);
        } else {
          std::snprintf(buf, sizeof buf, " %11s", "n/a");
        }
        out << buf;
      }
    }
    out << "\n";
  }
  std::snprintf(buf, sizeof buf, "%-8s", "rms_px");
  out << buf;
  for (const auto& r : results) {
    const bool have = r.status != CalibrationStatus::kFailed;
    if (have)
      std::snprintf(buf, sizeof buf, " %16.5f %10s", r.rms_px, "");
    else
      std::snprintf(buf, sizeof buf, " %16s %10s", "n/a", "");
    out << buf;
    if (&r != &ours) {
      if (have && ours.status != CalibrationStatus::kFailed) {
        std::snprintf(buf, sizeof buf, " %11.5f", r.rms_px - ours.rms_px);
      } else {
        std::snprintf(buf, sizeof buf, " %11s", "n/a");
      }
      out << buf;
    }
  }
  out << "\n";
  for (const auto& r : results) {
    if (!r.uncertainty.ok()) continue;
    const long depth = std::lround(r.mean_board_distance_mm());
    out << ToString(r.method) << ": projection stddev (worst direction, mrcal's rule, at " << depth
        << " mm):";
    for (const auto& p : r.uncertainty.projection) {
      std::snprintf(buf, sizeof buf, " %s %.4f px", p.where.c_str(), p.worst_direction_stddev_px);
      out << buf;
    }
    out << "\n" << ToString(r.method) << ": the same, intrinsics only:";
    for (const auto& p : r.uncertainty.projection) {
      std::snprintf(buf, sizeof buf, " %s %.4f px", p.where.c_str(),
                    p.intrinsics_only_worst_direction_stddev_px);
      out << buf;
    }
    out << "\n";
  }
  for (const auto& r : results) {
    if (!r.unseeded_opencv.note.empty())
      out << ToString(r.method) << ": " << r.unseeded_opencv.note << "\n";
  }
  return out.str();
}

std::string CalibrationReportJson(const std::vector<CalibrationResult>& results,
                                  const std::vector<ViewDetectionRecord>& detection) {
  json j;
  j["format"] = "circlemetry.calibration_report/1";
  json rs = json::array();
  for (const auto& r : results) rs.push_back(ResultJson(r));
  j["results"] = rs;
  json diffs = json::object();
  if (!results.empty() && results[0].status != CalibrationStatus::kFailed) {
    const auto names = ParamNames(results[0].camera.model());
    for (size_t i = 1; i < results.size(); ++i) {
      if (results[i].status == CalibrationStatus::kFailed) continue;
      json d = json::object();
      for (size_t k = 0; k < names.size(); ++k) {
        d[names[k]] = results[i].camera.params()[k] - results[0].camera.params()[k];
      }
      d["rms_px"] = results[i].rms_px - results[0].rms_px;
      diffs[ToString(results[i].method)] = d;
    }
  }
  j["differences_from_first"] = diffs;
  json det = json::array();
  for (const auto& d : detection) {
    det.push_back({{"source", d.source},
                   {"status", d.status},
                   {"message", d.message},
                   {"circles", d.circles},
                   {"circles_recovered", d.circles_recovered},
                   {"mean_fit_rms_px", d.mean_fit_rms_px},
                   {"time_ms", d.time_ms}});
  }
  j["detection"] = det;
  return j.dump(1) + "\n";
}

CameraFile CameraFileFromCalibration(const CalibrationResult& result) {
  CameraFile f;
  f.camera = result.camera;
  f.rms_px = result.rms_px;
  f.method = ToString(result.method);
  f.views_used = result.views_used();
  f.uncertainty = result.uncertainty;
  for (const auto& v : result.views) {
    if (!v.used) f.views_rejected.push_back({v.source, v.rejection_reason});
    ViewRecord rec;
    rec.source = v.source;
    rec.used = v.used;
    rec.rejection_reason = v.rejection_reason;
    rec.rms_px = v.rms_px;
    rec.rvec = v.rvec;
    rec.tvec = v.tvec;
    f.views.push_back(rec);
  }
  if (result.board_warp_estimated) {
    // Not a field of CameraFile: the camera does not depend on it, it describes the board.
    f.extra_json = json{{"board_warp_mm", {result.board_warp_mm.x(), result.board_warp_mm.y()}},
                        {"board_warp_stddev_mm",
                         {result.board_warp_stddev_mm.x(), result.board_warp_stddev_mm.y()}}}
                       .dump();
  }
  return f;
}

cv::Mat DrawCalibrationOverlay(const cv::Mat& image, const ViewObservations& observations,
                               const ViewResult& view, double residual_scale) {
  // A 12-bit frame in a 16-bit container would be nearly black divided by 257.
  cv::Mat gray8 = image.channels() == 1 ? ToWorking8(image, MeasureGrayLevels(image)) : image;
  if (gray8.depth() == CV_16U) gray8.convertTo(gray8, CV_8U, 1.0 / 257.0);
  cv::Mat bgr;
  if (gray8.channels() == 1) {
    cv::cvtColor(gray8, bgr, cv::COLOR_GRAY2BGR);
  } else {
    bgr = gray8.clone();
  }
  const int thick =
      std::max(1, static_cast<int>(std::lround(std::max(bgr.cols, bgr.rows) / 1500.0)));
  constexpr int kShift = 4;  // sub-pixel drawing
  auto P = [](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>(std::lround(p.x() * (1 << kShift))),
                     static_cast<int>(std::lround(p.y() * (1 << kShift))));
  };
  for (const auto& c : observations.circles) {
    const EllipseParams& e = c.ellipse;
    if (e.a > 0 && e.b > 0) {
      cv::ellipse(
          bgr, P(e.center()),
          cv::Size(static_cast<int>(e.a * (1 << kShift)), static_cast<int>(e.b * (1 << kShift))),
          e.angle_rad * 180.0 / M_PI, 0, 360, cv::Scalar(0, 200, 0), thick, cv::LINE_AA, kShift);
    }
    const double arm = 4.0 * thick;
    cv::line(bgr, P(c.center_px - Eigen::Vector2d(arm, 0)),
             P(c.center_px + Eigen::Vector2d(arm, 0)), cv::Scalar(0, 0, 255), thick, cv::LINE_AA,
             kShift);
    cv::line(bgr, P(c.center_px - Eigen::Vector2d(0, arm)),
             P(c.center_px + Eigen::Vector2d(0, arm)), cv::Scalar(0, 0, 255), thick, cv::LINE_AA,
             kShift);
  }
  for (const auto& r : view.circles) {
    cv::line(bgr, P(r.observed_px), P(r.observed_px + residual_scale * r.residual_px),
             cv::Scalar(0, 255, 255), 2 * thick, cv::LINE_AA, kShift);
  }
  char legend[256];
  std::snprintf(legend, sizeof legend, "%s  rms %.4f px  residuals x%g (yellow)",
                view.source.c_str(), view.rms_px, residual_scale);
  const double font = 0.6 * thick;
  cv::putText(bgr, legend, cv::Point(10 * thick, 30 * thick), cv::FONT_HERSHEY_SIMPLEX, font,
              cv::Scalar(0, 0, 0), 4 * thick, cv::LINE_AA);
  cv::putText(bgr, legend, cv::Point(10 * thick, 30 * thick), cv::FONT_HERSHEY_SIMPLEX, font,
              cv::Scalar(255, 255, 255), thick, cv::LINE_AA);
  return bgr;
}

}  // namespace circlemetry
