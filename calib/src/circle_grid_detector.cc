#include "circlemetry/calib/circle_grid_detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/gray_levels.h"
#include "circlemetry/core/image_io.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/parallel.h"
#include "circlemetry/core/timing.h"
#include "missing_circle_prediction.h"
#include "tight_gap_refinement.h"

namespace circlemetry {
namespace {

using Clock = std::chrono::steady_clock;
EllipseParams MomentEllipse(const BlobCandidate& c) {
  EllipseParams e;
  e.cx = c.center.x();
  e.cy = c.center.y();
  e.a = c.semi_major();
  e.b = std::max(0.5, c.semi_minor());
  e.angle_rad = c.angle_rad();
  return e;
}

// Board indices for the accepted fits `fits[kept[k]]` (ord.board_index[k] labels kept[k]).
GridOrderingResult OrderFits(const std::vector<CircleEdgeResult>& fits,
                             const std::vector<int>& kept, const BoardSpec& board,
                             const GridOrderingOptions& options) {
  std::vector<Eigen::Vector2d> centers;
  std::vector<double> radii;
  for (int i : kept) {
    centers.push_back(fits[i].fit.ellipse.center());
    radii.push_back(std::sqrt(fits[i].fit.ellipse.a * fits[i].fit.ellipse.b));
  }
  return OrderCircleGrid(centers, radii, board, options);
}

// The circles the coarse stage missed, refined where the labelled lattice `ord` (of
// fits[kept]) predicts them (missing_circle_prediction.h): contours of the predicted size near the
// predicted place that duplicate no circle already found.
std::vector<CircleEdgeResult> RecoverMissingCircles(const cv::Mat& gray, const BoardSpec& board,
                                                    const DetectorOptions& opt,
                                                    const GridOrderingResult& ord,
                                                    const std::vector<CircleEdgeResult>& fits,
                                                    const std::vector<int>& kept) {
  std::vector<int> labels;
  std::vector<Eigen::Vector2d> labelled, found_centers;
  std::vector<EllipseParams> known;
  for (size_t k = 0; k < kept.size(); ++k) {
    const EllipseParams& e = fits[kept[k]].fit.ellipse;
    known.push_back(e);
    found_centers.push_back(e.center());
    if (ord.board_index[k] < 0) continue;
    labels.push_back(ord.board_index[k]);
    labelled.push_back(e.center());
  }
  std::vector<CircleEdgeResult> recovered;
  for (const PredictedCircle& p :
       PredictMissingCircles(board, labels, labelled, gray.cols, gray.rows)) {
    const double r_pred = std::sqrt(p.ellipse.a * p.ellipse.b);
    CircleEdgeOptions eo = opt.edges;
    eo.outer_clearance_px = std::max(1.5, 0.5 * (p.spacing_px - 2 * r_pred));
    // The prediction is good to a pixel or so; the window only has to cover that.
    if (eo.initial_half_window_px <= 0) {
      eo.initial_half_window_px = std::max(eo.min_half_window_px, 0.25 * p.ellipse.b + 1.0);
    }
    CircleEdgeResult f = RefineCircleEdge(gray, p.ellipse, eo);
    if (!f.ok()) continue;
    if (ClearanceBinds(eo, f)) {
      const double reach = 2 * FinalHalfWindow(eo, f.edge_spread_px) + 2;
      const std::vector<EllipseParams> neighbours = NeighboursWithin(f.fit.ellipse, known, reach);
      f = RefineBetweenNeighbours(gray, std::move(f), eo, neighbours);
    }
    const EllipseParams& e = f.fit.ellipse;
    const double size_ratio = std::sqrt(e.a * e.b) / r_pred;
    if ((e.center() - p.ellipse.center()).norm() > 0.25 * p.spacing_px || size_ratio < 0.7 ||
        size_ratio > 1.4) {
      continue;
    }
    bool duplicate = false;
    for (const Eigen::Vector2d& c : found_centers) duplicate |= (c - e.center()).norm() < 0.5 * e.b;
    if (duplicate) continue;
    found_centers.push_back(e.center());
    recovered.push_back(std::move(f));
  }
  return recovered;
}

// Circles as large relative to their spacing as board.yaml says? Over a small patch of the board
// the image is an affine map A of the board, under which a circle of radius r covers an ellipse
// with √(ab) = r·√|det A| and two lattice steps span |det A| times their board area, so
// √(ab) / √|step_u × step_v| is r / √|S_u × S_v| in every view, whatever the tilt or distortion.
// Returns the measured-to-spec ratio of that number (median over the circles with both
// neighbours), or 0 when too few circles have them.
double CircleSizeToSpacingRatio(const BoardSpec& board,
                                const std::vector<CircleObservation>& circles) {
  std::vector<const CircleObservation*> by_index(board.NumCircles(), nullptr);
  for (const CircleObservation& c : circles) {
    if (c.index >= 0 && c.index < board.NumCircles()) by_index[c.index] = &c;
  }
  std::vector<double> ratios;
  for (int i = 0; i + 1 < board.rows; ++i) {
    for (int j = 0; j + 1 < board.cols; ++j) {
      const CircleObservation* c = by_index[i * board.cols + j];
      const CircleObservation* u = by_index[i * board.cols + j + 1];
      const CircleObservation* v = by_index[(i + 1) * board.cols + j];
      if (!c || !u || !v) continue;
      const Eigen::Vector2d du = u->center_px - c->center_px, dv = v->center_px - c->center_px;
      const Eigen::Vector3d Su = board.CircleCenter(i, j + 1) - board.CircleCenter(i, j);
      const Eigen::Vector3d Sv = board.CircleCenter(i + 1, j) - board.CircleCenter(i, j);
      const double image_area = std::abs(du.x() * dv.y() - du.y() * dv.x());
      const double board_area = std::abs(Su.x() * Sv.y() - Su.y() * Sv.x());
      if (!(image_area > 0.0) || !(board_area > 0.0)) continue;
      const double measured = std::sqrt(c->ellipse.a * c->ellipse.b) / std::sqrt(image_area);
      const double spec = board.radius_mm() / std::sqrt(board_area);
      ratios.push_back(measured / spec);
    }
  }
  if (ratios.size() < 4) return 0.0;
  std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
  return ratios[ratios.size() / 2];
}

struct Attempt {
  DetectionResult result;
  GridOrderingStatus ordering = GridOrderingStatus::kNoLattice;
};

Attempt DetectOnce(const cv::Mat& gray, const BoardSpec& board, const DetectorOptions& opt,
                   const std::string& source, int downscale) {
  Attempt at;
  DetectionResult& res = at.result;
  DetectionStats& st = res.stats;
  auto t0 = Clock::now();

  BlobCandidateOptions bopt = opt.blobs;
  bopt.downscale = downscale;
  BlobCandidateStats bst;
  const std::vector<BlobCandidate> cands = FindBlobCandidates(gray, board.polarity, bopt, &bst);
  st.downscale = bst.downscale;
  st.candidates = cands.size();
  st.time_candidates_ms = MsSince(t0);

  // Free room around each candidate: half the gap to its nearest neighbour, so that no edge
  // profile reaches into the next circle.
  auto t1 = Clock::now();
  const int n = cands.size();
  std::vector<double> radius(n), clearance(n, 0.0);
  for (int i = 0; i < n; ++i) radius[i] = std::sqrt(cands[i].area_px / M_PI);
  for (int i = 0; i < n; ++i) {
    double gap = std::numeric_limits<double>::infinity();
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      gap = std::min(gap, (cands[i].center - cands[j].center).norm() - radius[i] - radius[j]);
    }
    clearance[i] = std::isfinite(gap) ? std::max(1.5, 0.5 * gap) : 0.0;
  }
  std::vector<CircleEdgeResult> fits(n);
  ParallelFor(
      0, n,
      [&](int i) {
        CircleEdgeOptions eo = opt.edges;
        eo.outer_clearance_px = clearance[i];
        // The coarse boundary is off by up to about one reduced pixel.
        if (eo.initial_half_window_px <= 0) {
          eo.initial_half_window_px = std::max(eo.min_half_window_px, 1.5 * st.downscale + 2.0);
        }
        fits[i] = RefineCircleEdge(gray, MomentEllipse(cands[i]), eo);
      },
      opt.parallel ? 0 : 1);
  // Tight gaps: circles whose neighbours come closer than a blurred edge is wide are measured
  // again between the neighbours' contours (tight_gap_refinement.h).
  std::vector<EllipseParams> coarse(n);
  for (int i = 0; i < n; ++i) coarse[i] = MomentEllipse(cands[i]);
  RemeasureBetweenNeighbours(gray, coarse, clearance, opt.edges, opt.parallel, &fits);

