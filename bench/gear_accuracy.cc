// Accuracy of the gear addendum measurement on synthetic frames at the paper's geometry
// (9216×7000 px, fx = 27890, Ø188.8 mm at ~800 mm, 2 DN read noise, 0.7 px blur), against exact
// ground truth, for several tilts, with and without 40 % of the teeth hidden by an occluder.
//
// Methods compared in the same run, on the same frames:
//   ours       edge-intersection sub-pixel corners → undistort → robust HyperLS → circle pose
//   paper-quad the paper's 3×3 quadratic sub-pixel step, otherwise the same pipeline
//   naive      our conic, but the centre taken from the ellipse centre (ray through it meets the
//              measured plane): the eccentricity bias the paper is about
// plus the repeatability over noise seeds at one pose and our reported σ against the errors.
//
// A single ellipse of known radius has two pose solutions whose centres differ by up to ~2 mm
// here at 5° tilt; a backlit silhouette only tells them apart once the far end face sticks out
// (tilt ≳ atan(r/Z) ≈ 7°, the "far_face" cue). Every row therefore gives the measurement a
// fixture prior (the true axis off by 30 % of the tilt); "amb" counts frames still ambiguous, and
// the last tables show how often the image alone resolves it: the "no prior" table compares, on
// the same frames, the root-circle cue (root_circle_cue.h; the flank–root corners must lie on a
// circle of the same plane about the same centre) against the occlusion cues alone ("before"):
// frames decided, decided wrongly (normal > 1° off) and the errors of the decided ones.
//
//   bench_gear_accuracy [--quick] [--frames N] [--seeds N] [--quarter] [--no-prior-only]
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "circlemetry/metrology/gear_measurement.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

double Median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

double StdDev(const std::vector<Eigen::Vector3d>& v) {
  if (v.size() < 2) return std::nan("");
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : v) mean += x;
  mean /= v.size();
  double s = 0;
  for (const auto& x : v) s += (x - mean).squaredNorm();
  return std::sqrt(s / (v.size() - 1));
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(std::abs(a.normalized().dot(b.normalized())), -1.0, 1.0)) / kDeg;
}

struct FrameScore {
  bool ok = false;
  std::string error;
  double center_err = 0, normal_err = 0, naive_center_err = 0;
  double sigma_center = 0, sigma_normal_deg = 0;
  double corner_rms_px = 0;  // detected vs true corners (matched)
  int corners_used = 0, visible = 0;
  bool ambiguous = false;
  double candidate_gap_mm = 0;  // distance between the two pose candidates' centres
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double ms = 0;
};

// A fixture's nominal axis: the true axis off by 30 % of the tilt, in a random direction (the two
// pose candidates are about twice the tilt apart, so this resolves the ambiguity only when the
// fixture is known that well).
Eigen::Vector3d FixturePrior(const Eigen::Vector3d& normal, double tilt_deg, int seed) {
  const Eigen::Vector3d u = normal.unitOrthogonal(), v = normal.cross(u);
  const double phi = 2.399963 * seed;  // golden angle: spread directions
  const Eigen::Vector3d axis = std::cos(phi) * u + std::sin(phi) * v;
  return Eigen::AngleAxisd(0.3 * tilt_deg * kDeg, axis) * normal;
}

