// Trust of measure_gear on frames that do not look like the generator's defaults: for each variant
// of the imaging, the part and the spec, how many frames are measured, how far off they are
// against exact ground truth, whether the reported σ covers the error, and — the number that
// matters — how many are silently wrong (ok with a centre error above max(3σ, 0.003 mm)).
//
// Variants come in two groups. "inside" is the supported envelope (blur up to σ 3 px Gaussian,
// disc and motion PSFs, 8–16-bit data in any alignment, illumination ramps, tooth shapes the spec
// describes, tilts 1–10°, 0 or 40 % of the teeth hidden): every frame there should be measured.
// "outside" is beyond it or lies about the part (σ 5 px blur, the gear mostly outside the frame,
// a spec one tooth off or with the wrong pressure angle): each of those must be refused with a
// reason or measured within 3σ. Some variants are families the measuring code does not model at
// all (a disc PSF, straight-flank teeth), so accuracy cannot come from sharing the generator's
// model.
//
// Methods on the same frames: ours (edge-intersection corners → undistort → robust HyperLS →
// exact pose), the naive ellipse centre (our conic, the ray through its centre), and the paper's
// quadratic sub-pixel corners in otherwise the same pipeline. Every measurement is given the
// fixture prior of a production cell (the true axis off by 30 % of the tilt), so the rows show the
// addendum fit, not the choice between the two normals.
//
//   bench_gear_trust [--full] [--frames N] [--only NAME] [--verbose] [--dump DIR] [--whole-tip]
//                    [--corner-search css|profiles] [--gap-fill N]
//     default: 1/4 scale (2304×1750), the whole envelope;  --full: 9216×7000, nominal, defocus
//     σ 2 px and motion 7 px (motion smears run at 20° to the rows); --corner-search: how the
//     tip corners are found (AddendumDetectorOptions::corner_search; default css); --gap-fill:
//     the whole-tooth-tip model's ToothTipFitOptions::max_gap_fill_pitches.
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <functional>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "circlemetry/metrology/gear_integrity.h"
#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/metrology/gear_report.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// What one variant changes: the part as made, the spec the user gives, the rendering, the pose.
struct Scenario {
  GearSpec part;  // what is rendered
  GearSpec spec;  // what measure_gear is told
  synth::GearRenderOptions render;
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();  // added to the sampled centre
};

struct Variant {
  std::string name;
  bool inside = true;  // in the supported envelope: must be measured
  std::function<void(Scenario*)> apply;
};

struct Outcome {
  bool ok = false;
  std::string refused;  // check or reason
  double center_err = 0, normal_err = 0, sigma = 0, naive_err = 0, quad_err = -1;
  bool quad_ok = false;
};

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(std::abs(a.normalized().dot(b.normalized())), -1.0, 1.0)) / kDeg;
}

Eigen::Vector3d FixturePrior(const Eigen::Vector3d& normal, double tilt_deg, int seed) {
  const Eigen::Vector3d u = normal.unitOrthogonal(), v = normal.cross(u);
  const double phi = 2.399963 * seed;
  const Eigen::Vector3d axis = std::cos(phi) * u + std::sin(phi) * v;
  return Eigen::AngleAxisd(0.3 * tilt_deg * kDeg, axis) * normal;
}