  // Accepted fits; candidates that converged onto the same circle are merged.
  std::vector<int> kept;
  for (int i = 0; i < n; ++i) {
    if (!fits[i].ok()) {
      ++st.circles_rejected;
      continue;
    }
    bool duplicate = false;
    for (int& k : kept) {
      if (SameCircle(fits[i].fit.ellipse, fits[k].fit.ellipse)) {
        if (fits[i].edge_points.size() > fits[k].edge_points.size()) k = i;
        duplicate = true;
        break;
      }
    }
    if (!duplicate) kept.push_back(i);
  }
  st.circles_fitted = kept.size();
  st.time_refine_ms = MsSince(t1);

  auto t2 = Clock::now();
  GridOrderingResult ord = OrderFits(fits, kept, board, opt.ordering);
  st.time_ordering_ms = MsSince(t2);

  if (ord.status == GridOrderingStatus::kPartial && opt.recover_missing_circles) {
    auto t3 = Clock::now();
    std::vector<CircleEdgeResult> recovered =
        RecoverMissingCircles(gray, board, opt, ord, fits, kept);
    if (!recovered.empty()) {
      std::vector<int> kept_more = kept;
      for (CircleEdgeResult& f : recovered) {
        fits.push_back(std::move(f));
        kept_more.push_back(fits.size() - 1);
      }
      GridOrderingResult again = OrderFits(fits, kept_more, board, opt.ordering);
      // The recovered circles must only add labels: if the first labelling changes, keep it.
      bool consistent =
          again.status == GridOrderingStatus::kOk || again.status == GridOrderingStatus::kPartial;
      for (size_t k = 0; consistent && k < ord.board_index.size(); ++k) {
        consistent = ord.board_index[k] < 0 || again.board_index[k] == ord.board_index[k];
      }
      if (consistent) {
        ord = std::move(again);
        kept = std::move(kept_more);
        st.circles_recovered = recovered.size();
      }
    }
    st.time_recovery_ms = MsSince(t3);
  }
  st.lattice_size = ord.lattice_size;
  at.ordering = ord.status;
  res.orientation_by_rule = ord.orientation_by_rule;

