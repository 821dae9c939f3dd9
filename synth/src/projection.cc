#include "circlemetry/synth/projection.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <stdexcept>
#include <string>

namespace circlemetry::synth {
namespace {

double DistanceToChord(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                       const Eigen::Vector2d& b) {
  const Eigen::Vector2d d = b - a;
  const double len2 = d.squaredNorm();
  if (len2 == 0.0) return (p - a).norm();
  const double s = std::clamp((p - a).dot(d) / len2, 0.0, 1.0);
  return (p - (a + s * d)).norm();
}

}  // namespace

RigidPose RigidPose::FromRvecTvec(const Eigen::Vector3d& rvec, const Eigen::Vector3d& tvec) {
  cv::Mat r(3, 1, CV_64F), R;
  for (int i = 0; i < 3; ++i) r.at<double>(i) = rvec[i];
  cv::Rodrigues(r, R);
  RigidPose pose;
  cv::cv2eigen(R, pose.R);
  pose.t = tvec;
  return pose;
}

Eigen::Vector3d RigidPose::Rvec() const {
  cv::Mat Rm, r;
  cv::eigen2cv(R, Rm);
  cv::Rodrigues(Rm, r);
  return {r.at<double>(0), r.at<double>(1), r.at<double>(2)};
}

std::vector<double> AdaptiveParameters(const std::vector<ImageCurve>& curves,
                                       const CurveSamplingOptions& options) {
  options.Validate();
  struct Node {
    double a, b;
    int depth;
  };
  std::vector<double> params = {0.0};
  auto chord_ok = [&](double a, double b) {
    for (const ImageCurve& c : curves) {
      const Eigen::Vector2d pa = c(a), pb = c(b);
      for (double f : {0.25, 0.5, 0.75}) {
        if (DistanceToChord(c(a + f * (b - a)), pa, pb) > options.max_chord_error_px) return false;
      }
    }
    return true;
  };
  std::vector<Node> stack;
  for (int i = options.min_segments - 1; i >= 0; --i) {
    stack.push_back({static_cast<double>(i) / options.min_segments,
                     static_cast<double>(i + 1) / options.min_segments, 0});
  }
  // Depth-first, left half first: parameters come out in increasing order.
  while (!stack.empty()) {
    const Node n = stack.back();
    stack.pop_back();
    if (n.depth >= options.max_depth || chord_ok(n.a, n.b)) {
      params.push_back(n.b);
      continue;
    }
    const double m = 0.5 * (n.a + n.b);
    stack.push_back({m, n.b, n.depth + 1});
    stack.push_back({n.a, m, n.depth + 1});
  }
  return params;
}

Eigen::Vector2d ProjectPoint(const Camera& camera, const Eigen::Vector3d& p_cam, const char* what) {
  const auto px = camera.Project(p_cam);
  if (!px) {
    throw std::invalid_argument(std::string(what) + " is not in front of the camera (z = " +
                                std::to_string(p_cam.z()) + " mm)");
  }
  return *px;
}

void AppendProjectedCurve(const Camera& camera, const SpaceCurve& curve,
                          const CurveSamplingOptions& options, Polygon* out) {
  const ImageCurve image = [&](double s) { return ProjectPoint(camera, curve(s), "curve point"); };
  const std::vector<double> s = AdaptiveParameters({image}, options);
  for (size_t i = 0; i + 1 < s.size(); ++i) out->push_back(image(s[i]));
}

Polygon ProjectCircle3d(const Camera& camera, const Eigen::Vector3d& center,
                        const Eigen::Vector3d& normal, double radius,
                        const CurveSamplingOptions& options) {
  const Eigen::Vector3d n = normal.normalized();
  const Eigen::Vector3d e1 = n.unitOrthogonal();
  const Eigen::Vector3d e2 = n.cross(e1);
  CurveSamplingOptions o = options;
  o.min_segments = std::max(o.min_segments, 64);  // a whole turn: start dense enough to be safe
  Polygon poly;
  AppendProjectedCurve(
      camera,
      [&](double s) {
        const double a = 2.0 * M_PI * s;
        return Eigen::Vector3d(center + radius * (std::cos(a) * e1 + std::sin(a) * e2));
      },
      o, &poly);
  return poly;
}

std::vector<Polygon> ProjectPrism(const Camera& camera, const RigidPose& pose,
                                  const Profile2d& profile, double z_begin, double z_end,
                                  const CurveSamplingOptions& options) {
  // Dense local samples of the profile, shared by both end faces so lateral quads line up;
  // piece_of[i] remembers which smooth piece sample i starts.
  std::vector<Eigen::Vector2d> local;
  std::vector<int> piece_of;
  for (size_t k = 0; k < profile.pieces.size(); ++k) {
    const auto& piece = profile.pieces[k];
    std::vector<ImageCurve> curves;
    for (double z : {z_begin, z_end}) {
      curves.push_back([&, z](double s) {
        const Eigen::Vector2d q = piece(s);
        return ProjectPoint(camera, pose * Eigen::Vector3d(q.x(), q.y(), z), "prism point");
      });
    }
    const std::vector<double> s = AdaptiveParameters(curves, options);
    for (size_t i = 0; i + 1 < s.size(); ++i) {
      local.push_back(piece(s[i]));
      piece_of.push_back(static_cast<int>(k));
    }
  }
  const size_t n = local.size();
  if (n < 3) throw std::invalid_argument("prism profile has fewer than 3 points");
  double twice_area = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector2d& a = local[i];
    const Eigen::Vector2d& b = local[(i + 1) % n];
    twice_area += a.x() * b.y() - a.y() * b.x();
  }
  const double orientation = twice_area > 0.0 ? 1.0 : -1.0;  // +1: counter-clockwise in (x, y)