FrameScore Score(const synth::GearFrame& frame, const Camera& camera, const GearSpec& gear,
                 SubpixelMethod method, bool verbose, bool prior = true,
                 bool use_root_circle = true, std::string* disambiguation = nullptr) {
  GearMeasurementOptions options;
  options.use_root_circle = use_root_circle;
  options.detector.subpixel = method;
  static int prior_seed = 0;
  if (prior)
    options.prior_normal = FixturePrior(frame.truth.normal, frame.truth.tilt_deg, ++prior_seed);
  const auto t0 = std::chrono::steady_clock::now();
  const GearMeasurement m = MeasureGear(frame.image, camera, gear, options);
  if (disambiguation) *disambiguation = m.disambiguation;
  FrameScore s;
  s.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const auto& truth = frame.truth;
  s.visible = truth.visible_corners();
  if (!m.ok()) {
    s.error = m.message;
    return s;
  }
  s.ok = true;
  s.corners_used = m.corners_used;
  s.center = m.center_mm;
  s.center_err = (m.center_mm - truth.center_mm).norm();
  s.ambiguous = m.ambiguous;
  s.candidate_gap_mm = (m.pose.candidates[0].center_mm - m.pose.candidates[1].center_mm).norm();
  s.normal_err = AngleDeg(m.normal, truth.normal);
  s.naive_center_err = (NaiveEllipseCenterMm(m, camera) - truth.center_mm).norm();
  s.sigma_center = std::sqrt(m.covariance.center_cov_mm2.trace());
  s.sigma_normal_deg = std::sqrt(m.covariance.normal_cov.trace()) / kDeg;
  // Corner accuracy: each used corner against the nearest visible truth corner.
  double sum2 = 0;
  int matched = 0;
  std::vector<double> radial;
  for (const auto& c : m.used_corners_px) {
    double best = 1e9;
    for (size_t k = 0; k < truth.tip_corners_px.size(); ++k) {
      best = std::min(best, (truth.tip_corners_px[k] - c).norm());
    }
    if (best < 3.0) {
      sum2 += best * best;
      ++matched;
    }
  }
  s.corner_rms_px = matched ? std::sqrt(sum2 / matched) : std::nan("");
  if (verbose) {
    std::fprintf(stderr,
                 "  %s: corners %d/%d used (visible %d, rejected %zu), centre err %.4f mm, normal "
                 "%.4f deg, naive %.4f mm, corner rms %.3f px, %.0f ms (detect %.0f: coarse %.1f "
                 "grad %.1f corners %.1f; fit %.1f pose %.1f)\n",
                 ToString(method).c_str(), m.corners_used, m.corners_detected, s.visible,
                 m.rejected_corners_px.size(), s.center_err, s.normal_err, s.naive_center_err,
                 s.corner_rms_px, s.ms, m.timings.detect_ms, m.detection.timings.coarse_ms,
                 m.detection.timings.gradient_ms, m.detection.timings.corners_ms, m.timings.fit_ms,
                 m.timings.pose_ms);
  }
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  bool quick = false, quarter = false, verbose = false, no_prior_only = false;
  int frames = 4, seeds = 10;
  double only_tilt = -1, only_hide = -1;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick"))
      quick = true;
    else if (!std::strcmp(argv[i], "--quarter"))
      quarter = true;
    else if (!std::strcmp(argv[i], "--verbose"))
      verbose = true;
    else if (!std::strcmp(argv[i], "--no-prior-only"))
      no_prior_only = true;
    else if (!std::strcmp(argv[i], "--frames") && i + 1 < argc)
      frames = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seeds") && i + 1 < argc)
      seeds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--only") && i + 2 < argc) {
      only_tilt = std::atof(argv[++i]);
      only_hide = std::atof(argv[++i]);
    } else {
      std::fprintf(stderr,
                   "usage: bench_gear_accuracy [--quick] [--quarter] [--verbose] "
                   "[--frames N] [--seeds N] [--no-prior-only]\n");
      return 2;
    }
  }
  if (quick) {
    frames = 2;
    seeds = 4;
  }
  const Camera camera = synth::PresetCamera(quarter ? synth::CameraPreset::kPaperMildQuarter
                                                    : synth::CameraPreset::kPaperMild);
  GearSpec gear;  // Ø188.8 mm, 116 teeth (module 1.6), 20 mm face width
  gear.boss_diameter_mm = 150.0;
  gear.boss_height_mm = 15.0;
  synth::GearRenderOptions render;
  render.imaging.blur_sigma_px = quarter ? 0.5 : 0.7;
  render.imaging.read_noise_dn = 2.0;

  std::printf(
      "gear_accuracy: camera %s, gear Ø%.1f mm × %d teeth at ~800 mm, blur %.1f px, "
      "noise %.0f DN, %d frames per row\n",
      quarter ? "paper_mild_quarter" : "paper_mild", gear.addendum_diameter_mm, gear.teeth,
      render.imaging.blur_sigma_px, render.imaging.read_noise_dn, frames);
  // The image alone (no prior), tilts 1–6°: the root-circle cue against the occlusion cues alone.
  {
    std::printf(
        "\nno prior: decided / wrong (normal > 1° off) of %d frames, median errors of the "
        "decided ones; \"before\" = occlusion cues only (use_root_circle = false)\n",
        frames);
    std::printf("%-6s %-5s %-7s %9s %6s %11s %11s %7s %9s %9s\n", "tilt", "hide", "cue", "decided",
                "wrong", "centre mm", "normal deg", "ms", "cand. mm", "sep σ");
    for (double hide : {0.0, 0.4}) {
      for (double tilt : {1.0, 2.0, 3.0, 4.0, 5.0, 6.0}) {
        if (quick && tilt != 2.0 && tilt != 4.0) continue;
        synth::GearPoseSamplingOptions ps;
        ps.tilt_deg = tilt;
        const auto poses =
            synth::SampleGearPoses(camera, gear, frames, 4000 + static_cast<int>(tilt * 10), ps);
        std::vector<synth::GearFrame> rendered;
        synth::GearOccluder occ;
        occ.fraction = hide;
        for (int f = 0; f < frames; ++f) {
          occ.start_deg = 71.0 * f;
          render.imaging.seed = 300 + f;
          rendered.push_back(synth::RenderGearFrame(camera, gear, poses[f], occ, render, f));
        }
        for (bool root : {false, true}) {
          int decided = 0, wrong = 0;
          std::vector<double> ce, ne, ms, sep, gap;
          for (const auto& fr : rendered) {
            std::string why;
            const FrameScore s = Score(fr, camera, gear, SubpixelMethod::kEdgeIntersection, verbose,
                                       false, root, &why);
            if (verbose) std::fprintf(stderr, "  %s\n", why.c_str());
            if (!s.ok) {
              std::fprintf(stderr, "  frame failed: %s\n", s.error.c_str());
              continue;
            }
            ms.push_back(s.ms);
            gap.push_back(s.candidate_gap_mm);
            const size_t at = why.find("separation ");
            if (root && at != std::string::npos) sep.push_back(std::atof(why.c_str() + at + 11));
            if (s.ambiguous) continue;
            ++decided;
            if (s.normal_err > 1.0) {
              ++wrong;
              continue;
            }
            ce.push_back(s.center_err);
            ne.push_back(s.normal_err);
          }
          // "cand. mm": what a wrong choice costs, the distance between the candidates' centres.
          std::printf("%-6.1f %-5.0f %-7s %4d/%-4d %6d %11.5f %11.5f %7.0f %9.2f %9.1f\n", tilt,
                      100 * hide, root ? "root" : "before", decided, frames, wrong, Median(ce),
                      Median(ne), Median(ms), Median(gap), Median(sep));
          std::fflush(stdout);
        }
      }
    }
  }
  if (no_prior_only) return 0;

  std::printf("\n%-6s %-5s %-10s %4s %6s %11s %11s %11s %10s %9s %9s %6s\n", "tilt", "hide",
              "method", "ok", "amb", "centre mm", "normal deg", "naive mm", "corner px", "σc mm",
              "σn deg", "ms");
  const std::vector<double> tilts =
      quick ? std::vector<double>{0.5, 2.0, 10.0} : std::vector<double>{0.5, 1.0, 2.0, 5.0, 10.0};
  const SubpixelMethod methods[] = {SubpixelMethod::kEdgeIntersection, SubpixelMethod::kQuadratic};
  for (double hide : {0.0, 0.4}) {
    for (double tilt : tilts) {
      if (only_tilt >= 0 && (tilt != only_tilt || hide != only_hide)) continue;
      synth::GearPoseSamplingOptions ps;
      ps.distance_mm = 800.0;
      ps.tilt_deg = tilt;
      const auto poses =
          synth::SampleGearPoses(camera, gear, frames, 1000 + static_cast<int>(tilt * 10), ps);
      synth::GearOccluder occ;
      occ.fraction = hide;
      std::vector<synth::GearFrame> rendered;
      for (int f = 0; f < frames; ++f) {
        occ.start_deg = 97.0 * f;
        render.imaging.seed = 7 + f;
        rendered.push_back(synth::RenderGearFrame(camera, gear, poses[f], occ, render, f));
        if (verbose)
          std::fprintf(stderr, "tilt %.1f hide %.1f frame %d: %d visible corners\n", tilt, hide, f,
                       rendered.back().truth.visible_corners());
      }
      for (SubpixelMethod method : methods) {
        std::vector<double> ce, ne, nce, cr, sc, sn, ms;
        int ok = 0, amb = 0;
        for (const auto& fr : rendered) {
          const FrameScore s = Score(fr, camera, gear, method, verbose);
          if (!s.ok) {
            std::fprintf(stderr, "  frame failed (%s): %s\n", ToString(method).c_str(),
                         s.error.c_str());
            continue;
          }
          ++ok;
          amb += s.ambiguous;
          ce.push_back(s.center_err);
          ne.push_back(s.normal_err);
          nce.push_back(s.naive_center_err);
          cr.push_back(s.corner_rms_px);
          sc.push_back(s.sigma_center);
          sn.push_back(s.sigma_normal_deg);
          ms.push_back(s.ms);
        }
        const char* name = method == SubpixelMethod::kEdgeIntersection ? "ours" : "paper-quad";
        std::printf(
            "%-6.1f %-5.0f %-10s %2d/%-2d %4d %11.5f %11.5f %11.4f %10.3f %9.5f %9.5f %6.0f\n",
            tilt, 100 * hide, name, ok, frames, amb, Median(ce), Median(ne), Median(nce),
            Median(cr), Median(sc), Median(sn), Median(ms));
        std::fflush(stdout);
      }
    }
  }

  if (only_tilt >= 0) return 0;
  // The image alone (no prior): how often is the normal resolved, and by which cue?
  {
    std::printf("\n%-6s %-10s %-30s\n", "tilt", "resolved", "centre error mm (resolved frames)");
    for (double tilt : {2.0, 10.0}) {
      synth::GearPoseSamplingOptions ps;
      ps.tilt_deg = tilt;
      const auto poses = synth::SampleGearPoses(camera, gear, frames, 77, ps);
      int resolved = 0;
      std::vector<double> ce;
      for (int f = 0; f < frames; ++f) {
        const auto fr = synth::RenderGearFrame(camera, gear, poses[f], {}, render, f);
        const FrameScore s =
            Score(fr, camera, gear, SubpixelMethod::kEdgeIntersection, verbose, false);
        if (s.ok && !s.ambiguous) {
          ++resolved;
          ce.push_back(s.center_err);
        }
      }
      std::printf("%-6.1f %4d/%-5d %11.5f\n", tilt, resolved, frames, Median(ce));
    }
  }

  // Repeatability: one pose, several noise seeds.
  {
    synth::GearPoseSamplingOptions ps;
    ps.tilt_deg = 5.0;
    const auto pose = synth::SampleGearPoses(camera, gear, 1, 99, ps)[0];
    std::vector<Eigen::Vector3d> centers;
    std::vector<double> sigmas, errs;
    for (int s = 0; s < seeds; ++s) {
      render.imaging.seed = 500 + s;
      const auto fr = synth::RenderGearFrame(camera, gear, pose, {}, render, s);
      const FrameScore sc = Score(fr, camera, gear, SubpixelMethod::kEdgeIntersection, verbose);
      if (!sc.ok) continue;
      centers.push_back(sc.center);
      sigmas.push_back(sc.sigma_center);
      errs.push_back(sc.center_err);
    }
    std::printf(
        "\nrepeatability (tilt 5°, %zu/%d seeds): σ(centre) observed %.5f mm, reported "
        "median %.5f mm, ratio observed/reported %.2f; median error %.5f mm\n",
        centers.size(), seeds, StdDev(centers), Median(sigmas), StdDev(centers) / Median(sigmas),
        Median(errs));
  }
  return 0;
}
