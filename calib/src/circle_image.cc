#include "circlemetry/calib/circle_image.h"

#include <ceres/jet.h>

#include <Eigen/Geometry>
#include <array>
#include <cmath>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "circlemetry/core/ellipse_fit.h"

namespace circlemetry {
namespace {

constexpr double kTwoPi = 6.28318530717958647692;

void CheckCircle(const Circle3d& c, int n, int min_n, const char* who) {
  if (!(c.radius > 0.0) || !std::isfinite(c.radius)) {
    throw std::invalid_argument(std::string(who) + ": circle radius must be positive and finite");
  }
  if (!c.center.allFinite() || !c.normal.allFinite() || !(c.normal.norm() > 0.0)) {
    throw std::invalid_argument(std::string(who) +
                                ": circle centre and normal must be finite, normal non-zero");
  }
  if (n < min_n) {
    throw std::invalid_argument(std::string(who) + ": needs at least " + std::to_string(min_n) +
                                " samples, got " + std::to_string(n));
  }
}

// Orthonormal in-plane axes (u, v) of the circle, u ⟂ normal chosen deterministically.
void InPlaneAxes(const Circle3d& c, Eigen::Vector3d* u, Eigen::Vector3d* v) {
  const Eigen::Vector3d n = c.normal.normalized();
  Eigen::Vector3d helper = Eigen::Vector3d::UnitX();
  if (std::abs(n.x()) > 0.9) helper = Eigen::Vector3d::UnitY();
  *u = (helper - helper.dot(n) * n).normalized();
  *v = n.cross(*u);
}

// cos/sin of 2πk/n for k = 0..n−1 by rotation, re-seeded exactly every 32 steps (error ≲ 32 ulp),
// which is several times cheaper than n calls of cos and sin.
class UnitCircleWalk {
 public:
  explicit UnitCircleWalk(int n)
      : n_(n), step_c_(std::cos(kTwoPi / n)), step_s_(std::sin(kTwoPi / n)) {}
  // Angle k; must be called with k = 0, 1, 2, ... in order.
  void At(int k, double* c, double* s) {
    if (k % 32 == 0) {
      c_ = std::cos(kTwoPi * k / n_);
      s_ = std::sin(kTwoPi * k / n_);
    } else {
      const double c_next = c_ * step_c_ - s_ * step_s_;
      s_ = s_ * step_c_ + c_ * step_s_;
      c_ = c_next;
    }
    *c = c_;
    *s = s_;
  }

