// Uses the installed headers and libraries of two layers (core's pool, camera and ellipse fit,
// metrology's gear spec), linking metrology alone, and checks their numbers, so a package that
// compiles but links the wrong thing fails.
#include <cmath>
#include <cstdio>
#include <vector>

#include "circlemetry/core/camera.h"
#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/metrology/gear_spec.h"

int main() {
  using namespace circlemetry;
  std::vector<Eigen::Vector2d> points(64);
  ParallelFor(0, 64, [&](int i) {
    const double t = 2.0 * 3.14159265358979323846 * i / 64;
    points[i] = {100 + 30 * std::cos(t), 50 + 20 * std::sin(t)};
  });
  const EllipseFitResult fit = FitEllipse(points);
  const Camera camera(LensModelId::kPinhole, 640, 480, {500, 500, 319.5, 239.5});
  const auto pixel = camera.Project({0.0, 0.0, 1000.0});
  GearSpec gear;
  gear.Validate("consumer");
  const bool ok = fit.ok() && std::abs(fit.ellipse.cx - 100) < 1e-9 &&
                  std::abs(fit.ellipse.a - 30) < 1e-9 && pixel &&
                  std::abs(pixel->x() - 319.5) < 1e-12 && gear.teeth == 116;
  std::printf("consumer: ellipse centre (%.6f, %.6f), a %.6f; %s\n", fit.ellipse.cx, fit.ellipse.cy,
              fit.ellipse.a, ok ? "ok" : "WRONG");
  return ok ? 0 : 1;
}
