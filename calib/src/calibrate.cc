#include "circlemetry/calib/calibrate.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <opencv2/calib3d.hpp>
#include <set>
#include <sstream>

#include "calibrate_bundle.h"
#include "calibrate_internal.h"
#include "calibration_start.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry {

using internal::BundleOptions;
using internal::BundleView;
using internal::MeasurementModel;
using internal::OpenCvPoints;
using internal::PreparedViews;
using internal::ToOpenCvPoints;

std::string ToString(CalibrationMethod m) { return EnumName(m); }

CalibrationMethod CalibrationMethodFromString(const std::string& s) {
  return EnumFromName<CalibrationMethod>(s);
}

std::string ToString(CalibrationStatus s) { return EnumName(s); }

int CalibrationResult::views_used() const {
  return static_cast<int>(
      std::count_if(views.begin(), views.end(), [](const ViewResult& v) { return v.used; }));
}

double CalibrationResult::mean_board_distance_mm() const {
  double sum = 0.0;
  int n = 0;
  for (const auto& v : views) {
    if (!v.used) continue;
    sum += v.tvec.z();
    ++n;
  }
  return n > 0 ? sum / n : 0.0;
}

Eigen::Vector2d CircleEccentricity(const Camera& camera, const BoardSpec& board, int circle_index,
                                   const Eigen::Vector3d& rvec, const Eigen::Vector3d& tvec,
                                   int samples_per_circle) {
  const double pose[6] = {rvec.x(), rvec.y(), rvec.z(), tvec.x(), tvec.y(), tvec.z()};
  Eigen::Vector2d image_center, projected;
  if (!internal::PredictMeasurement(MeasurementModel::kDistortedImageCenter, camera, board,
                                    circle_index, pose, nullptr, samples_per_circle,
                                    &image_center) ||
      !internal::PredictMeasurement(MeasurementModel::kProjectedCenter, camera, board, circle_index,
                                    pose, nullptr, samples_per_circle, &projected)) {
    throw std::invalid_argument("CircleEccentricity: circle " + std::to_string(circle_index) +
                                " is (partly) behind the camera");
  }
  return image_center - projected;
}

