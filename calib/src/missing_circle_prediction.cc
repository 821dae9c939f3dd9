#include "missing_circle_prediction.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/calib3d.hpp>

namespace circlemetry {

std::vector<PredictedCircle> PredictMissingCircles(
    const BoardSpec& board, const std::vector<int>& labelled_index,
    const std::vector<Eigen::Vector2d>& labelled_center, int image_width, int image_height,
    int neighbours) {
  std::vector<PredictedCircle> out;
  const int total = board.NumCircles();
  std::vector<bool> found(total, false);
  for (int i : labelled_index) {
    if (i >= 0 && i < total) found[i] = true;
  }
  const std::vector<Eigen::Vector3d> board_xy = board.CircleCenters();
  // Nearest-neighbour distance on the board (the lattice step); neighbours farther than three
  // steps describe a different part of a curved (distorted) grid.
  double step = std::numeric_limits<double>::infinity();
  for (int j = 1; j < total; ++j)
    step = std::min(step, (board_xy[j] - board_xy[0]).head<2>().norm());

  for (int missing = 0; missing < total; ++missing) {
    if (found[missing]) continue;
    const Eigen::Vector2d target = board_xy[missing].head<2>();
    std::vector<int> order(labelled_index.size());
    std::iota(order.begin(), order.end(), 0);
    const auto board_dist = [&](int k) {
      return (board_xy[labelled_index[k]].head<2>() - target).norm();
    };
    const int k_use = std::min<int>(neighbours, order.size());
    std::partial_sort(order.begin(), order.begin() + k_use, order.end(),
                      [&](int a, int b) { return board_dist(a) < board_dist(b); });
    std::vector<cv::Point2d> src, dst;
    for (int q = 0; q < k_use; ++q) {
      if (board_dist(order[q]) > 3 * step) break;
      // Coordinates relative to the missing circle: its outline is then the circle of radius r
      // about the plane origin, which ImageOfCircle maps.
      const Eigen::Vector2d rel = board_xy[labelled_index[order[q]]].head<2>() - target;
      src.emplace_back(rel.x(), rel.y());
      dst.emplace_back(labelled_center[order[q]].x(), labelled_center[order[q]].y());
    }
    if (src.size() < 4) continue;
    const cv::Mat Hcv = cv::findHomography(src, dst, 0);
    if (Hcv.empty()) continue;  // collinear neighbours
    Eigen::Matrix3d H;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) H(r, c) = Hcv.at<double>(r, c);
    const EllipseFromConicResult e = EllipseFromConic(ImageOfCircle(H, board.radius_mm()));
    if (!e.ellipse) continue;
    const EllipseParams& el = *e.ellipse;
    if (el.cx < -el.a || el.cy < -el.a || el.cx > image_width - 1 + el.a ||
        el.cy > image_height - 1 + el.a) {
      continue;
    }
    PredictedCircle p;
    p.index = missing;
    p.ellipse = el;
    p.spacing_px = std::numeric_limits<double>::infinity();
    for (size_t q = 0; q < dst.size(); ++q) {
      if (std::hypot(src[q].x, src[q].y) > 1.01 * step) continue;
      p.spacing_px = std::min(p.spacing_px, std::hypot(dst[q].x - el.cx, dst[q].y - el.cy));
    }
    if (!std::isfinite(p.spacing_px)) {  // no direct neighbour labelled: the homography's scale
      const Eigen::Vector3d a = H * Eigen::Vector3d(0, 0, 1), b = H * Eigen::Vector3d(step, 0, 1);
      p.spacing_px = (a.hnormalized() - b.hnormalized()).norm();
    }
    out.push_back(p);
  }
  return out;
}

}  // namespace circlemetry
