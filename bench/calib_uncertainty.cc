// Monte Carlo check of the projection uncertainty (uncertainty.h, docs/calibration.md#uncertainty).
//
// A known camera (paper mild, 1/4 scale) sees a 9×12 board in `views` poses; every trial adds
// Gaussian noise of σ = `noise` px to each observed centre (the method's own measurement: the
// centre of the circle's distorted image for iterate / exact, the projected centre for zhang /
// mrcal) and recalibrates. At the image centre and the four corners, the point p at the mean board
// distance on the true camera's ray is followed two ways:
//   mrcal's rule     p into each true board frame, back with the recovered poses, averaged over
//                    the views, projected with the recovered intrinsics;
//   intrinsics only  p held in the camera frame, projected with the recovered intrinsics.
// Each rule's predicted σ (the trials' mean predicted covariance) is compared with the observed
// spread of its own projections; σ is √(trace / 2) of a 2×2 covariance, "worst" its largest
// eigenvalue's root. Target: predicted / observed within 0.8–1.25 for mrcal's rule at the centre
// and the corners. A sample of N trials estimates σ to about ±1/√(2N) per coordinate.
//
//   bench_calib_uncertainty [--method exact,mrcal|all|<one>] [--trials 100] [--noise 0.1]
//                           [--views 20] [--seed 1]
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../calib/src/calibrate_bundle.h"  // to time the uncertainty alone
#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/calib/uncertainty.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;
using Clock = std::chrono::steady_clock;

namespace {

struct Args {
  std::vector<CalibrationMethod> methods = {CalibrationMethod::kExact, CalibrationMethod::kMrcal};
  int trials = 100;
  double noise = 0.1;
  int views = 20;
  uint64_t seed = 1;
};

[[noreturn]] void Usage(const std::string& why) {
  std::fprintf(stderr,
               "error: bench_calib_uncertainty: %s\nusage: bench_calib_uncertainty [--method "
               "exact,mrcal|all|zhang|iterate|exact|mrcal] [--trials N] [--noise PX] [--views N] "
               "[--seed S]\n",
               why.c_str());
  std::exit(2);
}

Args Parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string key = argv[i];
    if (i + 1 >= argc) Usage(key + " needs a value");
    const std::string value = argv[++i];
    if (key == "--method") {
      a.methods.clear();
      std::stringstream list(value == "all" ? "zhang,iterate,exact,mrcal" : value);
      std::string m;
      while (std::getline(list, m, ',')) {
        try {
          a.methods.push_back(CalibrationMethodFromString(m));
        } catch (const std::exception& e) {
          Usage(e.what());
        }
      }
    } else if (key == "--trials") {
      a.trials = std::atoi(value.c_str());
      if (a.trials < 3 || a.trials > 100000) Usage("--trials must be in 3..100000");
    } else if (key == "--noise") {
      a.noise = std::atof(value.c_str());
      if (!(a.noise > 0.0 && a.noise < 10.0)) Usage("--noise must be in (0, 10) px");
    } else if (key == "--views") {
      a.views = std::atoi(value.c_str());
      if (a.views < 4 || a.views > 200) Usage("--views must be in 4..200");
    } else if (key == "--seed") {
      a.seed = std::strtoull(value.c_str(), nullptr, 10);
    } else {
      Usage("unknown option " + key);
    }
  }
  return a;
}

struct Scene {
  Camera camera;
  BoardSpec board;
  std::vector<synth::RigidPose> poses;
};

std::vector<ViewObservations> Observe(const Scene& s, bool image_centres, double noise_px,
                                      std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, noise_px);
  std::vector<ViewObservations> views;
  const auto centers = s.board.CircleCenters();
  for (size_t v = 0; v < s.poses.size(); ++v) {
    ViewObservations obs;
    obs.source = "view" + std::to_string(v);
    obs.image_width = s.camera.width();
    obs.image_height = s.camera.height();
    for (int i = 0; i < s.board.NumCircles(); ++i) {
      const Circle3d c = CircleOnPlane(s.poses[v].R, s.poses[v].t, centers[i], s.board.radius_mm());
      CircleObservation co;
      co.index = i;
      co.center_px = image_centres ? DistortedImageCenter(s.camera, c, 64)
                                   : ProjectedCircleCenter(s.camera, c);
      co.center_px += Eigen::Vector2d(normal(*rng), normal(*rng));
      obs.circles.push_back(co);
    }
    views.push_back(obs);
  }
  return views;
}

