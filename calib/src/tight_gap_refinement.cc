#include "tight_gap_refinement.h"

#include <algorithm>
#include <cmath>

#include "circlemetry/core/parallel.h"

namespace circlemetry {
namespace {

// Whether ellipse x has a boundary point inside ellipse y.
bool ReachesInto(const EllipseParams& x, const EllipseParams& y) {
  const Conic Q = ConicFromEllipse(y);
  const double inside = ConicValue(Q, y.center());
  const double c = std::cos(x.angle_rad), s = std::sin(x.angle_rad);
  for (int k = 0; k < 32; ++k) {
    const double t = 2 * M_PI * k / 32;
    const Eigen::Vector2d l(x.a * std::cos(t), x.b * std::sin(t));
    const Eigen::Vector2d p(x.cx + c * l.x() - s * l.y(), x.cy + s * l.x() + c * l.y());
    if (ConicValue(Q, p) * inside > 0) return true;
  }
  return false;
}

// Circles that can bound a neighbour's edge profiles: the contours among `ellipses` that overlap
// no smaller one (a blob of two merged circles overlaps both; candidates of the same circle are
// not told apart, which is harmless).
std::vector<EllipseParams> SeparateContours(const std::vector<EllipseParams>& ellipses) {
  std::vector<EllipseParams> out;
  for (const EllipseParams& x : ellipses) {
    bool merged = false;
    for (const EllipseParams& y : ellipses) {
      if (merged) break;
      merged = !SameCircle(x, y) && y.a * y.b < x.a * x.b &&
               (x.center() - y.center()).norm() < x.a + y.a &&
               (ReachesInto(x, y) || ReachesInto(y, x));
    }
    if (!merged) out.push_back(x);
  }
  return out;
}

}  // namespace

bool SameCircle(const EllipseParams& x, const EllipseParams& y) {
  return (x.center() - y.center()).norm() < 0.5 * std::min(x.b, y.b);
}

double FinalHalfWindow(const CircleEdgeOptions& eo, double spread_px) {
  return std::max(eo.min_half_window_px, eo.window_per_edge_width * spread_px);
}

bool ClearanceBinds(const CircleEdgeOptions& eo, const CircleEdgeResult& fit) {
  return fit.ok() && eo.outer_clearance_px > 0 &&
         std::max(eo.outer_clearance_px, 1.5) < FinalHalfWindow(eo, fit.edge_spread_px);
}

CircleEdgeResult RefineBetweenNeighbours(const cv::Mat& gray, CircleEdgeResult first,
                                         const CircleEdgeOptions& eo,
                                         const std::vector<EllipseParams>& neighbours) {
  if (!ClearanceBinds(eo, first) || neighbours.empty()) return first;
  const double window = FinalHalfWindow(eo, first.edge_spread_px);
  CircleEdgeOptions again = eo;
  // `first` is good to a small fraction of a pixel: the first window only has to cover the edge.
  again.initial_half_window_px = window;
  CircleEdgeResult f = RefineCircleEdge(gray, first.fit.ellipse, again, neighbours);
  // The correction is a fraction of the blur width; a contour that jumps further is no circle
  // between neighbours (clutter, a merged blob).
  const double moved = f.ok() ? (f.fit.ellipse.center() - first.fit.ellipse.center()).norm() : 0.0;
  return f.ok() && moved <= 0.5 + 0.05 * first.fit.ellipse.b ? f : first;
}

std::vector<EllipseParams> NeighboursWithin(const EllipseParams& e,
                                            const std::vector<EllipseParams>& ellipses,
                                            double reach) {
  std::vector<EllipseParams> out;
  for (const EllipseParams& q : ellipses) {
    if (SameCircle(q, e)) continue;
    if ((q.center() - e.center()).norm() >= e.a + q.a + reach) continue;
    // One overlapping this is no neighbour across a gap.
    if (ReachesInto(q, e) || ReachesInto(e, q)) continue;
    out.push_back(q);
  }
  return out;
}

void RemeasureBetweenNeighbours(const cv::Mat& gray, const std::vector<EllipseParams>& coarse,
                                const std::vector<double>& clearance,
                                const CircleEdgeOptions& edges, bool parallel,
                                std::vector<CircleEdgeResult>* fits) {
  const int n = fits->size();
  std::vector<int> tight;
  for (int i = 0; i < n; ++i) {
    CircleEdgeOptions eo = edges;
    eo.outer_clearance_px = clearance[i];
    if (ClearanceBinds(eo, (*fits)[i])) tight.push_back(i);
  }
  if (tight.empty()) return;  // ordinary gaps: nothing to measure again, nothing to copy
  std::vector<CircleEdgeResult> between = *fits;
  std::vector<EllipseParams> current;
  auto refine_between = [&](int k) {
    const int i = tight[k];
    CircleEdgeOptions eo = edges;
    eo.outer_clearance_px = clearance[i];
    const CircleEdgeResult& first = (*fits)[i];
    const double reach = 2 * FinalHalfWindow(eo, first.edge_spread_px) + 2;
    between[i] = RefineBetweenNeighbours(gray, first, eo,
                                         NeighboursWithin(first.fit.ellipse, current, reach));
  };

  for (int round = 0; round < 2; ++round) {
    // A candidate whose contour failed may still be a circle (the recovery step finds some of
    // them later): its coarse ellipse bounds the profiles that would run into it.
    current.clear();
    for (int i = 0; i < n; ++i) {
      current.push_back(between[i].ok() ? between[i].fit.ellipse : coarse[i]);
    }
    current = SeparateContours(current);
    ParallelFor(0, static_cast<int>(tight.size()), refine_between, parallel ? 0 : 1);
  }
  *fits = std::move(between);
}

}  // namespace circlemetry
#include "circlemetry/core/parallel.h"
