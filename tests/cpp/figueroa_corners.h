// mrcal's figueroa cam0 corners (dataset mrcal_doc_figueroa_overpass_board_observations,
// extracted/cam0_corners.txt: lines `frame row col x y weight`) as point observations, for the
// tests that calibrate on them (calib_start_test.cc, calib_figueroa_test.cc; header-only, like
// synthetic_board_scene.h). A 10×10 chessboard of 77 mm squares seen by a 6016×4016 camera in 186
// views. The corners have no extent, so the "circles" get a 1 µm diameter (eccentricity nil).
// Corners mrgingham marked missing or mrcal marked outliers (weight ≤ 0) are left out; the others
// count with unit weight or with mrgingham's (1, 0.5, 0.25, 0.125 for decimation levels 0-3), which
// are mrcal's weights and ours (CircleObservation::weight) alike.
#pragma once

#include <Eigen/Core>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "../../calib/src/calibrate_bundle.h"
#include "circlemetry/calib/board.h"
#include "circlemetry/calib/observations.h"

namespace circlemetry {

struct FigueroaCorners {
  BoardSpec board;
  Eigen::Vector2i size{6016, 4016};
  std::vector<internal::BundleView> views;  // with the weights read (empty = all 1)
  std::vector<ViewObservations> observations;
  int points = 0;
};

enum class FigueroaWeights { kUnit, kMrgingham };

inline std::string FigueroaCornersPath(const std::string& datasets) {
  return datasets + "/mrcal_doc_figueroa_overpass_board_observations/extracted/cam0_corners.txt";
}

inline bool ReadFigueroa(const std::string& path, FigueroaWeights weights, FigueroaCorners* out) {
  std::ifstream in(path);
  if (!in) return false;
  out->board.rows = 10;
  out->board.cols = 10;
  out->board.spacing_mm = 77.0;
  out->board.diameter_mm = 0.001;
  std::map<int, internal::BundleView> by_frame;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    int frame, row, col;
    double x, y, weight;
    if (!(s >> frame >> row >> col >> x >> y >> weight)) return false;
    if (weight <= 0) continue;
    internal::BundleView& view = by_frame[frame];
    view.indices.push_back(row * 10 + col);
    view.observed.emplace_back(x, y);
    if (weights == FigueroaWeights::kMrgingham) view.weights.push_back(weight);
  }
  for (auto& [frame, view] : by_frame) {
    ViewObservations obs;
    obs.source = "frame" + std::to_string(frame);
    obs.image_width = out->size.x();
    obs.image_height = out->size.y();
    for (size_t k = 0; k < view.indices.size(); ++k) {
      obs.circles.push_back({});
      obs.circles.back().index = view.indices[k];
      obs.circles.back().center_px = view.observed[k];
      obs.circles.back().weight = view.weight(k);
    }
    out->points += static_cast<int>(view.indices.size());
    out->observations.push_back(std::move(obs));
    out->views.push_back(std::move(view));
  }
  return true;
}

}  // namespace circlemetry
