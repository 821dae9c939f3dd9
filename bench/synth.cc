// Render time of a full-size (9216×7000, paper camera, mild distortion) board view and gear frame
// against the 5 s target, with the noise and blur a benchmark uses (σ_noise = 2 DN, σ_blur = 0.7).
//
//   build/bin/bench_synth [--repeats N]
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>

#include "circlemetry/calib/board.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"

using namespace circlemetry;
using namespace circlemetry::synth;

namespace {

double Seconds(const std::function<void()>& f, int repeats) {
  double best = 1e30;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best,
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  int repeats = 2;
  for (int i = 1; i + 1 < argc; ++i) {
    if (!std::strcmp(argv[i], "--repeats")) repeats = std::max(1, std::atoi(argv[i + 1]));
  }
  const Camera camera = PresetCamera(CameraPreset::kPaperMild);
  constexpr double kTargetSeconds = 5.0;

  BoardSpec board;  // 9 × 12 symmetric, 10 mm spacing, 5 mm circles
  const RigidPose board_pose = SampleBoardPoses(camera, board, 1, 7, {})[0];
  BoardRenderOptions bopt;
  bopt.imaging.read_noise_dn = 2.0;
  size_t board_circles = 0;
  const double t_board_ideal =
      Seconds([&] { RenderBoardIdeal(camera, board, board_pose, bopt); }, repeats);
  const double t_board = Seconds(
      [&] {
        board_circles = RenderBoardView(camera, board, board_pose, bopt).truth.centers_px.size();
      },
      repeats);

  GearSpec gear;  // 188.8 mm, 116 teeth
  gear.boss_diameter_mm = 180.0;
  gear.boss_height_mm = 20.0;
  GearPoseSamplingOptions gpo;
  gpo.tilt_deg = 12.0;
  const RigidPose gear_pose = SampleGearPoses(camera, gear, 1, 7, gpo)[0];
  GearRenderOptions gopt;
  gopt.imaging.read_noise_dn = 2.0;
  GearOccluder none;
  int visible = 0;
  const double t_gear_ideal =
      Seconds([&] { RenderGearIdeal(camera, gear, gear_pose, none, gopt); }, repeats);
  const double t_gear = Seconds(
      [&] {
        visible = RenderGearFrame(camera, gear, gear_pose, none, gopt).truth.visible_corners();
      },
      repeats);
  // The baseline: what a full-frame pass costs anyway (blur + noise + quantise of a flat frame).
  cv::Mat flat(camera.height(), camera.width(), CV_32F, cv::Scalar(200.0));
  ImagingOptions iopt;
  iopt.read_noise_dn = 2.0;
  const double t_flat = Seconds([&] { FormImage(flat, iopt); }, repeats);

  std::printf(
      "synthetic rendering, 9216x7000, paper camera (mild), noise 2 DN, blur 0.7 px, best of %d\n",
      repeats);
  std::printf("%-34s %10s %10s %12s\n", "scene", "ideal [s]", "total [s]", "total/5s");
  std::printf("%-34s %10.3f %10.3f %12.3f\n",
              ("board view (" + std::to_string(board_circles) + " circles)").c_str(), t_board_ideal,
              t_board, t_board / kTargetSeconds);
  std::printf("%-34s %10.3f %10.3f %12.3f\n",
              ("gear frame (12 deg, " + std::to_string(visible) + " corners vis.)").c_str(),
              t_gear_ideal, t_gear, t_gear / kTargetSeconds);
  std::printf("%-34s %10s %10.3f %12.3f\n", "flat frame: noise+quantise only", "-", t_flat,
              t_flat / kTargetSeconds);
  std::printf("target: <= %.1f s per full-size image: %s\n", kTargetSeconds,
              (t_board <= kTargetSeconds && t_gear <= kTargetSeconds) ? "met" : "NOT met");
  return 0;
}
