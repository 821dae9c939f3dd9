#include "calibration_start.h"

#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <set>
#include <sstream>

#include "circlemetry/core/camera_models.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry::internal {
namespace {

void BoardAndImagePoints(const BoardSpec& board, const BundleView& view,
                         std::vector<cv::Point3d>* object, std::vector<cv::Point2d>* image) {
  object->clear();
  image->clear();
  for (size_t k = 0; k < view.indices.size(); ++k) {
    const int idx = view.indices[k];
    const Eigen::Vector3d X = board.CircleCenter(idx / board.cols, idx % board.cols);
    object->emplace_back(X.x(), X.y(), 0.0);
    image->emplace_back(view.observed[k].x(), view.observed[k].y());
  }
}

// fx = fy from the views' homographies (Zhang's closed form with the principal point held at the
// image centre, as cv::initCameraMatrix2D solves it). One focal rather than two: on a distorted
// lens the two closed-form values scatter by more than any real aspect ratio.
std::vector<double> ClosedFormSeed(const LensModelInfo& info, const BoardSpec& board,
                                   const std::vector<BundleView>& views,
                                   const Eigen::Vector2i& image_size) {
  const OpenCvPoints points = ToOpenCvPoints(board, views);
  double focal = 0.0;
  try {
    const cv::Mat K = cv::initCameraMatrix2D(points.object, points.image,
                                             cv::Size(image_size.x(), image_size.y()), 1.0);
    focal = 0.5 * (K.at<double>(0, 0) + K.at<double>(1, 1));
  } catch (const cv::Exception&) {
    focal = 0.0;
  }
  // A degenerate closed form (it can come out imaginary, i.e. NaN, or negative) still needs a
  // pinhole to start from; a 53° field of view is as good a guess as any.
  if (!(std::isfinite(focal) && focal > 0.0)) focal = std::max(image_size.x(), image_size.y());
  std::vector<double> p(info.num_params, 0.0);
  p[0] = p[1] = focal;
  p[2] = 0.5 * (image_size.x() - 1);
  p[3] = 0.5 * (image_size.y() - 1);
  return p;
}

// Each view's pose from the seed camera. The seed's distortion (zero for the closed form) is
// OpenCV's own coefficient vector, so solvePnP models it exactly.
bool SeedPoses(const std::vector<double>& params, const LensModelInfo& info, const BoardSpec& board,
               int num_threads, std::vector<BundleView>* views, std::string* message) {
  cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
  K.at<double>(0, 0) = params[0];
  K.at<double>(1, 1) = params[1];
  K.at<double>(0, 2) = params[2];
  K.at<double>(1, 2) = params[3];
  cv::Mat dist = cv::Mat::zeros(1, std::max(5, info.num_distortion), CV_64F);
  for (int k = 0; k < info.num_distortion; ++k) dist.at<double>(0, k) = params[4 + k];
  // One pose per index, each into its own view: the same poses on any number of threads.
  std::vector<char> ok(views->size(), 0);
  ParallelFor(
      0, static_cast<int>(views->size()),
      [&](int v) {
        BundleView& view = (*views)[v];
        std::vector<cv::Point3d> object;
        std::vector<cv::Point2d> image;
        BoardAndImagePoints(board, view, &object, &image);
        cv::Mat rvec, tvec;
        try {
          ok[v] = cv::solvePnP(object, image, K, dist, rvec, tvec, false, cv::SOLVEPNP_ITERATIVE);
        } catch (const cv::Exception&) {
          ok[v] = 0;
        }
        if (!ok[v] || rvec.total() != 3 || tvec.total() != 3) {
          ok[v] = 0;
          return;
        }
        rvec.convertTo(rvec, CV_64F);
        tvec.convertTo(tvec, CV_64F);
        for (int k = 0; k < 3; ++k) {
          view.pose[k] = rvec.at<double>(k);
          view.pose[3 + k] = tvec.at<double>(k);
        }
      },
      num_threads);
  for (size_t v = 0; v < views->size(); ++v) {
    if (!ok[v]) {
      *message = "no pose for view " + std::to_string(v) + " from the seed camera";
      return false;
    }
  }
  return true;
}

std::string StageString(int stage, const std::vector<double>& p, double rms, int iterations) {
  std::ostringstream s;
  s.precision(10);
  s << "start stage " << stage << ": fx " << p[0] << " fy " << p[1] << " cx " << p[2] << " cy "
    << p[3];
  if (p.size() > 4) s << " k1 " << p[4];
  s << " rms " << rms << " px (" << iterations << " Ceres iterations)";
  return s.str();
}

}  // namespace

OpenCvPoints ToOpenCvPoints(const BoardSpec& board, const std::vector<BundleView>& views) {
  OpenCvPoints out;
  for (const BundleView& view : views) {
    std::vector<cv::Point3f> obj;
    std::vector<cv::Point2f> img;
    for (size_t k = 0; k < view.indices.size(); ++k) {
      const int idx = view.indices[k];
      const Eigen::Vector3d X = board.CircleCenter(idx / board.cols, idx % board.cols);
      obj.emplace_back(static_cast<float>(X.x()), static_cast<float>(X.y()), 0.0f);
      img.emplace_back(static_cast<float>(view.observed[k].x()),
                       static_cast<float>(view.observed[k].y()));
    }
    out.object.push_back(std::move(obj));
    out.image.push_back(std::move(img));
  }
  return out;
}

