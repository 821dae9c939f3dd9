#include "circlemetry/synth/targets.h"

#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace circlemetry::synth {
namespace {

constexpr double kDeg = M_PI / 180.0;
nlohmann::json Vec3(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace

std::vector<SphereTarget> DefaultGearTargets(const GearSpec& spec) {
  std::vector<SphereTargetSpec> specs = spec.targets;
  if (specs.empty()) specs = {{"smr_a", 19.05}, {"smr_b", 19.05}, {"smr_c", 6.35}};
  const bool boss = spec.boss_diameter_mm > 0.0 && spec.boss_height_mm > 0.0;
  const double face_radius =
      boss ? 0.5 * spec.boss_diameter_mm : 0.5 * spec.EffectiveRootDiameter();
  const double face_z = boss ? -spec.boss_height_mm : 0.0;  // local z of the face they sit on
  const double angles_deg[] = {25.0, 150.0, 255.0, 320.0, 80.0, 200.0};
  std::vector<SphereTarget> targets;
  for (size_t i = 0; i < specs.size(); ++i) {
    const double a = angles_deg[i % 6] * kDeg + 0.1 * static_cast<double>(i / 6);
    const double rho = 0.55 * face_radius;
    SphereTarget t;
    t.name = specs[i].name.empty() ? "target_" + std::to_string(i) : specs[i].name;
    t.radius_mm = specs[i].radius_mm;
    t.center_local = {rho * std::cos(a), rho * std::sin(a), face_z - t.radius_mm};
    targets.push_back(t);
  }
  return targets;
}

Conic SphereImageConic(const Eigen::Matrix3d& K, const Eigen::Vector3d& X, double radius) {
  if (!(X.squaredNorm() > radius * radius)) {
    throw std::invalid_argument("sphere target: the camera centre is inside the sphere");
  }
  const Eigen::Matrix3d M =
      X * X.transpose() - (X.squaredNorm() - radius * radius) * Eigen::Matrix3d::Identity();
  const Eigen::Matrix3d Kinv = K.inverse();
  Conic Q = Kinv.transpose() * M * Kinv;
  return Q / Q.norm();
}

Polygon ProjectSphere(const Camera& camera, const Eigen::Vector3d& X, double radius,
                      const CurveSamplingOptions& sampling) {
  const double D = X.norm();
  if (!(D > radius)) throw std::invalid_argument("sphere target: the camera is inside the sphere");
  const Eigen::Vector3d u = X / D;
  const Eigen::Vector3d e1 = u.unitOrthogonal(), e2 = u.cross(e1);
  const double sin_b = radius / D, cos_b = std::sqrt(1.0 - sin_b * sin_b);
  CurveSamplingOptions o = sampling;
  o.min_segments = std::max(o.min_segments, 64);
  Polygon poly;
  // Tangent rays; any point along a ray projects to the same pixel.
  AppendProjectedCurve(
      camera,
      [&](double s) {
        const double a = 2.0 * M_PI * s;
        return Eigen::Vector3d(cos_b * u + sin_b * (std::cos(a) * e1 + std::sin(a) * e2));
      },
      o, &poly);
  return poly;
}

RigidPose DefaultTrackerFromCamera() {
  return RigidPose::FromRvecTvec({0.35, -1.1, 0.6}, {1850.0, -420.0, 2100.0});
}

TargetFrame RenderTargets(const Camera& camera, const std::vector<SphereTarget>& targets,
                          const RigidPose& camera_from_part, const RigidPose& tracker_from_camera,
                          const TargetRenderOptions& options, int frame_index) {
  options.Validate();
  TargetFrame frame;
  const double fs = FullScaleDn(options.imaging.bit_depth);
  CoverageLayer layer{{}, (options.target_level - options.background_level) * fs};
  NormalStream rng(MixKeys(options.imaging.seed, 0x7A26E7ull, static_cast<uint64_t>(frame_index)));
  for (const SphereTarget& t : targets) {
    SphereTargetTruth tt;
    tt.name = t.name;
    tt.radius_mm = t.radius_mm;
    tt.center_camera = camera_from_part * t.center_local;
    tt.center_tracker = tracker_from_camera * tt.center_camera;
    tt.center_tracker_measured = tt.center_tracker;
    if (options.tracker_noise_mm > 0.0) {
      for (int i = 0; i < 3; ++i)
        tt.center_tracker_measured[i] += options.tracker_noise_mm * rng.Next();
    }
    tt.center_px = ProjectPoint(camera, tt.center_camera, "sphere target centre");
    tt.conic_ideal = SphereImageConic(camera.K(), tt.center_camera, t.radius_mm);
    const EllipseFromConicResult e = EllipseFromConic(tt.conic_ideal);
    if (e.ellipse) tt.ellipse_ideal = *e.ellipse;
    layer.polygons.push_back(
        ProjectSphere(camera, tt.center_camera, t.radius_mm, options.sampling));
    frame.truth.push_back(tt);
  }
  frame.image =
      FormImage(RasterizeLayers(camera.width(), camera.height(), options.background_level * fs,
                                {layer}, options.raster),
                options.imaging, MixKeys(0x7A26E7ull, static_cast<uint64_t>(frame_index)));
  return frame;
}

std::string TargetsJson(const std::vector<SphereTargetTruth>& truth,
                        const RigidPose& tracker_from_camera, const std::string& image_file) {
  nlohmann::json targets = nlohmann::json::array(), exact = nlohmann::json::array();
  for (const SphereTargetTruth& t : truth) {
    targets.push_back({{"name", t.name},
                       {"radius_mm", t.radius_mm},
                       {"tracker_mm", Vec3(t.center_tracker_measured)}});
    const EllipseParams& e = t.ellipse_ideal;
    nlohmann::json conic = nlohmann::json::array();
    for (int r = 0; r < 3; ++r)
      conic.push_back({t.conic_ideal(r, 0), t.conic_ideal(r, 1), t.conic_ideal(r, 2)});
    exact.push_back(
        {{"name", t.name},
         {"camera_mm", Vec3(t.center_camera)},
         {"tracker_mm_exact", Vec3(t.center_tracker)},
         {"center_px", {t.center_px.x(), t.center_px.y()}},
         {"ellipse_ideal",
          {{"cx", e.cx}, {"cy", e.cy}, {"a", e.a}, {"b", e.b}, {"angle_deg", e.angle_rad / kDeg}}},
         {"conic_ideal", conic}});
  }
  nlohmann::json R = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) {
    R.push_back(
        {tracker_from_camera.R(r, 0), tracker_from_camera.R(r, 1), tracker_from_camera.R(r, 2)});
  }
  nlohmann::json j = {{"format", "circlemetry.targets/1"},
                      {"frame", "tracker"},
                      {"image", image_file},
                      {"targets", targets},
                      {"truth",
                       {{"tracker_from_camera",
                         {{"R", R},
                          {"t", Vec3(tracker_from_camera.t)},
                          {"rvec", Vec3(tracker_from_camera.Rvec())}}},
                        {"targets", exact}}}};
  return j.dump(1) + "\n";
}

void TargetRenderOptions::Validate() const {
  for (const double v : {background_level, target_level}) {
    if (!(v >= 0.0 && v <= 1.0)) {
      throw std::invalid_argument("target render: levels must be in [0, 1], got " +
                                  std::to_string(v));
    }
  }
  if (!(tracker_noise_mm >= 0.0 && std::isfinite(tracker_noise_mm))) {
    throw std::invalid_argument("target render: tracker_noise_mm must be finite and >= 0");
  }
  sampling.Validate();
  raster.Validate();
  imaging.Validate();
}

}  // namespace circlemetry::synth