namespace {

std::string SizeString(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// Validates every view against the board and the image size and keeps those with enough circles.
PreparedViews PrepareViews(const CalibrationOptions& options, const BoardSpec& board,
                           const std::vector<ViewObservations>& views,
                           const Eigen::Vector2i& image_size) {
  board.Validate("board");
  if (image_size.x() <= 0 || image_size.y() <= 0) {
    throw InputError("calibration image size " + SizeString(image_size.x(), image_size.y()) +
                     " is not positive");
  }
  PreparedViews prepared;
  prepared.rejection.resize(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    const ViewObservations& view = views[v];
    const std::string name =
        "view '" + (view.source.empty() ? std::to_string(v) : view.source) + "'";
    if (view.image_width != image_size.x() || view.image_height != image_size.y()) {
      throw InputError(name + ": image is " + SizeString(view.image_width, view.image_height) +
                       " but the calibration is for " + SizeString(image_size.x(), image_size.y()) +
                       " (all images must have the same size)");
    }
    std::set<int> seen;
    BundleView bundle;
    for (const CircleObservation& c : view.circles) {
      if (c.index < 0 || c.index >= board.NumCircles()) {
        throw InputError(name + ": circle index " + std::to_string(c.index) + " is not on the " +
                         std::to_string(board.rows) + "x" + std::to_string(board.cols) +
                         " board (does the board spec match?)");
      }
      if (!seen.insert(c.index).second) {
        throw InputError(name + ": circle " + std::to_string(c.index) + " observed twice");
      }
      if (!c.center_px.allFinite()) {
        throw InputError(name + ": circle " + std::to_string(c.index) + " has a non-finite centre");
      }
      if (!(c.weight > 0.0) || !std::isfinite(c.weight)) {
        std::ostringstream msg;
        msg << name << ": circle " << c.index << " has weight " << c.weight
            << " (weights must be finite and > 0; leave outliers and missing circles out)";
        throw InputError(msg.str());
      }
      bundle.indices.push_back(c.index);
      bundle.observed.push_back(c.center_px);
      bundle.weights.push_back(c.weight);
    }
    if (static_cast<int>(bundle.indices.size()) < options.min_circles_per_view) {
      prepared.rejection[v] = "only " + std::to_string(bundle.indices.size()) + " circles (need " +
                              std::to_string(options.min_circles_per_view) + ")";
      continue;
    }
    prepared.input_index.push_back(static_cast<int>(v));
    prepared.bundle.push_back(std::move(bundle));
  }
  if (static_cast<int>(prepared.bundle.size()) < options.min_views) {
    std::ostringstream msg;
    msg << "too few usable views: " << prepared.bundle.size() << " of " << views.size()
        << " (need at least " << options.min_views << ")";
    for (size_t v = 0; v < views.size(); ++v) {
      if (!prepared.rejection[v].empty()) {
        msg << "; '" << views[v].source << "': " << prepared.rejection[v];
      }
    }
    throw InputError(msg.str());
  }
  return prepared;
}

// Zhang's linear constraints on ω = K⁻ᵀK⁻¹ (plus zero skew) have a one-dimensional null space only
// if the board orientations vary; with parallel boards (or a single tilt axis in special cases) the
// second-smallest singular value collapses and K is not determined by the data.
double PoseDiversity(const BoardSpec& board, const PreparedViews& prepared,
                     const Eigen::Vector2i& image_size) {
  const double s = std::max(image_size.x(), image_size.y());
  const Eigen::Vector2d c(0.5 * image_size.x(), 0.5 * image_size.y());
  const Eigen::Vector2d extent = board.Extent();
  const double board_scale = std::max({extent.x(), extent.y(), 1e-9});
  std::vector<Eigen::Matrix<double, 1, 6>> rows;
  auto v_ij = [](const Eigen::Matrix3d& H, int i, int j) {
    Eigen::Matrix<double, 1, 6> v;
    v << H(0, i) * H(0, j), H(0, i) * H(1, j) + H(1, i) * H(0, j), H(1, i) * H(1, j),
        H(2, i) * H(0, j) + H(0, i) * H(2, j), H(2, i) * H(1, j) + H(1, i) * H(2, j),
        H(2, i) * H(2, j);
    return v;
  };
  for (const BundleView& view : prepared.bundle) {
    std::vector<Eigen::Vector2d> src, dst;
    for (size_t k = 0; k < view.indices.size(); ++k) {
      const int idx = view.indices[k];
      src.push_back(board.CircleCenter(idx / board.cols, idx % board.cols).head<2>() / board_scale);
      dst.push_back((view.observed[k] - c) / s);
    }
    const Eigen::Matrix3d H = internal::PlaneHomography(src, dst);
    if (!H.allFinite()) continue;
    Eigen::Matrix<double, 1, 6> a = v_ij(H, 0, 1), b = v_ij(H, 0, 0) - v_ij(H, 1, 1);
    rows.push_back(a / std::max(a.norm(), 1e-300));
    rows.push_back(b / std::max(b.norm(), 1e-300));
  }
  Eigen::Matrix<double, 1, 6> skew = Eigen::Matrix<double, 1, 6>::Zero();
  skew(1) = 1.0;
  rows.push_back(skew);
  Eigen::MatrixXd V(rows.size(), 6);
  for (size_t r = 0; r < rows.size(); ++r) V.row(r) = rows[r];
  const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(V).singularValues();
  if (sv.size() < 6 || !(sv(0) > 0)) return 0.0;
  return sv(4) / sv(0);
}

std::vector<int> FixedParamIndices(const CalibrationOptions& options) {
  std::vector<int> fixed;
  for (ParamGroup g : options.fixed_groups) {
    for (int k : ParamGroupIndices(options.lens_model, g)) fixed.push_back(k);
  }
  std::sort(fixed.begin(), fixed.end());
  fixed.erase(std::unique(fixed.begin(), fixed.end()), fixed.end());
  return fixed;
}

bool IsFixed(const CalibrationOptions& options, ParamGroup g) {
  return std::find(options.fixed_groups.begin(), options.fixed_groups.end(), g) !=
         options.fixed_groups.end();
}

// OpenCV's stopping rule for kZhang: the relative change of its parameter vector. On mrcal's
// figueroa views (186 poses, so the vector's norm is ~10⁴) stopping at 1e-8 instead of 1e-10
// moves fx by 6e-6 px and the RMS by < 1e-9 px, and takes 1.2 s of OpenCV instead of 7.5 s; see
// RunOpenCV.
constexpr double kZhangRelativeStep = 1e-8;

struct ZhangOutput {
  std::vector<double> params;
  double opencv_rms = 0.0;
};

// kZhang: cv::calibrateCamera on the measured centres, seeded with `seed` (the start) so that
// OpenCV's own solver only has to finish what it cannot reliably begin on wide lenses; poses go
// into prepared->bundle.
// cv::calibrateCamera's flags for the lens model and the fixed groups (no initial guess).
int OpenCvModelFlags(const CalibrationOptions& options) {
  const LensModelInfo& info = GetLensModelInfo(options.lens_model);
  int flags = 0;
  if (options.lens_model == LensModelId::kOpenCV8) flags |= cv::CALIB_RATIONAL_MODEL;
  const bool no_distortion = info.num_distortion == 0 || IsFixed(options, ParamGroup::kDistortion);
  if (no_distortion) {
    flags |= cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 | cv::CALIB_FIX_K4 |
             cv::CALIB_FIX_K5 | cv::CALIB_FIX_K6 | cv::CALIB_FIX_TANGENT_DIST;
  }
  if (IsFixed(options, ParamGroup::kFocal)) flags |= cv::CALIB_FIX_FOCAL_LENGTH;
  if (IsFixed(options, ParamGroup::kPrincipalPoint)) flags |= cv::CALIB_FIX_PRINCIPAL_POINT;
  return flags;
}

std::vector<double> OpenCvParams(const cv::Mat& K, const cv::Mat& dist, int num_distortion) {
  std::vector<double> p = {K.at<double>(0, 0), K.at<double>(1, 1), K.at<double>(0, 2),
                           K.at<double>(1, 2)};
  for (int k = 0; k < num_distortion; ++k) p.push_back(dist.at<double>(0, k));
  return p;
}

ZhangOutput RunOpenCV(const CalibrationOptions& options, const BoardSpec& board,
                      const Eigen::Vector2i& image_size, const std::vector<double>& seed,
                      PreparedViews* prepared) {
  const LensModelInfo& info = GetLensModelInfo(options.lens_model);
  const OpenCvPoints points = ToOpenCvPoints(board, prepared->bundle);
  const cv::Size size(image_size.x(), image_size.y());
  const int flags = cv::CALIB_USE_INTRINSIC_GUESS | OpenCvModelFlags(options);

  cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat dist = cv::Mat::zeros(1, std::max(5, info.num_distortion), CV_64F);
  K.at<double>(0, 0) = seed[0];
  K.at<double>(1, 1) = seed[1];
  K.at<double>(0, 2) = seed[2];
  K.at<double>(1, 2) = seed[3];
  for (int k = 0; k < info.num_distortion; ++k) dist.at<double>(0, k) = seed[4 + k];
  std::vector<cv::Mat> rvecs, tvecs;
  ZhangOutput out;
  // OpenCV stops when a step changes its parameter vector (intrinsics and every pose) by less
  // than kZhangRelativeStep of its norm. DBL_EPSILON there never stops before the iteration cap,
  // and each of OpenCV's iterations solves the dense normal equations of all views by SVD (~0.4 s
  // on 186 views: 36 s for the 100), while from the start the steps shrink below 1e-8 in a few.
  out.opencv_rms = cv::calibrateCamera(
      points.object, points.image, size, K, dist, rvecs, tvecs, flags,
      cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 100, kZhangRelativeStep));
  out.params = OpenCvParams(K, dist, info.num_distortion);
  for (size_t v = 0; v < prepared->bundle.size(); ++v) {
    for (int k = 0; k < 3; ++k) {
      prepared->bundle[v].pose[k] = rvecs[v].at<double>(k);
      prepared->bundle[v].pose[3 + k] = tvecs[v].at<double>(k);
    }
  }
  return out;
}

// CalibrationOptions::check_unseeded_opencv: cv::calibrateCamera as a user calls it, from its own
// initialisation with its default stopping rule. `minimum` is the seeded solve's result, which the
// run is judged against.
UnseededOpenCvRun RunUnseededOpenCV(const CalibrationOptions& options, const BoardSpec& board,
                                    const Eigen::Vector2i& image_size,
                                    const PreparedViews& prepared,
                                    const CalibrationResult& minimum) {
  UnseededOpenCvRun run;
  const int views = static_cast<int>(prepared.bundle.size());
  if (views > options.unseeded_opencv_max_views) {
    run.note = "OpenCV alone was not tried: " + std::to_string(views) +
               " views is more than unseeded_opencv_max_views (" +
               std::to_string(options.unseeded_opencv_max_views) +
               "; its dense solver grows with the cube of the views)";
    return run;
  }
  if (IsFixed(options, ParamGroup::kFocal) || IsFixed(options, ParamGroup::kPrincipalPoint)) {
    run.note =
        "OpenCV alone was not tried: holding the focal length or the principal point needs "
        "the initial guess it is meant to do without";
    return run;
  }
  const LensModelInfo& info = GetLensModelInfo(options.lens_model);
  const OpenCvPoints points = ToOpenCvPoints(board, prepared.bundle);
  cv::Mat K, dist;
  std::vector<cv::Mat> rvecs, tvecs;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    run.rms_px =
        cv::calibrateCamera(points.object, points.image, cv::Size(image_size.x(), image_size.y()),
                            K, dist, rvecs, tvecs, OpenCvModelFlags(options));
  } catch (const cv::Exception& e) {
    run.run = true;
    run.note = std::string("OpenCV alone failed: ") + e.what();
    return run;
  }
  run.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  run.run = true;
  // Its coefficient vector has at least 5 entries (8 with CALIB_RATIONAL_MODEL, set for opencv8).
  if (static_cast<int>(dist.total()) < info.num_distortion) {
    run.note = "OpenCV alone returned " + std::to_string(dist.total()) +
               " distortion coefficients, the lens model has " +
               std::to_string(info.num_distortion);
    return run;
  }
  run.params = OpenCvParams(K, dist.reshape(1, 1), info.num_distortion);