StartSummary SolveStart(const CalibrationOptions& options, const BoardSpec& board,
                        const Eigen::Vector2i& image_size,
                        const std::vector<int>& fixed_param_indices, std::vector<double>* params,
                        std::vector<BundleView>* views) {
  StartSummary summary;
  const LensModelInfo& info = GetLensModelInfo(options.lens_model);
  if (params->empty()) *params = ClosedFormSeed(info, board, *views, image_size);
  if (static_cast<int>(params->size()) != info.num_params) {
    summary.message = "the seed has " + std::to_string(params->size()) + " values, lens model " +
                      info.name + " needs " + std::to_string(info.num_params);
    return summary;
  }
  if (!SeedPoses(*params, info, board, options.num_threads, views, &summary.message)) {
    return summary;
  }

  // The stages' free parameters grow; the user's fixed parameters are fixed in all of them.
  const std::set<int> user_fixed(fixed_param_indices.begin(), fixed_param_indices.end());
  const std::vector<int> centre = {2, 3};
  std::vector<int> distortion;
  for (int k = 4; k < info.num_params; ++k) distortion.push_back(k);
  std::vector<std::set<int>> stage_fixed;
  auto with = [&](std::initializer_list<const std::vector<int>*> groups) {
    std::set<int> s = user_fixed;
    for (const auto* g : groups) s.insert(g->begin(), g->end());
    return s;
  };
  // Poses on the closed-form pinhole first, then the focal lengths with the distortion, the
  // principal point last. On a wide lens the pinhole fits the centres to 60-90 px, and a pinhole
  // stage that frees the focal lengths or the principal point then explains the distortion with
  // them: on 10 of mrcal's figueroa views it walked to fx 5 px, cx 4019 px, from where the full
  // model never came back (CalibrationStart.ConvergesOnFewViewsOfAWideLens). The distortion about
  // the image centre explains most of it; the principal point then only refines.
  const std::vector<int> focal = {0, 1};
  for (const std::set<int>& fixed :
       {with({&focal, &centre, &distortion}), with({&centre}), with({})}) {
    // A stage that frees nothing new (a pinhole model, fixed groups) is left out.
    if (stage_fixed.empty() || stage_fixed.back() != fixed) stage_fixed.push_back(fixed);
  }

  BundleOptions bundle;
  bundle.model = MeasurementModel::kProjectedCenter;
  bundle.num_threads = options.num_threads;
  bundle.samples_per_circle = options.samples_per_circle;
  // The pinhole stages are far from the final answer on a strongly distorted lens and take more
  // steps than a refinement; a stage that runs out still leaves a better start for the next.
  bundle.max_iterations = 200;
  int num_points = 0;
  for (const BundleView& v : *views) num_points += static_cast<int>(v.indices.size());

  BundleSummary last;
  for (size_t s = 0; s < stage_fixed.size(); ++s) {
    bundle.fixed_param_indices.assign(stage_fixed[s].begin(), stage_fixed[s].end());
    // The pinhole stages only seed the next: their minimum is biased by the distortion they
    // leave out, so resolving it to 1e-12 buys nothing.
    const bool last_stage = s + 1 == stage_fixed.size();
    bundle.function_tolerance = last_stage ? 1e-12 : 1e-6;
    bundle.parameter_tolerance = last_stage ? 1e-10 : 1e-6;
    // While the distortion is held at zero the lens model is a pinhole: solving it as one
    // differentiates 10 parameters per residual instead of up to 18, most of the stage's cost.
    const bool as_pinhole = !last_stage && info.num_distortion > 0 &&
                            std::all_of(distortion.begin(), distortion.end(), [&](int k) {
                              return stage_fixed[s].count(k) && (*params)[k] == 0.0;
                            });
    if (as_pinhole) {
      std::vector<double> core(params->begin(), params->begin() + 4);
      BundleOptions pinhole = bundle;
      pinhole.fixed_param_indices.clear();
      for (int k : stage_fixed[s]) {
        if (k < 4) pinhole.fixed_param_indices.push_back(k);
      }
      last = SolveBundle(pinhole, board, LensModelId::kPinhole, image_size.x(), image_size.y(),
                         &core, views, nullptr);
      std::copy(core.begin(), core.end(), params->begin());
    } else {
      last = SolveBundle(bundle, board, options.lens_model, image_size.x(), image_size.y(), params,
                         views, nullptr);
    }
    const BundleSummary& b = last;
    ++summary.stages;
    summary.iterations += b.iterations;
    summary.rms_px = std::sqrt(2.0 * b.final_cost / std::max(1, num_points));
    if (options.progress) {
      options.progress(StageString(static_cast<int>(s) + 1, *params, summary.rms_px, b.iterations));
    }
    if (!std::all_of(params->begin(), params->end(), [](double p) { return std::isfinite(p); })) {
      summary.message = "stage " + std::to_string(s + 1) + " of the start diverged";
      return summary;
    }
  }
  // Only the last stage must converge: an earlier one that stops short still hands the next a
  // better start than its own.
  if (!last.converged) {
    summary.message = "the start's bundle adjustment: " + last.message;
    return summary;
  }
  summary.ok = true;
  return summary;
}

}  // namespace circlemetry::internal