Eigen::Matrix2d SampleCovariance(const std::vector<Eigen::Vector2d>& x) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& q : x) mean += q / x.size();
  Eigen::Matrix2d c = Eigen::Matrix2d::Zero();
  for (const auto& q : x) c += (q - mean) * (q - mean).transpose() / (x.size() - 1.0);
  return c;
}

double Rms(const Eigen::Matrix2d& c) { return std::sqrt(0.5 * c.trace()); }
double Worst(const Eigen::Matrix2d& c) {
  return std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(c).eigenvalues()(1));
}

bool RunMethod(const Args& args, const Scene& s, CalibrationMethod method) {
  const auto where = ImageCentreAndCorners(s.camera);
  double depth = 0.0;
  for (const auto& T : s.poses) depth += T.t.z() / s.poses.size();
  std::vector<Eigen::Vector3d> points;
  for (const auto& w : where) {
    const Eigen::Vector2d ray = s.camera.Unproject(w.second).normalized;
    points.emplace_back(ray.x() * depth, ray.y() * depth, depth);
  }
  const size_t L = where.size();
  std::vector<std::vector<Eigen::Vector2d>> q_mrcal(L), q_fixed(L);
  std::vector<Eigen::Matrix2d> pred_mrcal(L, Eigen::Matrix2d::Zero()), pred_fixed = pred_mrcal;
  double sigma_sum = 0.0, solve_s = 0.0, covariance_s = 0.0, heat_map_s = 0.0;
  int used = 0, failed = 0;
  std::mt19937_64 rng(args.seed);
  const bool image_centres =
      method == CalibrationMethod::kIterate || method == CalibrationMethod::kExact;
  CalibrationOptions options;
  options.method = method;
  const Eigen::Vector2i size(s.camera.width(), s.camera.height());
  for (int t = 0; t < args.trials; ++t) {
    const auto views = Observe(s, image_centres, args.noise, &rng);
    const CalibrationResult r = Calibrate(options, s.board, views, size);
    if (!r.ok() || !r.uncertainty.ok() || r.uncertainty.projection.size() != L) {
      ++failed;
      continue;
    }
    if (t == 0) {
      // The uncertainty's own cost (covariance + centre and corners), fastest of five: timing the
      // whole solve with and without it would drown it in the solver's own variation.
      internal::BundleOptions bo;
      bo.model = image_centres ? internal::MeasurementModel::kDistortedImageCenter
                               : internal::MeasurementModel::kProjectedCenter;
      std::vector<internal::BundleView> bundle;
      for (const ViewResult& v : r.views) {
        if (!v.used) continue;
        internal::BundleView b;
        for (const CircleResidual& c : v.circles) {
          b.indices.push_back(c.index);
          b.observed.push_back(c.observed_px);
        }
        for (int k = 0; k < 3; ++k) {
          b.pose[k] = v.rvec(k);
          b.pose[3 + k] = v.tvec(k);
        }
        bundle.push_back(b);
      }
      std::vector<Eigen::Vector2d> grid;  // a heat map's worth of pixels
      for (int y = 0; y < 48; ++y) {
        for (int x = 0; x < 64; ++x) {
          grid.emplace_back((x + 0.5) * s.camera.width() / 64.0 - 0.5,
                            (y + 0.5) * s.camera.height() / 48.0 - 0.5);
        }
      }
      covariance_s = heat_map_s = 1e9;
      for (int k = 0; k < 5; ++k) {
        const auto t0 = Clock::now();
        internal::EstimateUncertainty(bo, s.board, r.camera, bundle);
        const auto t1 = Clock::now();
        ProjectionUncertaintyAtPixels(r, grid, depth);
        const auto t2 = Clock::now();
        covariance_s = std::min(covariance_s, std::chrono::duration<double>(t1 - t0).count());
        heat_map_s = std::min(heat_map_s, std::chrono::duration<double>(t2 - t1).count());
      }
      solve_s = r.solve_time_s;
    }
    ++used;
    sigma_sum += r.uncertainty.sigma_px;
    std::vector<synth::RigidPose> recovered;
    for (const ViewResult& v : r.views) {
      if (v.used) recovered.push_back(synth::RigidPose::FromRvecTvec(v.rvec, v.tvec));
    }
    for (size_t i = 0; i < L; ++i) {
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (size_t v = 0; v < recovered.size(); ++v) {
        mean += recovered[v] * (s.poses[v].Inverse() * points[i]) / recovered.size();
      }
      q_mrcal[i].push_back(*r.camera.Project(mean));
      q_fixed[i].push_back(*r.camera.Project(points[i]));
      pred_mrcal[i] += r.uncertainty.projection[i].covariance;
      pred_fixed[i] += r.uncertainty.projection[i].intrinsics_only_covariance;
    }
  }
  std::printf(
      "\n%s: %d trials (%d failed), %d views x %d circles, noise %.3f px, estimated sigma "
      "%.4f px, depth %.0f mm\n",
      ToString(method).c_str(), used, failed, args.views, s.board.NumCircles(), args.noise,
      used ? sigma_sum / used : 0.0, depth);
  std::printf(
      "time: calibration %.0f ms, of which the uncertainty %.1f ms; 64x48 pixels of a "
      "heat map %.1f ms\n",
      1e3 * solve_s, 1e3 * covariance_s, 1e3 * heat_map_s);
  if (used < 3) return false;
  std::printf("%-13s | %-36s | %-36s\n", "", "mrcal's rule (px)", "intrinsics only (px)");
  std::printf("%-13s | %8s %8s %6s %10s | %8s %8s %6s %10s\n", "where", "pred", "observed", "ratio",
              "worst r", "pred", "observed", "ratio", "worst r");
  bool in_target = true;
  for (size_t i = 0; i < L; ++i) {
    const Eigen::Matrix2d pm = pred_mrcal[i] / used, om = SampleCovariance(q_mrcal[i]);
    const Eigen::Matrix2d pf = pred_fixed[i] / used, of = SampleCovariance(q_fixed[i]);
    const double ratio = Rms(pm) / Rms(om);
    in_target = in_target && ratio >= 0.8 && ratio <= 1.25;
    std::printf("%-13s | %8.5f %8.5f %6.3f %10.3f | %8.5f %8.5f %6.3f %10.3f\n",
                where[i].first.c_str(), Rms(pm), Rms(om), ratio, Worst(pm) / Worst(om), Rms(pf),
                Rms(of), Rms(pf) / Rms(of), Worst(pf) / Worst(of));
  }
  std::printf("mrcal's rule predicted/observed within 0.8-1.25 everywhere: %s\n",
              in_target ? "yes" : "NO");
  return in_target;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = Parse(argc, argv);
  Scene s;
  s.camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  s.board.rows = 9;
  s.board.cols = 12;
  s.board.spacing_mm = 12.0;
  s.board.diameter_mm = 6.0;
  synth::BoardPoseSamplingOptions o;
  o.min_tilt_deg = 10.0;
  o.max_tilt_deg = 50.0;
  s.poses = synth::SampleBoardPoses(s.camera, s.board, args.views, args.seed, o);
  std::printf("bench_calib_uncertainty: camera paper_mild_quarter %dx%d, board %dx%d @ %.0f mm\n",
              s.camera.width(), s.camera.height(), s.board.rows, s.board.cols, s.board.spacing_mm);
  bool ok = true;
  for (CalibrationMethod m : args.methods) ok = RunMethod(args, s, m) && ok;
  return ok ? 0 : 1;
}