  // The minimum is flat along some directions, so parameters are compared in units of their σ;
  // without an uncertainty, to 1e-4 of the focal length.
  const std::vector<std::string> names = ParamNames(options.lens_model);
  const bool with_sigma =
      minimum.uncertainty.ok() && minimum.uncertainty.intrinsics_stddev.size() >= 4;
  std::string worst;
  double worst_ratio = 0.0, worst_px = 0.0;
  for (int i = 0; i < 4; ++i) {
    const double sigma = with_sigma ? minimum.uncertainty.intrinsics_stddev[i] : 0.0;
    const double scale = sigma > 0 ? sigma : 1e-4 * minimum.camera.params()[0];
    const double px = std::abs(run.params[i] - minimum.camera.params()[i]);
    if (px / std::max(scale, 1e-12) > worst_ratio) {
      worst_ratio = px / std::max(scale, 1e-12);
      worst_px = px;
      worst = names[i];
    }
  }
  // 1e-4 px: on noise-free residuals (~5e-5 px) a relative RMS comparison would be noise itself.
  const bool rms_reached = run.rms_px <= 1.001 * minimum.rms_px + 1e-4;
  run.reached_minimum = std::isfinite(run.rms_px) && rms_reached && worst_ratio <= 1.0;
  char away[96];
  if (with_sigma) {
    std::snprintf(away, sizeof away, "%s %.3g px (%.2gσ) away", worst.c_str(), worst_px,
                  worst_ratio);
  } else {
    std::snprintf(away, sizeof away, "%s %.3g px away", worst.c_str(), worst_px);
  }
  char buf[320];
  if (run.reached_minimum) {
    std::snprintf(buf, sizeof buf,
                  "OpenCV alone (its own start, 30 iterations) reaches the same minimum: RMS "
                  "%.4g px, the farthest of fx, fy, cx, cy %s",
                  run.rms_px, away);
  } else if (run.rms_px < minimum.rms_px) {
    // The seeded solve stopped in another, worse basin: the start failed, not OpenCV.
    std::snprintf(buf, sizeof buf,
                  "OpenCV alone (its own start, 30 iterations) finds a lower RMS, %.4g px against "
                  "%.4g px: this solve did not reach the minimum (%s)",
                  run.rms_px, minimum.rms_px, away);
  } else {
    std::snprintf(buf, sizeof buf,
                  "OpenCV alone (its own start, 30 iterations) would not have converged: it "
                  "stops at RMS %.4g px (the minimum is %.4g px), fx %.2f instead of %.2f, %s",
                  run.rms_px, minimum.rms_px, run.params[0], minimum.camera.params()[0], away);
  }
  run.note = buf;
  return run;
}