double Median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::vector<Variant> Variants(bool full) {
  auto gauss = [](double s) { return [s](Scenario* c) { c->render.imaging.blur_sigma_px = s; }; };
  std::vector<Variant> v;
  v.push_back({"nominal", true, [](Scenario*) {}});
  auto motion = [](double length) {
    return [length](Scenario* c) {
      c->render.imaging.psf = synth::PsfKind::kMotion;
      c->render.imaging.motion_length_px = length;
      c->render.imaging.motion_angle_deg = 20.0;
    };
  };
  if (full) {
    v.push_back({"gauss σ2", true, gauss(2.0)});
    v.push_back({"motion 7 px", true, motion(7.0)});
    return v;
  }
  v.push_back({"gauss σ1.0", true, gauss(1.0)});
  v.push_back({"gauss σ1.3", true, gauss(1.3)});
  v.push_back({"gauss σ2", true, gauss(2.0)});
  v.push_back({"gauss σ3", true, gauss(3.0)});
  v.push_back({"16-bit full", true, [](Scenario* c) { c->render.imaging.bit_depth = 16; }});
  auto bits = [](int b, synth::BitAlign align) {
    return [b, align](Scenario* c) {
      c->render.imaging.bit_depth = b;
      c->render.imaging.container_bits = 16;
      c->render.imaging.align = align;
      c->render.imaging.read_noise_dn *= std::ldexp(1.0, b - 8);  // same noise relative to range
    };
  };
  v.push_back({"10-bit right", true, bits(10, synth::BitAlign::kRight)});
  v.push_back({"12-bit right", true, bits(12, synth::BitAlign::kRight)});
  v.push_back({"12-bit left", true, bits(12, synth::BitAlign::kLeft)});
  // Families the measuring code does not model.
  v.push_back({"disc R1.5 (unmod.)", true, [](Scenario* c) {
                 c->render.imaging.psf = synth::PsfKind::kDisc;
                 c->render.imaging.disc_radius_px = 1.5;
               }});
  v.push_back({"motion 5 px", true, motion(5.0)});
  v.push_back({"straight flanks", true,
               [](Scenario* c) { c->render.flank_shape = synth::FlankShape::kStraight; }});
  v.push_back({"ramp+vignetting", true, [](Scenario* c) {
                 c->render.backlight_ramp = 0.3;
                 c->render.backlight_ramp_angle_deg = 30.0;
                 c->render.vignetting = 0.3;
               }});
  v.push_back({"glints 30 %", true, [](Scenario* c) { c->render.glints.fraction = 0.3; }});
  v.push_back({"dark surround 40px", true, [](Scenario* c) {
                 c->render.fixtures = synth::FrameSurround(2304, 1750, 40, 0.03);
               }});
  v.push_back({"PA 25° (spec 25°)", true, [](Scenario* c) {
                 c->part.pressure_angle_deg = c->spec.pressure_angle_deg = 25.0;
               }});
  v.push_back({"PA 14.5° (spec)", true, [](Scenario* c) {
                 c->part.pressure_angle_deg = c->spec.pressure_angle_deg = 14.5;
               }});
  v.push_back({"shift x=0.4 (spec)", true,
               [](Scenario* c) { c->part.profile_shift = c->spec.profile_shift = 0.4; }});
  v.push_back({"tip round 0.2 mm", true,
               [](Scenario* c) { c->part.tip_round_mm = c->spec.tip_round_mm = 0.2; }});
  v.push_back({"chamfer 0.2 mm", true,
               [](Scenario* c) { c->part.tip_chamfer_mm = c->spec.tip_chamfer_mm = 0.2; }});
  // Finer teeth on the same gear: the pitch in pixels, not the gear, sets the detector's scales.
  auto pitch = [](int teeth) {
    return [teeth](Scenario* c) { c->part.teeth = c->spec.teeth = teeth; };
  };
  // Either side of GearMeasurementOptions::min_tooth_pitch_px (32 px): measured at the frame's
  // sampling with an 8.5 px tip land, and on the crop resampled 2×.
  v.push_back({"pitch 34 px (z 150)", true, pitch(150)});
  v.push_back({"pitch 29 px (z 176)", true, pitch(176)});
  v.push_back({"pitch 22 px (z 232)", true, pitch(232)});
  v.push_back({"pitch 15 px (z 340)", true, pitch(340)});
  v.push_back({"noise 6 DN", true, [](Scenario* c) { c->render.imaging.read_noise_dn = 6.0; }});
  // Outside the envelope or lying about the part.
  v.push_back({"gauss σ5", false, gauss(5.0)});
  v.push_back({"spec teeth +1", false, [](Scenario* c) { c->spec.teeth += 1; }});
  v.push_back({"spec teeth -1", false, [](Scenario* c) { c->spec.teeth -= 1; }});
  v.push_back({"PA 25°, spec 20°", false, [](Scenario* c) { c->part.pressure_angle_deg = 25.0; }});
  v.push_back({"2/3 outside frame", false, [](Scenario* c) { c->offset_mm = {-150, 0, 0}; }});
  v.push_back({"bands over teeth", false, [](Scenario* c) {
                 c->render.fixtures = synth::FixtureBands(2304, 1750, 120 + 300, 0.03);
               }});
  v.push_back({"motion 10 px", true, motion(10.0)});
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  bool full = false, verbose = false, whole_tip = false;
  CornerSearch corner_search = CornerSearch::kCss;
  int frames = 2;
  int gap_fill = -1;  // ToothTipFitOptions::max_gap_fill_pitches; -1: the default
  std::string only, dump_dir;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--full"))
      full = true;
    else if (!std::strcmp(argv[i], "--verbose"))
      verbose = true;
    else if (!std::strcmp(argv[i], "--whole-tip"))
      whole_tip = true;
    else if (!std::strcmp(argv[i], "--frames") && i + 1 < argc)
      frames = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc)
      only = argv[++i];
    else if (!std::strcmp(argv[i], "--dump") && i + 1 < argc)
      dump_dir = argv[++i];
    else if (!std::strcmp(argv[i], "--corner-search") && i + 1 < argc)
      corner_search = EnumFromName<CornerSearch>(argv[++i]);
    else if (!std::strcmp(argv[i], "--gap-fill") && i + 1 < argc)
      gap_fill = std::atoi(argv[++i]);
    else {
      std::fprintf(stderr,
                   "usage: bench_gear_trust [--full] [--frames N] [--only NAME] [--verbose] "
                   "[--dump DIR] [--whole-tip] [--corner-search css|profiles] [--gap-fill N]\n");
      return 2;
    }
  }
  const Camera camera = synth::PresetCamera(full ? synth::CameraPreset::kPaperMild
                                                 : synth::CameraPreset::kPaperMildQuarter);
  GearSpec base;
  base.boss_diameter_mm = 150.0;
  base.boss_height_mm = 15.0;
  const std::vector<double> tilts =
      full ? std::vector<double>{2.0, 6.0} : std::vector<double>{1.0, 4.0, 10.0};
  std::printf(
      "gear_trust: %s, Ø%.1f mm × %d teeth at ~800 mm, %d frames per tilt × {%s} tilts × "
      "{0, 40 %%} hidden, fixture prior\n",
      full ? "9216×7000" : "1/4 scale 2304×1750", base.addendum_diameter_mm, base.teeth, frames,
      full ? "2, 6" : "1, 4, 10");
  std::printf("%-20s %-4s %8s %7s %10s %10s %9s %8s %7s %10s %10s  %s\n", "variant", "env",
              "measured", "silent", "centre mm", "normal °", "err/σ rms", "err/σ max", "σ mm",
              "naive mm", "quad mm", "refused by");
  int total = 0, total_inside = 0, measured_inside = 0, silent_total = 0;
  std::vector<double> z_all;
  for (const Variant& variant : Variants(full)) {
    if (!only.empty() && variant.name.find(only) == std::string::npos) continue;
    std::vector<Outcome> outcomes;
    int frame_seed = 0;
    for (double hide : {0.0, 0.4}) {
      for (double tilt : tilts) {
        Scenario sc;
        sc.part = sc.spec = base;
        sc.render.imaging.blur_sigma_px = full ? 0.7 : 0.5;
        sc.render.imaging.read_noise_dn = 2.0;
        variant.apply(&sc);
        synth::GearPoseSamplingOptions ps;
        ps.tilt_deg = tilt;
        ps.margin_px = -1e9;  // the offset variants leave the frame on purpose
        std::vector<synth::RigidPose> poses = synth::SampleGearPoses(
            camera, sc.part, frames, 7000 + static_cast<int>(tilt * 10 + hide * 100), ps);
        for (int f = 0; f < frames; ++f) {
          synth::RigidPose pose = poses[f];
          pose.t += sc.offset_mm;
          synth::GearOccluder occ;
          occ.fraction = hide;
          occ.start_deg = 97.0 * (f + 1) + 31 * tilt;
          sc.render.imaging.seed = 11 + f;
          const synth::GearFrame frame =
              synth::RenderGearFrame(camera, sc.part, pose, occ, sc.render, f);
          GearMeasurementOptions options;
          options.prior_normal = FixturePrior(frame.truth.normal, tilt, ++frame_seed);
          options.detector.corner_search = corner_search;
          // The whole-tooth-tip model on every frame, whatever its blur (to compare it with the
          // edge fits where both apply).
          if (whole_tip) options.integrity.min_land_per_blur = 1e9;
          if (gap_fill >= 0) options.tooth_tip.max_gap_fill_pitches = gap_fill;
          Outcome o;
          const GearMeasurement m = MeasureGear(frame.image, camera, sc.spec, options);
          o.ok = m.ok();
          if (!m.ok()) {
            o.refused = m.refused_by.empty() ? m.message : m.refused_by;
          } else {
            o.center_err = (m.center_mm - frame.truth.center_mm).norm();
            o.normal_err = AngleDeg(m.normal, frame.truth.normal);
            o.sigma = std::sqrt(m.covariance.center_cov_mm2.trace());
            o.naive_err = (NaiveEllipseCenterMm(m, camera) - frame.truth.center_mm).norm();
          }
          if (!dump_dir.empty()) {  // each frame and its overlay, to look at
            char name[64];
            std::snprintf(name, sizeof name, "/frame_%03d", frame_seed);
            cv::imwrite(dump_dir + name + ".png", frame.image);
            cv::imwrite(dump_dir + name + "_overlay.png",
                        RenderGearOverlay(frame.image, camera, m));
          }
          GearMeasurementOptions quad = options;
          quad.detector.subpixel = SubpixelMethod::kQuadratic;
          const GearMeasurement q = MeasureGear(frame.image, camera, sc.spec, quad);
          o.quad_ok = q.ok();
          if (q.ok()) o.quad_err = (q.center_mm - frame.truth.center_mm).norm();
          if (verbose) {
            // Against the true near-face conic: how far the used and the rejected corners are.
            auto truth_distance = [&](const std::vector<Eigen::Vector2d>& px) {
              std::vector<double> d;
              for (const auto& p : px)
                d.push_back(
                    SampsonDistance(frame.truth.addendum_conic_ideal, camera.UndistortPixel(p)));
              return Median(d);
            };
            const EllipseParams& te = frame.truth.addendum_ellipse_ideal;
            // What the frame shows of the near face at all (the tilt's far face, the boss and
            // the occluder hide the rest): its visible tip corners and their largest gap in image
            // angle, to tell a refusal the frame forces from one the detector causes.
            std::vector<double> visible_angles;
            for (size_t i = 0; i < frame.truth.tip_corners_px.size(); ++i)
              if (frame.truth.tip_corner_visible[i]) {
                const Eigen::Vector2d d =
                    camera.UndistortPixel(frame.truth.tip_corners_px[i]) - te.center();
                visible_angles.push_back(std::atan2(d.y(), d.x()));
              }
            const double hidden_arc = AngularCoverageOf(visible_angles, 2 * M_PI).largest_gap_rad;
            // The far face's tip circle, one face width behind: how many of the rejected
            // corners are its (information a two-face fit could use).
            const Conic far_conic = ImageOfCircle3d(
                camera.K(), frame.truth.center_mm + sc.part.face_width_mm * frame.truth.normal,
                frame.truth.normal, 0.5 * sc.part.addendum_diameter_mm);
            auto on_far = [&](const std::vector<Eigen::Vector2d>& px) {
              int n = 0;
              for (const auto& p : px)
                n += std::abs(SampsonDistance(far_conic, camera.UndistortPixel(p))) < 0.3;
              return n;
            };
            std::fprintf(stderr, "    corners on the far face's tip circle: %d rejected, %d used\n",
                         on_far(m.rejected_corners_px), on_far(m.used_corners_px));
            std::fprintf(stderr,
                         "    truth conic distance: used %.3f px, rejected %.3f px (%zu); "
                         "ellipse centre off %.3f px, a %+.3f b %+.3f px; near-face corners "
                         "visible %zu of %zu, largest hidden arc %.0f°\n",
                         truth_distance(m.used_corners_px), truth_distance(m.rejected_corners_px),
                         m.rejected_corners_px.size(),
                         (m.ellipse_ideal.center() - te.center()).norm(), m.ellipse_ideal.a - te.a,
                         m.ellipse_ideal.b - te.b, visible_angles.size(),
                         frame.truth.tip_corners_px.size(), hidden_arc / kDeg);
          }
          if (verbose)
            std::fprintf(stderr,
                         "  %s tilt %.0f hide %.0f%% frame %d: %s err %.4f mm σ %.4f "
                         "normal %.4f° blur %.2f px (spread %.2f; PSF %.2f × %.2f px at %.1f°, "
                         "smear %.2f px), "
                         "corners %d/%d, fit rms %.3f px, gap %.0f°, "
                         "lag1 %.2f, excess %.1f, tip land %.3f°, refine failures %d, other CSS "
                         "corners %zu, corner σ %.3f px (model %.3f), %.0f ms  %s\n",
                         variant.name.c_str(), tilt, 100 * hide, f, m.ok() ? "ok" : "refused",
                         o.center_err, o.sigma, o.normal_err, m.blur_px, m.blur_anisotropy_px,
                         m.blur_major_px, m.blur_minor_px, m.blur_direction_deg,
                         m.blur_motion_length_px, m.corners_used, m.corners_detected, m.fit_rms_px,
                         m.integrity.largest_gap_deg, m.integrity.residual_lag1,
                         m.integrity.residual_excess, 2 * m.integrity.tip_half_angle_rad / kDeg,
                         m.detection.refine_failures, m.detection.other_css_corners.size(),
                         m.sigma_px, m.integrity.model_sigma_px, m.timings.total_ms,
                         m.message.c_str());
          outcomes.push_back(o);
        }
      }
    }
    int measured = 0, silent = 0;
    std::vector<double> ce, ne, z, sig, naive, quadv;
    std::map<std::string, int> refused;
    for (const Outcome& o : outcomes) {
      if (!o.ok) {
        std::string key = o.refused.substr(0, 40);
        ++refused[key];
        continue;
      }
      ++measured;
      ce.push_back(o.center_err);
      ne.push_back(o.normal_err);
      sig.push_back(o.sigma);
      naive.push_back(o.naive_err);
      if (o.quad_ok) quadv.push_back(o.quad_err);
      const double zz = o.sigma > 0 ? o.center_err / o.sigma : 1e9;
      z.push_back(zz);
      z_all.push_back(zz);
      if (o.center_err > std::max(3 * o.sigma, 0.003)) ++silent;
    }
    double zrms = 0, zmax = 0;
    for (double x : z) zrms += x * x, zmax = std::max(zmax, x);
    zrms = z.empty() ? std::nan("") : std::sqrt(zrms / z.size());
    std::string why;
    for (const auto& [k, n] : refused)
      why += (why.empty() ? "" : "; ") + std::to_string(n) + "× " + k;
    const int n = static_cast<int>(outcomes.size());
    total += n;
    silent_total += silent;
    if (variant.inside) total_inside += n, measured_inside += measured;
    auto mx = [](const std::vector<double>& v) {
      return v.empty() ? std::nan("") : *std::max_element(v.begin(), v.end());
    };
    std::printf("%-20s %-4s %4d/%-3d %7d %10.4f %10.4f %9.2f %8.2f %7.4f %10.4f %10.4f  %s\n",
                variant.name.c_str(), variant.inside ? "in" : "out", measured, n, silent, mx(ce),
                mx(ne), zrms, zmax, Median(sig), Median(naive), Median(quadv), why.c_str());
    std::fflush(stdout);
  }
  double zr = 0;
  for (double x : z_all) zr += x * x;
  zr = z_all.empty() ? std::nan("") : std::sqrt(zr / z_all.size());
  std::printf(
      "\n%d frames; inside the envelope %d/%d measured; silently wrong %d; RMS err/σ over "
      "all measured %.2f (target 0.5–2)\n",
      total, measured_inside, total_inside, silent_total, zr);
  std::printf(
      "centre mm / normal ° columns are the worst measured frame; naive and quad are "
      "medians on the same frames\n");
  return silent_total == 0 ? 0 : 1;
}
