#include "calibration_start.h"

#include <ceres/rotation.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <optional>
#include <set>
#include <sstream>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/camera_models.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry::internal {
namespace {

// Hartley's normalisation: the similarity moving the points' centroid to the origin and their
// mean distance from it to √2 (the identity's scale for coincident points).
Eigen::Matrix3d HartleyNormalization(const std::vector<Eigen::Vector2d>& points) {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& p : points) centroid += p;
  centroid /= static_cast<double>(std::max<size_t>(1, points.size()));
  double mean_distance = 0.0;
  for (const Eigen::Vector2d& p : points) mean_distance += (p - centroid).norm();
  mean_distance /= static_cast<double>(std::max<size_t>(1, points.size()));
  const double scale = mean_distance > 0.0 ? std::sqrt(2.0) / mean_distance : 1.0;
  Eigen::Matrix3d T = Eigen::Matrix3d::Identity();
  T(0, 0) = T(1, 1) = scale;
  T.topRightCorner<2, 1>() = -scale * centroid;
  return T;
}

// The board-to-image homography of a view: its circles' board points to their measurements.
Eigen::Matrix3d ViewHomography(const BoardSpec& board, const BundleView& view) {
  std::vector<Eigen::Vector2d> from(view.indices.size());
  for (size_t k = 0; k < from.size(); ++k) {
    const int idx = view.indices[k];
    from[k] = board.CircleCenter(idx / board.cols, idx % board.cols).head<2>();
  }
  return PlaneHomography(from, view.observed);
}

// cv::initCameraMatrix2D's estimate with aspect ratio 1, on our homographies: Zhang's closed form
// with the principal point held at `centre` and no skew. Each view's homography, moved to the
// principal point, maps the board's axes and their diagonals to pairs of directions orthogonal
// under ω = diag(1/fx², 1/fy², 1); with the directions normalised, least squares over all views
// for (1/fx², 1/fy²). NaN or ∞ when that is degenerate.
double ClosedFormFocal(const std::vector<Eigen::Matrix3d>& homographies,
                       const Eigen::Vector2d& centre) {
  Eigen::Matrix2d AtA = Eigen::Matrix2d::Zero();
  Eigen::Vector2d Atb = Eigen::Vector2d::Zero();
  for (const Eigen::Matrix3d& H : homographies) {
    Eigen::Matrix3d G = H;
    G.row(0) -= centre.x() * H.row(2);
    G.row(1) -= centre.y() * H.row(2);
    const Eigen::Vector3d pairs[2][2] = {
        {G.col(0).normalized(), G.col(1).normalized()},
        {(G.col(0) + G.col(1)).normalized(), (G.col(0) - G.col(1)).normalized()}};
    for (const auto& [p, q] : pairs) {
      const Eigen::Vector2d row(p.x() * q.x(), p.y() * q.y());
      AtA += row * row.transpose();
      Atb -= row * (p.z() * q.z());
    }
  }
  const Eigen::Vector2d inverse_squares = AtA.inverse() * Atb;
  return 0.5 * (std::sqrt(std::abs(1.0 / inverse_squares.x())) +
                std::sqrt(std::abs(1.0 / inverse_squares.y())));
}

// fx = fy from the views' homographies with the principal point at the image centre. One focal
// rather than two: on a distorted lens the two closed-form values scatter by more than any real
// aspect ratio.
std::vector<double> ClosedFormSeed(const LensModelInfo& info, const BoardSpec& board,
                                   const std::vector<BundleView>& views,
                                   const Eigen::Vector2i& image_size) {
  const Eigen::Vector2d centre(0.5 * (image_size.x() - 1), 0.5 * (image_size.y() - 1));
  std::vector<Eigen::Matrix3d> homographies;
  for (const BundleView& view : views) homographies.push_back(ViewHomography(board, view));
  double focal = ClosedFormFocal(homographies, centre);
  // A degenerate closed form (it can come out imaginary, i.e. NaN, or negative) still needs a
  // pinhole to start from; a 53° field of view is as good a guess as any.
  if (!(std::isfinite(focal) && focal > 0.0)) focal = std::max(image_size.x(), image_size.y());
  std::vector<double> p(info.num_params, 0.0);
  p[0] = p[1] = focal;
  p[2] = centre.x();
  p[3] = centre.y();
  return p;
}