// δ per circle at the current camera, poses and board warp (nullptr = flat); false when a circle
// cannot be evaluated.
bool ComputeEccentricities(const Camera& camera, const BoardSpec& board,
                           const std::vector<BundleView>& views, const double* warp, int samples,
                           int num_threads, std::vector<std::vector<Eigen::Vector2d>>* delta) {
  delta->assign(views.size(), {});
  std::vector<std::pair<int, int>> terms;  // (view, position in the view)
  for (int v = 0; v < static_cast<int>(views.size()); ++v) {
    (*delta)[v].resize(views[v].indices.size());
    for (int k = 0; k < static_cast<int>(views[v].indices.size()); ++k) terms.emplace_back(v, k);
  }
  std::vector<char> failed(terms.size(), 0);  // per term: no two bodies write one slot
  ParallelFor(
      0, static_cast<int>(terms.size()),
      [&](int i) {
        const auto [v, k] = terms[i];
        Eigen::Vector2d center, projected;
        const int idx = views[v].indices[k];
        if (!internal::PredictMeasurement(MeasurementModel::kDistortedImageCenter, camera, board,
                                          idx, views[v].pose, warp, samples, &center) ||
            !internal::PredictMeasurement(MeasurementModel::kProjectedCenter, camera, board, idx,
                                          views[v].pose, warp, samples, &projected)) {
          failed[i] = 1;
          return;
        }
        (*delta)[v][k] = center - projected;
      },
      num_threads);
  return std::none_of(failed.begin(), failed.end(), [](char c) { return c != 0; });
}

