// The synthetic calibration scene the solver tests share: the 1/4-scale paper camera and a
// 12 × 9 board of 6 mm circles at 12 mm, seen in views tilted 10–50° (header-only, like
// disc_board_renderer.h). Observations are made by each test, which decides what it measures.
#pragma once

#include <cstdint>
#include <vector>

#include "circlemetry/calib/board.h"
#include "circlemetry/core/camera.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry {

struct SyntheticBoardScene {
  Camera camera;
  BoardSpec board;
  std::vector<synth::RigidPose> poses;
};

inline SyntheticBoardScene MakeSyntheticBoardScene(int views, uint64_t seed) {
  SyntheticBoardScene s;
  s.camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  s.board.rows = 9;
  s.board.cols = 12;
  s.board.spacing_mm = 12.0;  // centres span 132 × 96 mm
  s.board.diameter_mm = 6.0;
  synth::BoardPoseSamplingOptions o;
  o.min_tilt_deg = 10.0;
  o.max_tilt_deg = 50.0;
  s.poses = synth::SampleBoardPoses(s.camera, s.board, views, seed, o);
  return s;
}

}  // namespace circlemetry