  const Eigen::Vector3d camera_in_local = pose.Inverse().t;
  auto faces_camera = [&](const Eigen::Vector3d& point, const Eigen::Vector3d& outward) {
    return outward.dot(camera_in_local - point) > 0.0;
  };

  std::vector<Polygon> polygons;
  std::vector<Eigen::Vector2d> image_begin(n), image_end(n);
  for (size_t i = 0; i < n; ++i) {
    image_begin[i] =
        ProjectPoint(camera, pose * Eigen::Vector3d(local[i].x(), local[i].y(), z_begin));
    image_end[i] = ProjectPoint(camera, pose * Eigen::Vector3d(local[i].x(), local[i].y(), z_end));
  }
  const double dz = z_end - z_begin;
  const Eigen::Vector3d axis(0, 0, dz >= 0 ? 1.0 : -1.0);
  if (faces_camera({0, 0, z_begin}, -axis)) polygons.push_back(image_begin);
  if (dz != 0.0 && faces_camera({0, 0, z_end}, axis)) polygons.push_back(image_end);
  if (dz == 0.0) return polygons;

  // Interior points of the side edge at profile vertex i: a straight 3-D segment, curved by the
  // distortion.
  auto side = [&](size_t i, bool downwards, Polygon* out) {
    const Eigen::Vector3d a(local[i].x(), local[i].y(), downwards ? z_begin : z_end);
    const Eigen::Vector3d b(local[i].x(), local[i].y(), downwards ? z_end : z_begin);
    CurveSamplingOptions o = options;
    o.min_segments = 1;
    Polygon pts;
    AppendProjectedCurve(
        camera, [&](double s) { return Eigen::Vector3d(pose * (a + s * (b - a))); }, o, &pts);
    out->insert(out->end(), pts.begin() + 1, pts.end());
  };
  std::vector<char> front(n);
  for (size_t i = 0; i < n; ++i) {
    const size_t j = (i + 1) % n;
    const Eigen::Vector2d d = local[j] - local[i];
    const Eigen::Vector3d outward(orientation * d.y(), -orientation * d.x(), 0.0);
    const Eigen::Vector2d mid = 0.5 * (local[i] + local[j]);
    front[i] = faces_camera({mid.x(), mid.y(), 0.5 * (z_begin + z_end)}, outward);
  }
  // Consecutive front-facing quads of one smooth piece form one strip polygon: a ray crosses a
  // smooth front-facing patch at most once, so the strip is simple and equals the quads' union.
  // Start at a piece boundary so no strip wraps around the end of the sample list.
  size_t start = 0;
  while (start < n && piece_of[start] == piece_of[(start + n - 1) % n]) ++start;
  if (start == n) start = 0;
  size_t k = 0;
  while (k < n) {
    const size_t i0 = (start + k) % n;
    if (!front[i0]) {
      ++k;
      continue;
    }
    size_t len = 1;
    while (k + len < n) {
      const size_t i = (start + k + len) % n;
      if (!front[i] || piece_of[i] != piece_of[i0]) break;
      ++len;
    }
    Polygon strip;
    for (size_t m = 0; m <= len; ++m) strip.push_back(image_begin[(i0 + m) % n]);
    const size_t i_last = (i0 + len) % n;
    side(i_last, true, &strip);
    for (size_t m = 0; m <= len; ++m) strip.push_back(image_end[(i0 + len - m) % n]);
    side(i0, false, &strip);
    polygons.push_back(std::move(strip));
    k += len;
  }
  return polygons;
}

void CurveSamplingOptions::Validate() const {
  if (!(max_chord_error_px > 0.0) || !std::isfinite(max_chord_error_px)) {
    throw std::invalid_argument("curve sampling: max_chord_error_px must be a positive number");
  }
  if (min_segments < 1) throw std::invalid_argument("curve sampling: min_segments must be >= 1");
  if (max_depth < 0 || max_depth > 60) {
    throw std::invalid_argument("curve sampling: max_depth must be in [0, 60]");
  }
}

}  // namespace circlemetry::synth