// Fills views, rms and residuals of `result` from the solution in `prepared` (board warp `warp`,
// nullptr = flat). `at_solution`: the solver's own predictions there (BundleSummary::predicted),
// used instead of evaluating `model` again when given and complete.
void FillResiduals(const CalibrationOptions& options, const BoardSpec& board,
                   const std::vector<ViewObservations>& input, const PreparedViews& prepared,
                   MeasurementModel model, const double* warp,
                   const std::vector<Eigen::Vector2d>& at_solution, CalibrationResult* result) {
  result->views.assign(input.size(), {});
  for (size_t v = 0; v < input.size(); ++v) {
    result->views[v].source = input[v].source;
    result->views[v].rejection_reason = prepared.rejection[v];
  }
  // The predictions (for kDistortedImageCenter the costly part) one circle per index, each into
  // its own slot; the sums follow in view and circle order, so they do not depend on the threads.
  std::vector<std::pair<int, int>> terms;  // (view, position in the view)
  for (int b = 0; b < static_cast<int>(prepared.bundle.size()); ++b) {
    for (int k = 0; k < static_cast<int>(prepared.bundle[b].indices.size()); ++k) {
      terms.emplace_back(b, k);
    }
  }
  std::vector<Eigen::Vector2d> projected(terms.size()), predicted(terms.size());
  std::vector<char> ok(terms.size(), 0);
  const bool reuse = at_solution.size() == terms.size();
  ParallelFor(
      0, static_cast<int>(terms.size()),
      [&](int i) {
        const BundleView& view = prepared.bundle[terms[i].first];
        const int index = view.indices[terms[i].second];
        ok[i] = internal::PredictMeasurement(MeasurementModel::kProjectedCenter, result->camera,
                                             board, index, view.pose, warp,
                                             options.samples_per_circle, &projected[i]);
        if (reuse) {
          predicted[i] = at_solution[i];
        } else {
          ok[i] = ok[i] &&
                  internal::PredictMeasurement(model, result->camera, board, index, view.pose, warp,
                                               options.samples_per_circle, &predicted[i]);
        }
      },
      options.num_threads);
  double sum_sq = 0.0;
  int count = 0;
  size_t i = 0;
  for (size_t b = 0; b < prepared.bundle.size(); ++b) {
    const BundleView& view = prepared.bundle[b];
    ViewResult& out = result->views[prepared.input_index[b]];
    out.used = true;
    out.rvec = Eigen::Vector3d(view.pose[0], view.pose[1], view.pose[2]);
    out.tvec = Eigen::Vector3d(view.pose[3], view.pose[4], view.pose[5]);
    out.circles.resize(view.indices.size());
    double view_sq = 0.0;
    for (size_t k = 0; k < view.indices.size(); ++k, ++i) {
      CircleResidual& c = out.circles[k];
      c.index = view.indices[k];
      c.observed_px = view.observed[k];
      c.weight = view.weight(k);
      if (!ok[i]) {
        result->status = CalibrationStatus::kFailed;
        result->message = "circle " + std::to_string(c.index) + " of '" + out.source +
                          "' projects behind the camera at the solution";
        return;
      }
      c.predicted_px = predicted[i];
      c.residual_px = c.observed_px - predicted[i];
      c.eccentricity_px = predicted[i] - projected[i];
      view_sq += c.residual_px.squaredNorm();
    }
    out.rms_px = std::sqrt(view_sq / std::max<size_t>(1, view.indices.size()));
    sum_sq += view_sq;
    count += static_cast<int>(view.indices.size());
  }
  result->num_observations = count;
  result->rms_px = std::sqrt(sum_sq / std::max(1, count));
}

void Progress(const CalibrationOptions& options, const std::string& line) {
  if (options.progress) options.progress(line);
}

std::string ParamsString(const std::vector<double>& p) {
  std::ostringstream s;
  s.precision(10);
  s << "fx " << p[0] << " fy " << p[1] << " cx " << p[2] << " cy " << p[3];
  if (p.size() > 4) s << " k1 " << p[4];
  return s.str();
}

}  // namespace