// The pose (angle-axis, translation) of a board whose points map to normalised image coordinates
// (x/z, y/z) by H ∝ [r₁ r₂ t] (Zhang's decomposition): the scale from the first two columns, its
// sign putting the board's origin in front of the camera, and the rotation nearest to
// [r₁ r₂ r₁ × r₂] (its polar factor: that matrix has a positive determinant). False when H is
// degenerate.
bool PoseFromHomography(const Eigen::Matrix3d& H, double* pose) {
  double scale = 2.0 / (H.col(0).norm() + H.col(1).norm());
  if (H(2, 2) * scale < 0.0) scale = -scale;
  Eigen::Matrix3d Q;
  Q.col(0) = scale * H.col(0);
  Q.col(1) = scale * H.col(1);
  Q.col(2) = Q.col(0).cross(Q.col(1));
  if (!Q.allFinite()) return false;
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(Q, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d R = svd.matrixU() * svd.matrixV().transpose();
  ceres::RotationMatrixToAngleAxis(R.data(), pose);  // column-major, as Eigen stores it
  for (int k = 0; k < 3; ++k) pose[3 + k] = scale * H(k, 2);
  return std::all_of(pose, pose + 6, [](double x) { return std::isfinite(x); });
}

// One view's pose from the seed camera: its measurements unprojected by the seed (whose
// distortion is zero for the closed form) and the pose of their homography from the board. The
// start's first stage then fits the poses to the reprojection error, which solvePnP's own
// iterative refinement did before, at most of the seed's time. False when fewer than 4
// measurements unproject or the homography is degenerate.
bool SeedPose(const Camera& camera, const BoardSpec& board, BundleView* view) {
  std::vector<Eigen::Vector2d> board_points, normalised;
  for (size_t k = 0; k < view->indices.size(); ++k) {
    const UnprojectResult ray = camera.Unproject(view->observed[k]);
    if (!ray.ok()) continue;
    const int idx = view->indices[k];
    board_points.push_back(board.CircleCenter(idx / board.cols, idx % board.cols).head<2>());
    normalised.push_back(ray.normalized);
  }
  return board_points.size() >= 4 &&
         PoseFromHomography(PlaneHomography(board_points, normalised), view->pose);
}

// Every view's pose from the seed camera (seed in the lens model's order).
bool SeedPoses(const std::vector<double>& params, LensModelId model,
               const Eigen::Vector2i& image_size, const BoardSpec& board, int num_threads,
               std::vector<BundleView>* views, std::string* message) {
  std::optional<Camera> camera;
  try {
    camera.emplace(model, image_size.x(), image_size.y(), params);
  } catch (const std::invalid_argument& e) {
    *message = std::string("the seed is not a camera: ") + e.what();
    return false;
  }
  // One pose per index, each into its own view: the same poses on any number of threads.
  std::vector<char> ok(views->size(), 0);
  ParallelFor(
      0, static_cast<int>(views->size()),
      [&](int v) { ok[v] = SeedPose(*camera, board, &(*views)[v]); }, num_threads);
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

Eigen::Matrix3d PlaneHomography(const std::vector<Eigen::Vector2d>& from,
                                const std::vector<Eigen::Vector2d>& to) {
  const Eigen::Matrix3d T_from = HartleyNormalization(from), T_to = HartleyNormalization(to);
  Eigen::Matrix<double, 9, 9> AtA = Eigen::Matrix<double, 9, 9>::Zero();
  for (size_t k = 0; k < from.size(); ++k) {
    const Eigen::Vector3d p = T_from * from[k].homogeneous();
    const Eigen::Vector3d q = T_to * to[k].homogeneous();
    Eigen::Matrix<double, 9, 1> r;
    r << p.x(), p.y(), 1.0, 0.0, 0.0, 0.0, -q.x() * p.x(), -q.x() * p.y(), -q.x();
    AtA.selfadjointView<Eigen::Lower>().rankUpdate(r);
    r << 0.0, 0.0, 0.0, p.x(), p.y(), 1.0, -q.y() * p.x(), -q.y() * p.y(), -q.y();
    AtA.selfadjointView<Eigen::Lower>().rankUpdate(r);
  }
  // The solver reads the lower triangle, which rankUpdate filled.
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 9, 9>> eig(AtA);
  const Eigen::Matrix<double, 9, 1> h = eig.eigenvectors().col(0);
  const Eigen::Matrix3d H_normalised =
      Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(h.data());
  const Eigen::Matrix3d H = T_to.inverse() * H_normalised * T_from;
  return H / H.norm();
}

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
  if (!SeedPoses(*params, options.lens_model, image_size, board, options.num_threads, views,
                 &summary.message)) {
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
    // The earlier stages only seed the next: their minimum is biased by the parameters they hold,
    // so resolving it buys nothing. 1e-4 rather than 1e-6 saves their last steps (figueroa: the
    // poses stage 14 steps instead of 20) and the next stage needs no more.
    const bool last_stage = s + 1 == stage_fixed.size();
    bundle.function_tolerance = last_stage ? 1e-12 : 1e-4;
    bundle.parameter_tolerance = last_stage ? 1e-10 : 1e-4;
    // The last stage starts from the previous one's minimum, close to its own (the principal point
    // moves by tens of pixels, against the poses): Gauss-Newton's steps. The earlier stages start
    // far off on wide lenses and keep Ceres' damped start (undamped, stage 2 took more steps).
    bundle.near_minimum = last_stage;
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
