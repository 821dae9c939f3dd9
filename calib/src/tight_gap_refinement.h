// Circles whose neighbours come closer than a blurred edge is wide (gaps of a few px, e.g. BoofCV's
// hexagonal boards): one clearance per circle cuts every edge profile short and leaves the outer
// plateau unseen, which biases border circles by up to 0.1 px. These are measured again with the
// neighbours' contours given to the refiner, so that each profile stops in the middle of its own
// gap (circle_edge_refiner.h, docs/detection.md "Tight gaps"). Circles whose windows the clearance
// did not cut are never touched. Internal to the detector.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "circlemetry/calib/circle_edge_refiner.h"
#include "circlemetry/core/conic.h"

namespace circlemetry {

// Two contours of one circle: centres closer than half the smaller semi-minor axis (the
// detector's rule for candidates that converged onto the same circle).
bool SameCircle(const EllipseParams& x, const EllipseParams& y);

// Whether eo.outer_clearance_px cut the final windows of `fit` short.
bool ClearanceBinds(const CircleEdgeOptions& eo, const CircleEdgeResult& fit);

// Half-width of the refiner's final windows for a circle whose edges are `spread_px` wide.
double FinalHalfWindow(const CircleEdgeOptions& eo, double spread_px);

// The ellipses among `ellipses` whose boundary may come within `reach` px of the boundary of `e`,
// without `e` itself (nor other candidates of the same circle, nor one that overlaps it).
std::vector<EllipseParams> NeighboursWithin(const EllipseParams& e,
                                            const std::vector<EllipseParams>& ellipses,
                                            double reach);

// Where the clearance binds, `first` measured again between `neighbours`; `first` itself when that
// fails or jumps further than a blur correction can (clutter, a merged blob).
CircleEdgeResult RefineBetweenNeighbours(const cv::Mat& gray, CircleEdgeResult first,
                                         const CircleEdgeOptions& eo,
                                         const std::vector<EllipseParams>& neighbours);

// Every fit in `fits` whose clearance (`clearance`, per candidate) binds is measured again, twice:
// the first round's contours of such circles are biased themselves (up to 0.1 px at σ = 1.5 px
// blur) and the midpoints inherit that; the second round starts from the neighbours' corrected
// contours. `coarse` are the candidates' coarse ellipses: a candidate whose contour failed may
// still be a circle, and it bounds the profiles that would run into it.
void RemeasureBetweenNeighbours(const cv::Mat& gray, const std::vector<EllipseParams>& coarse,
                                const std::vector<double>& clearance,
                                const CircleEdgeOptions& edges, bool parallel,
                                std::vector<CircleEdgeResult>* fits);

}  // namespace circlemetry