 private:
  int n_;
  double step_c_, step_s_;
  double c_ = 1.0, s_ = 0.0;
};

[[noreturn]] void ThrowBehind(const char* who, const Circle3d& c) {
  std::ostringstream s;
  s << who << ": part of the circle (centre " << c.center.transpose() << " mm, radius " << c.radius
    << " mm) is behind the camera";
  throw std::invalid_argument(s.str());
}

// SampleCircleImage's n samples into out[0..n); false when one is behind the camera.
bool ProjectCircleSamples(const Camera& camera, const Circle3d& circle, int n,
                          Eigen::Vector2d* out) {
  Eigen::Vector3d u, v;
  InPlaneAxes(circle, &u, &v);
  const std::vector<double>& params = camera.params();
  bool ok = true;
  DispatchLensModel(camera.model(), [&](auto m) {
    using M = decltype(m);
    UnitCircleWalk walk(n);
    for (int k = 0; k < n && ok; ++k) {
      double c, s;
      walk.At(k, &c, &s);
      const Eigen::Vector3d P = circle.center + circle.radius * (c * u + s * v);
      ok = M::Project(params.data(), P.data(), out[k].data());
    }
    return 0;
  });
  return ok;
}

}  // namespace

Circle3d CircleOnPlane(const Eigen::Matrix3d& R_camera_from_plane,
                       const Eigen::Vector3d& t_camera_from_plane,
                       const Eigen::Vector3d& center_in_plane, double radius) {
  Circle3d c;
  c.center = R_camera_from_plane * center_in_plane + t_camera_from_plane;
  c.normal = R_camera_from_plane.col(2);
  c.radius = radius;
  return c;
}

std::vector<Eigen::Vector2d> SampleCircleImage(const Camera& camera, const Circle3d& circle,
                                               int n) {
  CheckCircle(circle, n, 1, "SampleCircleImage");
  std::vector<Eigen::Vector2d> out(static_cast<size_t>(n));
  if (!ProjectCircleSamples(camera, circle, n, out.data()))
    ThrowBehind("SampleCircleImage", circle);
  return out;
}

Eigen::Vector2d DistortedImageCenter(const Camera& camera, const Circle3d& circle, int n) {
  CheckCircle(circle, n, 5, "DistortedImageCenter");
  // The fast path: the samples on the stack (for the bundle's 16 per circle) and only the centre
  // of their fit (HyperLsCenter). Anything it does not vouch for (a sample behind the camera, a
  // fit FitEllipse would reject) takes the full path below, for its exceptions and messages.
  {
    constexpr int kStackSamples = 64;
    std::array<Eigen::Vector2d, kStackSamples> stack;
    std::vector<Eigen::Vector2d> heap;
    Eigen::Vector2d* out = stack.data();
    if (n > kStackSamples) {
      heap.resize(static_cast<size_t>(n));
      out = heap.data();
    }
    if (ProjectCircleSamples(camera, circle, n, out)) {
      if (const std::optional<Eigen::Vector2d> center = HyperLsCenter(out, static_cast<size_t>(n)))
        return *center;
    }
  }
  const std::vector<Eigen::Vector2d> samples = SampleCircleImage(camera, circle, n);
  EllipseFitOptions opt;
  opt.method = EllipseFitMethod::kHyperLS;
  const EllipseFitResult fit = FitEllipse(samples, opt);
  if (!fit.ok()) {
    throw std::runtime_error(
        "DistortedImageCenter: the circle's image is not an ellipse-like "
        "curve (" +
        fit.message + ")");
  }
  return fit.ellipse.center();
}

Eigen::Vector2d DistortedImageAreaCentroid(const Camera& camera, const Circle3d& circle, int n) {
  CheckCircle(circle, n, 8, "DistortedImageAreaCentroid");
  Eigen::Vector3d u, v;
  InPlaneAxes(circle, &u, &v);
  using Jet = ceres::Jet<double, 1>;
  const std::vector<double>& params = camera.params();
  std::array<Jet, 16> pj;
  if (params.size() > pj.size()) {
    throw std::invalid_argument("DistortedImageAreaCentroid: too many camera parameters");
  }
  for (size_t k = 0; k < params.size(); ++k) pj[k] = Jet(params[k]);
  // Origin at the projected centre keeps the products small for large pixel coordinates.
  const std::optional<Eigen::Vector2d> origin = camera.Project(circle.center);
  if (!origin) ThrowBehind("DistortedImageAreaCentroid", circle);
  double area2 = 0.0, mx = 0.0, my = 0.0;  // 2A, 2∬x dA, 2∬y dA (all × n / 2π)
  bool ok = true;
  DispatchLensModel(camera.model(), [&](auto m) {
    using M = decltype(m);
    UnitCircleWalk walk(n);
    for (int k = 0; k < n && ok; ++k) {
      double c, s;
      walk.At(k, &c, &s);
      Jet P[3], px[2];
      for (int i = 0; i < 3; ++i) {
        P[i].a = circle.center(i) + circle.radius * (c * u(i) + s * v(i));
        P[i].v[0] = circle.radius * (-s * u(i) + c * v(i));  // dP/dφ
      }
      ok = M::Project(pj.data(), P, px);
      const double x = px[0].a - origin->x(), y = px[1].a - origin->y();
      const double dx = px[0].v[0], dy = px[1].v[0];
      area2 += x * dy - y * dx;
      mx += x * x * dy;
      my -= y * y * dx;
    }
    return 0;
  });
  if (!ok) ThrowBehind("DistortedImageAreaCentroid", circle);
  if (!(std::abs(area2) > 0.0)) {
    throw std::runtime_error("DistortedImageAreaCentroid: the circle's image has zero area");
  }
  // ∬x dA / A = (∮x²/2 dy) / (½∮(x dy − y dx)) = mx / area2 (the common factors cancel).
  return *origin + Eigen::Vector2d(mx / area2, my / area2);
}

Eigen::Vector2d ProjectedCircleCenter(const Camera& camera, const Circle3d& circle) {
  const std::optional<Eigen::Vector2d> p = camera.Project(circle.center);
  if (!p) ThrowBehind("ProjectedCircleCenter", circle);
  return *p;
}

}  // namespace circlemetry
