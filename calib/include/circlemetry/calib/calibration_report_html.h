// The calibration report for people: one self-contained HTML page (every figure a PNG data URI,
// no script, no external resource) that shows whether a calibration can be trusted
// (docs/calibration.md, "The HTML report"):
//
//   warnings     CalibrationWarnings of the first result, each with its reason and what to do;
//   coverage     every observed circle centre of every used view over the image, coloured by view,
//                with the image border and the cells of the coverage grid that hold none shaded;
//   residuals    the residual vectors (observed − predicted) of all views at one magnification,
//                with a scale bar;
//   histogram    of the residual coordinates with the normal density of the estimated σ, and the
//                per-view rms ranked worst first, outlier views in red;
//   uncertainty  a heat map of the projection uncertainty over the image at one distance, with a
//                colour bar and labelled contours;
//   comparison   the parameters of every method side by side (FormatCalibrationComparison's
//                table), and a table of the views (rms, tilt, distance, rejection reason).
//
// Usage (what calib_circles --report-html DIR does):
//   HtmlReportOptions options;
//   options.command_line = "calib_circles ...";
//   WriteFileAtomic(dir + "/report.html", CalibrationReportHtml(results, detection, options));
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "circlemetry/calib/calibrate.h"
#include "circlemetry/calib/calibration_report.h"
#include "circlemetry/calib/calibration_warnings.h"
#include "circlemetry/calib/uncertainty.h"

namespace circlemetry {

struct HtmlReportOptions {
  // Depth (camera-frame z, mm) of the points whose projection uncertainty the heat map shows;
  // 0: the mean board distance of the first result.
  double uncertainty_depth_mm = 0.0;
  // The heat map is evaluated on a cols × rows grid of pixels (ProjectionUncertaintyOnGrid).
  int uncertainty_grid_cols = 24;
  int uncertainty_grid_rows = 18;
  // Magnification of the residual vectors; 0: automatic, so that the 95th percentile of the
  // residual lengths is drawn as at most 4 % of the image diagonal (a 1-2-5 value).
  double residual_scale = 0.0;
  CalibrationWarningOptions warnings;
  std::string title = "Calibration report";
  std::string command_line;  // shown under the title when not empty

  // Throws InputError naming the first field out of range.
  void Validate() const;
};

// Projection uncertainty (uncertainty.h: ProjectionUncertaintyAtPixels, both rules) on a
// cols × rows grid of pixels from corner to corner, pixel (i, j) = (i·(W − 1)/(cols − 1),
// j·(H − 1)/(rows − 1)): its corners and, for odd sizes, its centre are the pixels of
// CalibrationUncertainty::projection. Row-major, row 0 at the top; a pixel whose ray cannot be
// found has ok = false.
struct ProjectionUncertaintyMap {
  int cols = 0;
  int rows = 0;
  double depth_mm = 0.0;
  std::vector<ProjectionUncertainty> values;  // one per grid pixel
};

// Throws InputError when the grid has fewer than 2 or more than 1000 pixels on a side, and as
// ProjectionUncertaintyAtPixels does (no uncertainty in `result`, depth_mm not positive).
ProjectionUncertaintyMap ProjectionUncertaintyOnGrid(const CalibrationResult& result,
                                                     double depth_mm, int cols, int rows);

// The page for `results` (results[0] is the chosen method, the rest the comparisons, as
// calib_circles makes them) and the detector's record of every input image. Throws InputError
// when `results` is empty or results[0] failed or used no view (there is nothing to judge).
std::string CalibrationReportHtml(const std::vector<CalibrationResult>& results,
                                  const std::vector<ViewDetectionRecord>& detection,
                                  const HtmlReportOptions& options = {});

}  // namespace circlemetry