void CalibrationOptions::Validate() const {
  const std::string what = "calibration options: ";
  if (samples_per_circle < 8) throw InputError(what + "samples_per_circle must be at least 8");
  if (num_threads < 0 || num_threads > 1024) {
    throw InputError(what + "num_threads must be in [0, 1024] (0 = the default count)");
  }
  if (max_iterations < 1) throw InputError(what + "max_iterations must be at least 1");
  if (!(tolerance_px > 0.0) || !std::isfinite(tolerance_px)) {
    throw InputError(what + "tolerance_px must be a positive number");
  }
  if (min_circles_per_view < 4) {
    throw InputError(what + "min_circles_per_view must be at least 4 (a homography needs them)");
  }
  if (min_views < 1) throw InputError(what + "min_views must be at least 1");
  if (unseeded_opencv_max_views < 0) {
    throw InputError(what + "unseeded_opencv_max_views must not be negative");
  }
  if (!(min_pose_diversity >= 0.0) || !std::isfinite(min_pose_diversity)) {
    throw InputError(what + "min_pose_diversity must be a non-negative number");
  }
  const LensModelInfo& info = GetLensModelInfo(lens_model);
  if (initial_params) {
    if (static_cast<int>(initial_params->size()) != info.num_params) {
      throw InputError(what + "initial_params has " + std::to_string(initial_params->size()) +
                       " values, lens model " + info.name + " needs " +
                       std::to_string(info.num_params));
    }
    for (double v : *initial_params)
      if (!std::isfinite(v))
        throw InputError(what + "initial_params holds a value that is not finite");
  } else if (IsFixed(*this, ParamGroup::kFocal)) {
    throw InputError(what + "a fixed focal length needs initial_params");
  }
}

