// A small exact renderer of circle-grid boards for the detection tests and benches (header-only so
// bench/ can share it): every pixel is the area fraction of the pixel covered by the board circles,
// computed on S×S antialiased sub-samples where an edge passes through it, then optionally blurred
// (symmetric Gaussian), noised and quantised. It goes through the real Camera model, so lens
// distortion bends the circles exactly as calibration models it.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "circlemetry/calib/board.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/camera.h"
#include "circlemetry/core/conic.h"

namespace circlemetry::testing {

struct DiscRenderSettings {
  double background = 200, foreground = 40;  // 8-bit DN (×257 for 16 bit)
  double blur_sigma_px = 0.8;
  double noise_sigma = 0.0;  // DN, before quantisation
  int depth = CV_8U;         // CV_8U or CV_16U
  int supersample = 8;
  unsigned seed = 1;
};

// Pose of the board: X_cam = R · X_board + t (mm).
struct BoardPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t{0, 0, 500};
};

inline BoardPose MakePose(double rx_deg, double ry_deg, double rz_deg, const Eigen::Vector3d& t) {
  const double d = M_PI / 180;
  BoardPose p;
  p.R = (Eigen::AngleAxisd(rz_deg * d, Eigen::Vector3d::UnitZ()) *
         Eigen::AngleAxisd(ry_deg * d, Eigen::Vector3d::UnitY()) *
         Eigen::AngleAxisd(rx_deg * d, Eigen::Vector3d::UnitX()))
            .toRotationMatrix();
  p.t = t;
  return p;
}

// Pose that puts the board centre at distance `z` on the optical axis, tilted.
inline BoardPose CenteredPose(const BoardSpec& board, double rx, double ry, double rz, double z,
                              const Eigen::Vector2d& offset = {0, 0}) {
  BoardPose p = MakePose(rx, ry, rz, Eigen::Vector3d::Zero());
  const Eigen::Vector2d ext = board.Extent();
  const Eigen::Vector3d mid(0.5 * ext.x(), 0.5 * ext.y(), 0);
  p.t = Eigen::Vector3d(offset.x(), offset.y(), z) - p.R * mid;
  return p;
}

inline Eigen::Matrix3d NormalizedHomography(const BoardPose& pose) {
  Eigen::Matrix3d H;
  H << pose.R.col(0), pose.R.col(1), pose.t;
  return H;
}

// Centres of the circles' images as a contour-fit measures them (exact ellipse centres without
// distortion), row-major.
inline std::vector<Eigen::Vector2d> TrueEllipseCenters(const Camera& cam, const BoardSpec& board,
                                                       const BoardPose& pose) {
  std::vector<Eigen::Vector2d> out;
  for (const Eigen::Vector3d& c : board.CircleCenters()) {
    if (cam.model() == LensModelId::kPinhole) {
      Eigen::Matrix3d Hc;
      Hc << pose.R.col(0), pose.R.col(1), pose.R * c + pose.t;
      out.push_back(ConicCenter(ImageOfCircle(cam.K() * Hc, board.radius_mm())));
    } else {
      const Circle3d circle = CircleOnPlane(pose.R, pose.t, c, board.radius_mm());
      out.push_back(DistortedImageCenter(cam, circle, 720));
    }
  }
  return out;
}