  ViewObservations& obs = res.observations;
  obs.source = source;
  obs.image_width = gray.cols;
  obs.image_height = gray.rows;
  if (ord.status == GridOrderingStatus::kOk || ord.status == GridOrderingStatus::kPartial) {
    for (size_t k = 0; k < kept.size(); ++k) {
      if (ord.board_index[k] < 0) continue;
      const CircleEdgeResult& f = fits[kept[k]];
      CircleObservation c;
      c.index = ord.board_index[k];
      c.center_px = f.center_px;
      c.ellipse = f.fit.ellipse;
      c.fit_rms_px = f.fit.rms_residual_px;
      c.num_edge_points = f.edge_points.size();
      obs.circles.push_back(c);
    }
    std::sort(
        obs.circles.begin(), obs.circles.end(),
        [](const CircleObservation& a, const CircleObservation& b) { return a.index < b.index; });
  }
  // A lattice that fits the board's rows and columns can still come from another board: the
  // circles' size relative to their spacing tells (the iterate and exact methods need the true
  // radius, so a wrong diameter_mm would bias them silently).
  GridOrderingStatus status = ord.status;
  std::string scale_mismatch;
  if (status == GridOrderingStatus::kOk || status == GridOrderingStatus::kPartial) {
    const double ratio = CircleSizeToSpacingRatio(board, obs.circles);
    st.circle_size_ratio = ratio;
    if (ratio > 0.0 && std::abs(ratio - 1.0) > opt.max_circle_size_mismatch) {
      std::ostringstream m;
      m.precision(3);
      m << "the circles are " << ratio << "x the size relative to their spacing that the board "
        << "spec says (diameter_mm " << board.diameter_mm << ", spacing_mm " << board.spacing_mm
        << "): check the board spec";
      scale_mismatch = m.str();
      status = GridOrderingStatus::kBoardMismatch;
      obs.circles.clear();
    }
  }
  std::ostringstream why;
  why << source << ": ";
  switch (status) {
    case GridOrderingStatus::kOk:
      res.status = DetectionStatus::kOk;
      break;
    case GridOrderingStatus::kPartial:
      res.status = DetectionStatus::kPartial;
      why << ord.message;
      break;
    case GridOrderingStatus::kPartialAmbiguous:
      res.status = DetectionStatus::kAmbiguousOrdering;
      why << ord.message;
      break;
    case GridOrderingStatus::kBoardMismatch:
      res.status = DetectionStatus::kBoardMismatch;
      why << (scale_mismatch.empty() ? ord.message : scale_mismatch);
      break;
    case GridOrderingStatus::kNoLattice:
      res.status = DetectionStatus::kNotFound;
      if (int(kept.size()) < std::min(5, board.NumCircles())) {
        why << "board not found: only " << kept.size() << " circle(s) of the expected polarity ("
            << ToString(board.polarity) << ") among " << n << " blob candidates";
      } else {
        why << "board not found: " << ord.message;
      }
      break;
  }
  if (res.status != DetectionStatus::kOk) {
    why << " [" << st.circles_fitted << " circles fitted, " << st.circles_rejected
        << " candidates rejected, coarse scale 1/" << st.downscale << "]";
    res.message = why.str();
  }
  return at;
}

}  // namespace