CalibrationResult Calibrate(const CalibrationOptions& options, const BoardSpec& board,
                            const std::vector<ViewObservations>& views,
                            const Eigen::Vector2i& image_size) {
  const auto t0 = std::chrono::steady_clock::now();
  options.Validate();
  PreparedViews prepared = PrepareViews(options, board, views, image_size);
  const double diversity = PoseDiversity(board, prepared, image_size);
  Progress(options, "pose diversity " + std::to_string(diversity) + " (minimum " +
                        std::to_string(options.min_pose_diversity) + ")");
  if (!(diversity >= options.min_pose_diversity)) {
    std::ostringstream msg;
    msg << "degenerate views: the " << prepared.bundle.size()
        << " board orientations do not determine the camera matrix (pose diversity " << diversity
        << " < " << options.min_pose_diversity
        << "; boards all parallel?). Tilt the board by 20-50 degrees about different axes.";
    throw InputError(msg.str());
  }

  CalibrationResult result;
  result.method = options.method;
  const LensModelId model = options.lens_model;
  const int width = image_size.x(), height = image_size.y();

  BundleOptions bundle_options;
  bundle_options.fixed_param_indices = FixedParamIndices(options);
  bundle_options.samples_per_circle = options.samples_per_circle;
  bundle_options.offset_jacobian = options.offset_jacobian;
  bundle_options.num_threads = options.num_threads;
  bundle_options.estimate_board_warp = options.estimate_board_warp;
  // Every method's solve starts from the start's minimum (or, for iterate's later rounds, the last
  // round's) and the model's bias moves it by a fraction of a pixel.
  bundle_options.near_minimum = true;
  // The board warp (BoardWarpBasis), seeded flat; solved by every method but kZhang.
  double warp[2] = {0.0, 0.0};
  const bool with_warp = options.estimate_board_warp && options.method != CalibrationMethod::kZhang;
  double* warp_or_flat = with_warp ? warp : nullptr;

  std::vector<double> params;
  MeasurementModel final_model = MeasurementModel::kProjectedCenter;
  std::vector<Eigen::Vector2d> predicted_at_solution;  // exact: its solver's last centres

  Progress(options, "calibrating " + std::to_string(prepared.bundle.size()) + " views (" +
                        ToString(options.method) + ")");
  if (options.method == CalibrationMethod::kZhang) {
    // cv::calibrateCamera cannot weight, so kZhang is unweighted throughout (its start, residuals
    // and uncertainty too): the weights it ignores are dropped here.
    bool weighted = false;
    for (BundleView& v : prepared.bundle) {
      weighted = weighted ||
                 std::any_of(v.weights.begin(), v.weights.end(), [](double w) { return w != 1.0; });
      v.weights.clear();
    }
    if (weighted) {
      Progress(options,
               "zhang: cv::calibrateCamera cannot weight observations; their weights are ignored");
    }
  }
  if (options.method != CalibrationMethod::kMrcal) {
    const LensModelInfo& info = GetLensModelInfo(model);
    std::vector<double> seed;
    if (options.initial_params) {
      seed = *options.initial_params;
      if (static_cast<int>(seed.size()) != info.num_params) {
        throw InputError("calibration options: initial_params has " + std::to_string(seed.size()) +
                         " values, lens model " + info.name + " needs " +
                         std::to_string(info.num_params));
      }
    } else if (IsFixed(options, ParamGroup::kFocal)) {
      throw InputError("calibration options: a fixed focal length needs initial_params");
    }
    const auto start_t0 = std::chrono::steady_clock::now();
    const internal::StartSummary start = internal::SolveStart(
        options, board, image_size, bundle_options.fixed_param_indices, &seed, &prepared.bundle);
    result.start_time_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_t0).count();
    if (!start.ok) {
      result.status = CalibrationStatus::kFailed;
      result.message = "start: " + start.message;
      result.views.assign(views.size(), {});
      for (size_t v = 0; v < views.size(); ++v) result.views[v].source = views[v].source;
      return result;
    }
    result.start_params = seed;
    result.start_rms_px = start.rms_px;
    params = seed;
    Progress(options, "start: " + ParamsString(params) + " rms " + std::to_string(start.rms_px) +
                          " px (" + std::to_string(start.stages) + " stages, " +
                          std::to_string(start.iterations) + " Ceres iterations)");
  }
  if (options.method == CalibrationMethod::kZhang) {
    const ZhangOutput zhang = RunOpenCV(options, board, image_size, params, &prepared);
    Progress(options,
             "zhang: " + ParamsString(zhang.params) + " rms " + std::to_string(zhang.opencv_rms));
    params = zhang.params;
  }
  result.camera =
      options.method == CalibrationMethod::kMrcal ? Camera() : Camera(model, width, height, params);
  result.status = CalibrationStatus::kOk;

  switch (options.method) {
    case CalibrationMethod::kZhang:
      break;
    case CalibrationMethod::kIterate: {
      // Observations stay the measured centres; the bundle fits the projected centre to the
      // corrected centres (measured − δ), δ predicted at the previous solution.
      const std::vector<BundleView> measured = prepared.bundle;
      std::vector<std::vector<Eigen::Vector2d>> previous_delta, delta;
      for (const auto& v : measured)
        previous_delta.emplace_back(v.indices.size(), Eigen::Vector2d::Zero());
      IterationRecord first;
      first.iteration = 0;
      first.params = params;
      first.rms_px = result.start_rms_px;
      result.history.push_back(first);
      bool converged = false;
      for (int it = 1; it <= options.max_iterations; ++it) {
        const Camera current(model, width, height, params);
        if (!ComputeEccentricities(current, board, prepared.bundle, warp_or_flat,
                                   options.samples_per_circle, options.num_threads, &delta)) {
          result.status = CalibrationStatus::kFailed;
          result.message = "iterate: a circle's distorted image cannot be evaluated";
          break;
        }
        double max_change = 0.0, sum_offset = 0.0;
        int n = 0;
        for (size_t v = 0; v < delta.size(); ++v) {
          for (size_t k = 0; k < delta[v].size(); ++k) {
            max_change = std::max(max_change, (delta[v][k] - previous_delta[v][k]).norm());
            sum_offset += delta[v][k].norm();
            ++n;
            prepared.bundle[v].observed[k] = measured[v].observed[k] - delta[v][k];
          }
        }
        const internal::BundleSummary s = internal::SolveBundle(
            bundle_options, board, model, width, height, &params, &prepared.bundle, warp);
        result.solver_iterations += s.iterations;
        IterationRecord rec;
        rec.iteration = it;
        rec.params = params;
        rec.rms_px = std::sqrt(2.0 * s.final_cost / std::max(1, n));
        rec.max_offset_change_px = max_change;
        rec.mean_offset_px = sum_offset / std::max(1, n);
        result.history.push_back(rec);
        Progress(options, "iterate " + std::to_string(it) + ": " + ParamsString(params) +
                              " max offset change " + std::to_string(max_change) + " px");
        if (!s.converged) {
          result.status = CalibrationStatus::kFailed;
          result.message = "iterate: " + s.message;
          break;
        }
        previous_delta = delta;
        if (max_change < options.tolerance_px) {
          converged = true;
          break;
        }
      }
      for (size_t v = 0; v < measured.size(); ++v)
        prepared.bundle[v].observed = measured[v].observed;
      if (result.ok() && !converged) {
        result.status = CalibrationStatus::kNotConverged;
        result.message = "iterate: offsets still changed by more than " +
                         std::to_string(options.tolerance_px) + " px after " +
                         std::to_string(options.max_iterations) + " iterations";
      }
      final_model = MeasurementModel::kDistortedImageCenter;
      break;
    }
    case CalibrationMethod::kExact: {
      // Straight from the start: its Gauss-Newton steps (near_minimum) take the exact model's
      // bias out in the first, so a correction of the start by one eccentricity evaluation and a
      // projected-centre bundle (which the damped steps once needed) would only add to the
      // exact model's evaluations.
      BundleOptions exact = bundle_options;
      exact.model = MeasurementModel::kDistortedImageCenter;
      const internal::BundleSummary s = internal::SolveBundle(exact, board, model, width, height,
                                                              &params, &prepared.bundle, warp);
      result.solver_iterations = s.iterations;
      predicted_at_solution = s.predicted;
      if (!s.converged) {
        result.status = CalibrationStatus::kFailed;
        result.message = "exact: " + s.message;
      }
      Progress(options, "exact: " + ParamsString(params) + " (" + std::to_string(s.iterations) +
                            " Ceres iterations)");
      final_model = MeasurementModel::kDistortedImageCenter;
      break;
    }
    case CalibrationMethod::kMrcal: {
      // Seed like mrcal-calibrate-cameras' --focal, from Zhang's closed-form initialisation.
      const OpenCvPoints points = ToOpenCvPoints(board, prepared.bundle);
      const cv::Mat K0 =
          cv::initCameraMatrix2D(points.object, points.image, cv::Size(width, height), 1.0);
      const double focal = 0.5 * (K0.at<double>(0, 0) + K0.at<double>(1, 1));
      params.clear();
      const internal::MrcalRunSummary s =
          internal::RunMrcal(options, board, image_size, focal, &params, &prepared, warp);
      if (!s.ok) {
        result.status = CalibrationStatus::kFailed;
        result.message = "mrcal: " + s.message;
        result.views.assign(views.size(), {});
        for (size_t v = 0; v < views.size(); ++v) result.views[v].source = views[v].source;
        return result;
      }
      Progress(options, "mrcal: " + ParamsString(params) + " mrcal rms " +
                            std::to_string(s.mrcal_rms_per_coordinate_px) + " px/coordinate");
      break;
    }
  }
  if (params.empty() ||
      !std::all_of(params.begin(), params.end(), [](double p) { return std::isfinite(p); })) {
    result.status = CalibrationStatus::kFailed;
    result.message = "the solution is not finite";
    return result;
  }
  try {
    result.camera = Camera(model, width, height, params);
  } catch (const std::invalid_argument& e) {
    result.status = CalibrationStatus::kFailed;
    result.message = std::string("the solution is not a valid camera: ") + e.what();
    return result;
  }
  const CalibrationStatus status_before = result.status;
  const std::string message_before = result.message;
  FillResiduals(options, board, views, prepared, final_model, warp_or_flat, predicted_at_solution,
                &result);
  if (with_warp) {
    result.board_warp_estimated = true;
    result.board_warp_mm = Eigen::Vector2d(warp[0], warp[1]);
    Progress(options, "board warp " + std::to_string(warp[0]) + " / " + std::to_string(warp[1]) +
                          " mm (x / y sag at the board's centre lines)");
  }
  if (result.status == status_before) result.message = message_before;

  if (options.compute_uncertainty && result.status != CalibrationStatus::kFailed) {
    BundleOptions u = bundle_options;
    u.model = final_model;
    Eigen::Matrix2d warp_covariance = Eigen::Matrix2d::Zero();
    u.estimate_board_warp = with_warp;
    result.uncertainty = internal::EstimateUncertainty(u, board, result.camera, prepared.bundle,
                                                       warp_or_flat, &warp_covariance);
    if (with_warp && result.uncertainty.ok()) {
      result.board_warp_stddev_mm = warp_covariance.diagonal().cwiseMax(0.0).cwiseSqrt();
    }
  }
  result.solve_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // After the solve time: the check is about OpenCV, not part of the zhang solve.
  if (options.method == CalibrationMethod::kZhang && options.check_unseeded_opencv &&
      result.status != CalibrationStatus::kFailed) {
    result.unseeded_opencv = RunUnseededOpenCV(options, board, image_size, prepared, result);
    Progress(options, "zhang: " + result.unseeded_opencv.note);
  }
  return result;
}

}  // namespace circlemetry