inline cv::Mat RenderDiscBoard(const Camera& cam, const BoardSpec& board, const BoardPose& pose,
                               const DiscRenderSettings& s = {}) {
  const Eigen::Matrix3d Hn_inv = NormalizedHomography(pose).inverse();
  const Eigen::Matrix3d K_inv = cam.K().inverse();
  const bool pinhole = cam.model() == LensModelId::kPinhole;
  const double sp = board.spacing_mm, r = board.radius_mm();
  // Board y of one row and x of one column step: circle (i, j) is at x(i, 0) + j·col_step.
  const bool staggered = board.pattern != BoardPattern::kSymmetricCircles;
  const bool hex = board.pattern == BoardPattern::kHexagonalCircles;
  const double row_step = hex ? 0.5 * std::sqrt(3.0) * sp : sp;
  const double col_step = hex ? sp : (staggered ? 2 * sp : sp);
  // Pixel → board plane (X, Y); NaN when the ray misses the plane or cannot be undistorted.
  auto to_board = [&](double u, double v) -> Eigen::Vector2d {
    Eigen::Vector3d x;
    if (pinhole) {
      x = K_inv * Eigen::Vector3d(u, v, 1);
    } else {
      const UnprojectResult un = cam.Unproject({u, v}, 1e-9, 30);
      if (!un.ok()) return Eigen::Vector2d::Constant(NAN);
      x << un.normalized, 1;
    }
    const Eigen::Vector3d b = Hn_inv * x;
    return b.head<2>() / b.z();
  };
  // Signed distance (board mm) to the nearest circle; negative inside.
  auto distance = [&](const Eigen::Vector2d& p) {
    double best = 1e30;
    const int i0 = int(std::lround(p.y() / row_step));
    for (int i = std::max(0, i0 - 1); i <= std::min(board.rows - 1, i0 + 1); ++i) {
      const double jx = (p.x() - board.CircleCenter(i, 0).x()) / col_step;
      const int j0 = int(std::lround(jx));
      for (int j = std::max(0, j0 - 1); j <= std::min(board.cols - 1, j0 + 1); ++j) {
        const Eigen::Vector3d c = board.CircleCenter(i, j);
        best = std::min(best, std::hypot(p.x() - c.x(), p.y() - c.y()) - r);
      }
    }
    return best;
  };
  cv::Mat cover(cam.height(), cam.width(), CV_32F, cv::Scalar(0));
  const int S = std::max(1, s.supersample);
  cv::parallel_for_(cv::Range(0, cam.height()), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      float* out = cover.ptr<float>(y);
      for (int x = 0; x < cam.width(); ++x) {
        const Eigen::Vector2d p = to_board(x, y);
        if (!std::isfinite(p.x())) continue;
        const double d = distance(p);
        if (d > 2 * r + sp) continue;  // cheap early out far from every circle
        // Local pixel → board Jacobian (central differences keep the sub-sample map second-order).
        const Eigen::Vector2d pu = to_board(x + 0.5, y), mu = to_board(x - 0.5, y);
        const Eigen::Vector2d pv = to_board(x, y + 0.5), mv = to_board(x, y - 0.5);
        Eigen::Matrix2d J;
        J.col(0) = pu - mu;
        J.col(1) = pv - mv;
        const double px_size = std::sqrt(std::abs(J.determinant()));
        if (d > 1.5 * px_size) continue;
        if (d < -1.5 * px_size) {
          out[x] = 1;
          continue;
        }
        double acc = 0;
        for (int sy = 0; sy < S; ++sy) {
          for (int sx = 0; sx < S; ++sx) {
            const double du = (sx + 0.5) / S - 0.5, dv = (sy + 0.5) / S - 0.5;
            const Eigen::Vector2d q =
                pinhole ? to_board(x + du, y + dv) : p + J * Eigen::Vector2d(du, dv);
            const double ds = distance(q);
            // Pixels from board mm with the mean scale: the ramp is centred on the edge whatever
            // its width, so the anisotropy of a tilted board only changes the ramp's width.
            const double dpx = ds / px_size;
            acc += std::clamp(0.5 - dpx * S, 0.0, 1.0);
          }
        }
        out[x] = float(acc / (S * S));
      }
    }
  });
  cv::Mat img = s.background + (s.foreground - s.background) * cover;
  if (s.blur_sigma_px > 0) {
    const int k = 2 * int(std::ceil(4 * s.blur_sigma_px)) + 1;
    cv::GaussianBlur(img, img, cv::Size(k, k), s.blur_sigma_px, s.blur_sigma_px,
                     cv::BORDER_REPLICATE);
  }
  const double scale = s.depth == CV_16U ? 257.0 : 1.0;
  img *= scale;
  if (s.noise_sigma > 0) {
    cv::Mat noise(img.size(), CV_32F);
    cv::theRNG().state = s.seed;
    cv::randn(noise, 0, s.noise_sigma * scale);
    img += noise;
  }
  cv::Mat out;
  img.convertTo(out, s.depth);  // rounds and saturates
  return out;
}

}  // namespace circlemetry::testing