std::string ToString(DetectionStatus s) { return EnumName(s); }

DetectionResult DetectCircleGrid(const cv::Mat& image, const BoardSpec& board,
                                 const DetectorOptions& opt, const std::string& source) {
  opt.Validate();
  const auto t0 = Clock::now();
  if (image.empty()) throw InputError(source + ": empty image");
  board.Validate(source + " (board)");
  cv::Mat gray;
  if (image.type() == CV_8UC1 || image.type() == CV_16UC1) {
    gray = image;
  } else if (image.type() == CV_8UC3 || image.type() == CV_16UC3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else {
    throw InputError(source + ": unsupported image type " + cv::typeToString(image.type()) +
                     " (need 8- or 16-bit gray)");
  }
  if (gray.cols < 16 || gray.rows < 16) throw InputError(source + ": image too small");
  // Edge contrast limits follow the data's real range, measured once for every circle.
  DetectorOptions options = opt;
  if (gray.depth() == CV_16U && !options.edges.gray_levels) {
    options.edges.gray_levels = MeasureGrayLevels(gray);
  }

  const auto rank = [](const Attempt& a) {
    return a.result.ok() ? 3 : a.result.status == DetectionStatus::kPartial ? 2 : 0;
  };
  Attempt at = DetectOnce(gray, board, options, source, options.blobs.downscale);
  const int long_side = std::max(gray.cols, gray.rows);
  int attempts = 1;
  for (int scale = at.result.stats.downscale / 2;
       !at.result.ok() && options.retry_at_finer_scale && scale >= 1 &&
       long_side / scale <= std::max(1, options.max_retry_coarse_size);
       scale /= 2) {
    Attempt finer = DetectOnce(gray, board, options, source, scale);
    ++attempts;
    if (rank(finer) > rank(at) ||
        (rank(finer) == rank(at) &&
         finer.result.observations.circles.size() > at.result.observations.circles.size())) {
      at = std::move(finer);
    }
  }
  at.result.stats.attempts = attempts;
  at.result.stats.time_total_ms = MsSince(t0);
  return at.result;
}

DetectionResult DetectCircleGridInFile(const std::string& path, const BoardSpec& board,
                                       const DetectorOptions& options) {
  return DetectCircleGrid(LoadImageGray(path), board, options, path);
}

void DetectorOptions::Validate() const {
  blobs.Validate();
  edges.Validate();
  ordering.Validate();
  const OptionChecks check("detector options");
  check.AtLeast(max_retry_coarse_size, 16, "max_retry_coarse_size");
  check.Positive(max_circle_size_mismatch, "max_circle_size_mismatch");
}

}  // namespace circlemetry
