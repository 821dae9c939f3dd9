#include "circlemetry/calib/calibration_report_html.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "circlemetry/core/errors.h"
#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/robust_statistics.h"
#include "report_figures.h"

namespace circlemetry {
namespace {

namespace fig = figures;

std::string Fmt(const char* fmt, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

std::string Escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// The file name without its folders: legends and tables have no room for paths.
std::string ShortName(const std::string& source) {
  const std::string name = std::filesystem::path(source).filename().string();
  return name.empty() ? source : name;
}

// ASCII only for the Hershey fonts.
std::string Ascii(const std::string& s) {
  std::string out;
  for (unsigned char c : s) out += c < 128 ? static_cast<char>(c) : '?';
  return out;
}

// ---------------------------------------------------------------------------------------------
// Figures.

constexpr int kLeft = 95;    // room for y tick labels and the y label
constexpr int kTop = 66;     // title and subtitle
constexpr int kBottom = 75;  // x tick labels and the x label
constexpr int kPlotMaxWidth = 860;
constexpr int kPlotMaxHeight = 700;

std::vector<fig::LegendEntry> ViewLegend(const CalibrationResult& r) {
  std::vector<fig::LegendEntry> entries;
  int i = 0;
  for (const auto& v : r.views) {
    if (v.used) entries.push_back({fig::CategoricalColour(i), Ascii(ShortName(v.source))});
    ++i;
  }
  return entries;
}

void DrawImageBorder(cv::Mat& canvas, const fig::Plot& p, int w, int h) {
  cv::rectangle(canvas, p.Fixed(-0.5, -0.5), p.Fixed(w - 0.5, h - 0.5), fig::kBlack, 2, cv::LINE_AA,
                fig::kShift);
}

void Subtitle(cv::Mat& canvas, const std::string& text) {
  fig::Text(canvas, text, {canvas.cols / 2, 52}, fig::kTickFont, fig::Align::kCenter,
            cv::Scalar(60, 60, 60));
}

cv::Mat CoverageFigure(const CalibrationResult& r, const CoverageGrid& g) {
  const int w = r.camera.width(), h = r.camera.height();
  const cv::Size ps = fig::FitImage(w, h, kPlotMaxWidth, kPlotMaxHeight);
  cv::Mat canvas = fig::WhiteCanvas(kLeft + ps.width + 260, kTop + ps.height + kBottom);
  const fig::Plot p =
      fig::ImagePlot({kLeft, kTop, ps.width, ps.height}, w, h, 0.02 * std::max(w, h));
  const cv::Scalar empty_colour(205, 205, 250);
  for (int row = 0; row < g.rows; ++row) {
    for (int col = 0; col < g.cols; ++col) {
      const double x0 = col * g.cell_width_px - 0.5, y0 = row * g.cell_height_px - 0.5;
      const cv::Point a = p.Fixed(x0, y0), b = p.Fixed(x0 + g.cell_width_px, y0 + g.cell_height_px);
      if (g.count(col, row) == 0) {
        cv::rectangle(canvas, a, b, empty_colour, cv::FILLED, cv::LINE_8, fig::kShift);
      }
      cv::rectangle(canvas, a, b, fig::kLightGray, 1, cv::LINE_8, fig::kShift);
    }
  }
  int circles = 0, views = 0, index = 0;
  for (const auto& v : r.views) {
    const cv::Scalar colour = fig::CategoricalColour(index++);
    if (!v.used) continue;
    ++views;
    for (const auto& c : v.circles) {
      cv::circle(canvas, p.Fixed(c.observed_px.x(), c.observed_px.y()), 3 << fig::kShift, colour,
                 cv::FILLED, cv::LINE_AA, fig::kShift);
      ++circles;
    }
  }
  DrawImageBorder(canvas, p, w, h);
  fig::DrawAxes(canvas, p, "x (px)", "y (px)", false);
  fig::Title(canvas, "Coverage: " + std::to_string(circles) + " observed circle centres of " +
                         std::to_string(views) + " views");
  char sub[160];
  std::snprintf(sub, sizeof sub, "%d of %d grid cells (%.0f %%) hold no observation (shaded)",
                g.empty_cells(), g.cols * g.rows, 100.0 * g.empty_cells() / (g.cols * g.rows));
  Subtitle(canvas, sub);
  std::vector<fig::LegendEntry> legend = {
      {empty_colour, "cell without observation", fig::LegendEntry::Mark::kBox},
      {fig::kBlack, "image border", fig::LegendEntry::Mark::kLine}};
  for (const auto& e : ViewLegend(r)) legend.push_back(e);
  fig::DrawLegend(canvas, {p.area.x + p.area.width + 15, p.area.y}, legend,
                  std::max(3, (ps.height - 10) / 19));
  return canvas;
}

struct ResidualScale {
  double magnification = 1.0;
  double bar_px = 0.0;  // the residual the scale bar stands for
};

ResidualScale ChooseResidualScale(const CalibrationResult& r, double given) {
  std::vector<double> lengths;
  for (const auto& v : r.views) {
    if (!v.used) continue;
    for (const auto& c : v.circles) lengths.push_back(c.residual_px.norm());
  }
  const double p95 = std::max(Quantile(lengths, 0.95), 1e-12);
  const double diagonal = std::hypot(r.camera.width(), r.camera.height());
  ResidualScale s;
  s.magnification = given > 0 ? given : fig::NiceFloor(0.04 * diagonal / p95);
  s.bar_px = fig::NiceStep(p95);  // as long as the longer arrows
  return s;
}

cv::Mat ResidualFigure(const CalibrationResult& r, const ResidualScale& scale) {
  const int w = r.camera.width(), h = r.camera.height();
  const cv::Size ps = fig::FitImage(w, h, kPlotMaxWidth, kPlotMaxHeight);
  cv::Mat canvas = fig::WhiteCanvas(kLeft + ps.width + 260, kTop + ps.height + kBottom);
  const fig::Plot p =
      fig::ImagePlot({kLeft, kTop, ps.width, ps.height}, w, h, 0.02 * std::max(w, h));
  DrawImageBorder(canvas, p, w, h);
  cv::Mat plot = canvas(p.area);
  int index = 0, views = 0;
  for (const auto& v : r.views) {
    const cv::Scalar colour = fig::CategoricalColour(index++);
    if (!v.used) continue;
    ++views;
    for (const auto& c : v.circles) {
      const Eigen::Vector2d a = c.observed_px, b = a + scale.magnification * c.residual_px;
      // Drawn into the plot area alone, so that an outlier's long arrows end at its frame.
      const cv::Point origin = p.area.tl() * (1 << fig::kShift);
      cv::circle(plot, p.Fixed(a.x(), a.y()) - origin, 2 << fig::kShift, colour, cv::FILLED,
                 cv::LINE_AA, fig::kShift);
      // Heads of at most 6 px, so that long arrows do not grow large heads.
      const double length = (b - a).norm() / p.DataPerPixelX();
      cv::arrowedLine(plot, p.Fixed(a.x(), a.y()) - origin, p.Fixed(b.x(), b.y()) - origin, colour,
                      1, cv::LINE_AA, fig::kShift, std::min(0.3, 6.0 / std::max(length, 1e-9)));
    }
  }
  fig::DrawAxes(canvas, p, "x (px)", "y (px)", false);
  fig::Title(canvas, "Residuals (observed - predicted) of all " + std::to_string(views) +
                         " views, magnified " + fig::TickLabel(scale.magnification, 1) + "x");
  Subtitle(canvas, "one scale for every view; the arrow starts at the observed centre");
  // The scale bar leads the legend column, so it never hides data.
  const int x0 = p.area.x + p.area.width + 15, y0 = p.area.y;
  const double bar_canvas = scale.bar_px * scale.magnification / p.DataPerPixelX();
  const int box_w = std::max(230, static_cast<int>(bar_canvas) + 30);
  cv::rectangle(canvas, cv::Rect(x0, y0, box_w, 58), fig::kGray, 1);
  fig::Text(canvas, "scale: " + fig::TickLabel(scale.bar_px, scale.bar_px) + " px residual",
            {x0 + 8, y0 + 20}, fig::kTickFont, fig::Align::kLeft);
  cv::arrowedLine(canvas, cv::Point2d(x0 + 10, y0 + 40) * (1 << fig::kShift),
                  cv::Point2d(x0 + 10 + bar_canvas, y0 + 40) * (1 << fig::kShift), fig::kBlack, 2,
                  cv::LINE_AA, fig::kShift, std::min(0.3, 8.0 / std::max(bar_canvas, 1.0)));
  fig::DrawLegend(canvas, {x0, y0 + 70}, ViewLegend(r), std::max(3, (ps.height - 80) / 19));
  return canvas;
}

cv::Mat ResidualHistogram(const CalibrationResult& r) {
  fig::HistogramSpec spec;
  for (const auto& v : r.views) {
    if (!v.used) continue;
    for (const auto& c : v.circles) {
      spec.values.push_back(c.residual_px.x());
      spec.values.push_back(c.residual_px.y());
    }
  }
  std::vector<double> magnitudes;
  for (double x : spec.values) magnitudes.push_back(std::abs(x));
  const double sigma = r.uncertainty.ok() && r.uncertainty.sigma_px > 0 ? r.uncertainty.sigma_px
                                                                        : r.rms_px / std::sqrt(2.0);
  // Every value when the largest is within 8 σ; else a few far outliers would squeeze the rest
  // into a handful of bins (the figure counts what it leaves out).
  const double largest = *std::max_element(magnitudes.begin(), magnitudes.end());
  const double range = std::max(
      {4 * sigma, std::min(1.05 * largest, std::max(8 * sigma, 1.1 * Quantile(magnitudes, 0.995))),
       1e-9});
  spec.lo = -range;
  spec.hi = range;
  spec.bins = std::clamp(static_cast<int>(std::sqrt(spec.values.size())), 10, 60);
  spec.gaussian_sigma = sigma;
  spec.title = "Residual coordinates (x and y) of all views";
  spec.x_label = "residual (px)";
  spec.bar_label = std::to_string(spec.values.size()) + " coordinates";
  spec.gaussian_label = "normal, sigma = " + fig::TickLabel(sigma, sigma / 100) + " px";
  return fig::HistogramFigure(spec);
}

cv::Mat ViewRmsChart(const CalibrationResult& r, double limit) {
  fig::BarChartSpec spec;
  std::vector<double> rms;
  for (const auto& v : r.views) {
    if (!v.used) continue;
    rms.push_back(v.rms_px);
    spec.bars.push_back({Ascii(ShortName(v.source)), v.rms_px, v.rms_px > limit});
  }
  std::stable_sort(spec.bars.begin(), spec.bars.end(),
                   [](const fig::Bar& a, const fig::Bar& b) { return a.value > b.value; });
  const double median = Median(rms);
  spec.lines.push_back(
      {median, "median " + fig::TickLabel(median, median / 100) + " px", fig::kGray});
  if (std::isfinite(limit)) {
    spec.lines.push_back(
        {limit, "outlier limit " + fig::TickLabel(limit, limit / 100) + " px", fig::kRed});
  }
  spec.title = "Per-view rms, worst first";
  spec.x_label = "rms (px)";
  spec.bar_label = "view";
  spec.highlight_label = "outlier";
  return fig::RankedBarChart(spec);
}

cv::Mat UncertaintyFigure(const CalibrationResult& r, const ProjectionUncertaintyMap& map) {
  const int w = r.camera.width(), h = r.camera.height();
  const cv::Size ps = fig::FitImage(w, h, kPlotMaxWidth, kPlotMaxHeight);
  cv::Mat canvas = fig::WhiteCanvas(kLeft + ps.width + 170, kTop + ps.height + kBottom);
  const fig::Plot p = fig::ImagePlot({kLeft, kTop, ps.width, ps.height}, w, h, 0.0);

  cv::Mat grid(map.rows, map.cols, CV_64F);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  int lo_at = 0, hi_at = 0;
  auto valid = [&](int k) {
    return map.values[k].ok() && std::isfinite(map.values[k].worst_direction_stddev_px);
  };
  for (int k = 0; k < map.rows * map.cols; ++k) {
    if (!valid(k)) continue;
    const double s = map.values[k].worst_direction_stddev_px;
    if (s < lo) lo = s, lo_at = k;
    if (s > hi) hi = s, hi_at = k;
  }
  if (!std::isfinite(lo)) lo = hi = 0;  // no pixel has a ray: the crosses say so
  // A pixel without a ray is drawn at the maximum and crossed out.
  bool any_missing = false;
  for (int k = 0; k < map.rows * map.cols; ++k) {
    any_missing |= !valid(k);
    grid.at<double>(k / map.cols, k % map.cols) =
        valid(k) ? map.values[k].worst_direction_stddev_px : hi;
  }
  if (!(hi > lo)) hi = lo + std::max(1e-12, 1e-6 * std::abs(lo));
  // Each canvas pixel's image position in grid units (the grid's nodes are the first and last
  // pixel centres), interpolated bicubically; the half pixel beyond the outer centres repeats them.
  cv::Mat map_x(ps, CV_32F), map_y(ps, CV_32F);
  for (int y = 0; y < ps.height; ++y) {
    for (int x = 0; x < ps.width; ++x) {
      const double u = -0.5 + (x + 0.5) * w / ps.width, v = -0.5 + (y + 0.5) * h / ps.height;
      map_x.at<float>(y, x) = static_cast<float>(u * (map.cols - 1) / std::max(1, w - 1));
      map_y.at<float>(y, x) = static_cast<float>(v * (map.rows - 1) / std::max(1, h - 1));
    }
  }
  cv::Mat grid32, fine32, fine;
  grid.convertTo(grid32, CV_32F);
  cv::remap(grid32, fine32, map_x, map_y, cv::INTER_CUBIC, cv::BORDER_REPLICATE);
  fine32.convertTo(fine, CV_64F);
  // A log scale once the field spans more than 3× its minimum: the image centre would otherwise
  // be one colour next to bright corners.
  fig::ColourScale scale;
  scale.lo = lo;
  scale.hi = hi;
  scale.log = lo > 0 && hi > 3 * lo;
  fig::DrawHeatMap(canvas, p.area, fine, scale, cv::COLORMAP_VIRIDIS);
  const std::vector<double> levels = fig::ContourLevels(scale);
  fig::DrawContours(canvas, p.area, fine, levels, cv::Scalar(255, 255, 255));
  if (any_missing) {
    for (int k = 0; k < map.rows * map.cols; ++k) {
      if (valid(k)) continue;
      const Eigen::Vector2d q = map.values[k].pixel;
      cv::drawMarker(canvas, p.ToCanvas(q.x(), q.y()), fig::kRed, cv::MARKER_TILTED_CROSS, 10, 2);
    }
  }
  fig::DrawAxes(canvas, p, "x (px)", "y (px)", false);
  // A log bar is labelled at the contour levels, and at its ends where they leave room.
  std::vector<double> ticks = scale.log ? levels : fig::NiceTicks(lo, hi, 6);
  if (scale.log) {
    for (double end : {lo, hi}) {
      bool room = true;
      for (double l : levels) room &= std::abs(scale.Fraction(l) - scale.Fraction(end)) > 0.06;
      if (room) ticks.push_back(end);
    }
  }
  fig::DrawColourBar(canvas, {p.area.x + p.area.width + 40, p.area.y + 20, 24, p.area.height - 20},
                     scale, cv::COLORMAP_VIRIDIS, "sigma (px)", ticks, levels);
  fig::Title(canvas, "Projection uncertainty at z = " + Fmt("%.0f", map.depth_mm) +
                         " mm (1 sigma, worst direction)");
  const Eigen::Vector2d qlo = map.values[lo_at].pixel, qhi = map.values[hi_at].pixel;
  char sub[200];
  std::snprintf(sub, sizeof sub,
                "min %.3g px at (%.0f, %.0f), max %.3g px at (%.0f, %.0f); %d x %d "
                "grid%s",
                lo, qlo.x(), qlo.y(), hi, qhi.x(), qhi.y(), map.cols, map.rows,
                any_missing ? "; x: no ray" : "");
  Subtitle(canvas, sub);
  return canvas;
}

// ---------------------------------------------------------------------------------------------
// Tables and text.

// "min–max" of the intrinsics-only rule over the map.
std::string IntrinsicsOnlyRange(const ProjectionUncertaintyMap& map) {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const auto& c : map.values) {
    if (!c.ok()) continue;
    lo = std::min(lo, c.intrinsics_only_worst_direction_stddev_px);
    hi = std::max(hi, c.intrinsics_only_worst_direction_stddev_px);
  }
  if (!(hi >= lo)) return "nothing";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g–%.3g", lo, hi);
  return buf;
}

std::string ParamCell(double v, bool core) { return Fmt(core ? "%.4f" : "%.8f", v); }

std::string ComparisonTable(const std::vector<CalibrationResult>& results,
                            const CalibrationWarningOptions& rules) {
  const CalibrationResult& ours = results[0];
  const auto names = ParamNames(ours.camera.model());
  std::vector<std::vector<std::string>> undetermined(results.size());
  for (size_t i = 0; i < results.size(); ++i) {
    for (const auto& w : CalibrationWarnings(results[i], rules)) {
      if (w.kind == CalibrationWarningKind::kParameterUndetermined) {
        undetermined[i].push_back(w.subject);
      }
    }
  }
  auto has = [](const CalibrationResult& r) { return r.status != CalibrationStatus::kFailed; };
  std::ostringstream t;
  t << "<table id=\"comparison\" class=\"numbers\">\n<tr><th>param</th>";
  for (size_t i = 0; i < results.size(); ++i) {
    const std::string m = Escape(ToString(results[i].method));
    t << "<th>" << m << (i == 0 ? " (ours)" : "") << "</th><th>σ</th>";
    if (i > 0) t << "<th>" << m << " − " << Escape(ToString(ours.method)) << "</th>";
  }
  t << "</tr>\n";
  for (size_t k = 0; k < names.size(); ++k) {
    const bool core = k < 4;
    t << "<tr><th>" << Escape(names[k]) << "</th>";
    for (size_t i = 0; i < results.size(); ++i) {
      const CalibrationResult& r = results[i];
      const bool have = has(r) && r.camera.params().size() > k;
      const bool flag = std::find(undetermined[i].begin(), undetermined[i].end(), names[k]) !=
                        undetermined[i].end();
      const std::string cls = flag ? " class=\"undetermined\" title=\"not determined\"" : "";
      t << "<td" << cls << ">" << (have ? ParamCell(r.camera.params()[k], core) : "n/a") << "</td>";
      const bool sd = r.uncertainty.ok() && k < r.uncertainty.intrinsics_stddev.size();
      t << "<td" << cls << ">" << (sd ? Fmt("%.2e", r.uncertainty.intrinsics_stddev[k]) : "–")
        << "</td>";
      if (i > 0) {
        t << "<td>"
          << (have && has(ours)
                  ? Fmt(core ? "%+.4f" : "%+.2e", r.camera.params()[k] - ours.camera.params()[k])
                  : "n/a")
          << "</td>";
      }
    }
    t << "</tr>\n";
  }
  t << "<tr><th>rms_px</th>";
  for (size_t i = 0; i < results.size(); ++i) {
    const CalibrationResult& r = results[i];
    t << "<td>" << (has(r) ? Fmt("%.5f", r.rms_px) : "n/a") << "</td><td></td>";
    if (i > 0) {
      t << "<td>" << (has(r) && has(ours) ? Fmt("%+.5f", r.rms_px - ours.rms_px) : "n/a")
        << "</td>";
    }
  }
  t << "</tr>\n";
  // Projection σ at the centre and the worst corner, as the text table's last lines give them.
  for (const char* which : {"center", "worst corner"}) {
    t << "<tr><th>proj. σ " << which << " (px)</th>";
    for (size_t i = 0; i < results.size(); ++i) {
      double v = -1;
      for (const auto& pu : results[i].uncertainty.projection) {
        const bool centre = pu.where == "center";
        if (std::string(which) == "center" ? centre : !centre) {
          v = std::max(v, pu.worst_direction_stddev_px);
        }
      }
      t << "<td>" << (results[i].uncertainty.ok() && v >= 0 ? Fmt("%.4f", v) : "–")
        << "</td><td></td>";
      if (i > 0) t << "<td></td>";
    }
    t << "</tr>\n";
  }
  t << "<tr><th>views used</th>";
  for (size_t i = 0; i < results.size(); ++i) {
    t << "<td>" << results[i].views_used() << "</td><td></td>" << (i > 0 ? "<td></td>" : "");
  }
  t << "</tr>\n<tr><th>status</th>";
  for (size_t i = 0; i < results.size(); ++i) {
    const CalibrationResult& r = results[i];
    t << "<td class=\"status\" colspan=\"" << (i > 0 ? 3 : 2) << "\">" << Escape(ToString(r.status))
      << (r.message.empty() ? "" : ": " + Escape(r.message)) << "</td>";
  }
  t << "</tr>\n</table>\n";
  return t.str();
}

std::string ViewTable(const CalibrationResult& r, const std::vector<ViewDetectionRecord>& detection,
                      double outlier_limit, double min_tilt_deg) {
  std::ostringstream t;
  t << "<table id=\"views\" class=\"numbers\">\n<tr><th>#</th><th>image</th><th>circles</th>"
       "<th>used</th><th>rms (px)</th><th>tilt (°)</th><th>distance z "
       "(mm)</th><th>note</th></tr>\n";
  for (size_t v = 0; v < r.views.size(); ++v) {
    const ViewResult& view = r.views[v];
    const ViewDetectionRecord* d = v < detection.size() ? &detection[v] : nullptr;
    std::string note;
    if (!view.used) {
      note = view.rejection_reason;
    } else if (view.rms_px > outlier_limit) {
      note = "outlier view";
    }
    const bool outlier = view.used && view.rms_px > outlier_limit;
    t << "<tr" << (outlier ? " class=\"outlier\"" : (!view.used ? " class=\"rejected\"" : ""))
      << "><td>" << v << "</td><td class=\"name\">" << Escape(ShortName(view.source)) << "</td><td>"
      << (d ? std::to_string(d->circles) : std::to_string(view.circles.size())) << "</td><td>"
      << (view.used ? "yes" : "no") << "</td>";
    if (view.used) {
      const double tilt = BoardTiltDeg(view.rvec);
      t << "<td>" << Fmt("%.4f", view.rms_px) << "</td><td"
        << (tilt < min_tilt_deg ? " class=\"flat\"" : "") << ">" << Fmt("%.1f", tilt) << "</td><td>"
        << Fmt("%.0f", view.tvec.z()) << "</td>";
    } else {
      t << "<td></td><td></td><td></td>";
    }
    t << "<td class=\"note\">" << Escape(note) << "</td></tr>\n";
  }
  t << "</table>\n";
  return t.str();
}

std::string WarningsSection(const std::vector<CalibrationWarning>& warnings) {
  std::ostringstream s;
  s << "<section id=\"warnings-section\">\n<h2>Warnings</h2>\n";
  if (warnings.empty()) {
    s << "<p id=\"no-warnings\" class=\"ok\">No rule fired (parameters determined, image corners "
         "covered, enough tilted views, no outlier view). That is not a proof: read the figures."
         "</p>\n";
  } else {
    s << "<ul id=\"warnings\">\n";
    for (const auto& w : warnings) {
      s << "<li class=\"warning\" data-kind=\"" << ToString(w.kind) << "\" data-subject=\""
        << Escape(w.subject) << "\"><b>" << Escape(w.subject) << "</b> — " << Escape(w.reason)
        << ".<br><span class=\"advice\">What to do: " << Escape(w.advice) << ".</span></li>\n";
    }
    s << "</ul>\n";
  }
  s << "</section>\n";
  return s.str();
}

std::string Figure(const std::string& id, const cv::Mat& image, const std::string& alt) {
  return "<img id=\"" + id + "\" class=\"figure\" width=\"" + std::to_string(image.cols) +
         "\" height=\"" + std::to_string(image.rows) + "\" alt=\"" + Escape(alt) + "\" src=\"" +
         fig::PngDataUri(image) + "\">\n";
}

const char* kStyle = R"(
body { font-family: "DejaVu Sans", Arial, sans-serif; margin: 16px 24px; color: #111;
       max-width: 1360px; }
h1 { font-size: 22px; margin: 0 0 4px 0; }
h2 { font-size: 18px; margin: 22px 0 6px 0; border-bottom: 1px solid #bbb; }
p, li { font-size: 14px; line-height: 1.4; max-width: 1200px; }
code { font-size: 13px; }
.command { color: #444; font-family: monospace; font-size: 12px; word-break: break-all; }
.figure { max-width: 100%; height: auto; display: block; }
.row { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start; }
table.numbers { border-collapse: collapse; font-size: 13px; }
table.numbers td, table.numbers th { border: 1px solid #ccc; padding: 2px 8px; }
table.numbers td { text-align: right; font-family: monospace; }
table.numbers td.name, table.numbers td.note, table.numbers td.status {
  text-align: left; font-family: inherit; }
td.undetermined { background: #fdd; }
td.flat { color: #888; }
tr.outlier td { background: #fdd; }
tr.rejected td { color: #888; }
li.warning { margin-bottom: 6px; }
.advice { color: #333; font-style: italic; }
.ok { color: #060; }
.missing { color: #a00; }
)";

}  // namespace

ProjectionUncertaintyMap ProjectionUncertaintyOnGrid(const CalibrationResult& result,
                                                     double depth_mm, int cols, int rows) {
  if (cols < 2 || rows < 2 || cols > 1000 || rows > 1000) {
    throw InputError("projection uncertainty map: a grid of " + std::to_string(cols) + " x " +
                     std::to_string(rows) + " pixels is outside 2..1000 on a side");
  }
  const Camera& camera = result.camera;
  std::vector<Eigen::Vector2d> pixels;
  pixels.reserve(static_cast<size_t>(cols) * rows);
  for (int j = 0; j < rows; ++j) {
    for (int i = 0; i < cols; ++i) {
      pixels.emplace_back(i * (camera.width() - 1.0) / (cols - 1),
                          j * (camera.height() - 1.0) / (rows - 1));
    }
  }
  ProjectionUncertaintyMap map;
  map.cols = cols;
  map.rows = rows;
  map.depth_mm = depth_mm;
  map.values = ProjectionUncertaintyAtPixels(result, pixels, depth_mm);
  return map;
}

std::string CalibrationReportHtml(const std::vector<CalibrationResult>& results,
                                  const std::vector<ViewDetectionRecord>& detection,
                                  const HtmlReportOptions& options) {
  options.Validate();
  if (results.empty()) throw InputError("calibration report: no calibration result");
  const CalibrationResult& r = results[0];
  if (r.status == CalibrationStatus::kFailed) {
    throw InputError("calibration report: the " + ToString(r.method) +
                     " calibration failed, nothing to report (" + r.message + ")");
  }
  if (r.views_used() == 0) {
    throw InputError("calibration report: the " + ToString(r.method) +
                     " calibration used no view, nothing to report");
  }
  const std::vector<CalibrationWarning> warnings = CalibrationWarnings(r, options.warnings);
  const CoverageGrid grid = ObservationCoverage(r, options.warnings.coverage_cols);
  std::vector<double> rms;
  int circles = 0;
  for (const auto& v : r.views) {
    if (!v.used) continue;
    rms.push_back(v.rms_px);
    circles += static_cast<int>(v.circles.size());
  }
  const double outlier_limit = OutlierViewRmsLimit(rms, options.warnings);
  const ResidualScale scale = ChooseResidualScale(r, options.residual_scale);

  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>"
    << Escape(options.title) << "</title>\n<style>" << kStyle << "</style>\n</head>\n<body>\n";
  h << "<h1>" << Escape(options.title) << "</h1>\n";
  if (!options.command_line.empty()) {
    h << "<p class=\"command\">" << Escape(options.command_line) << "</p>\n";
  }
  char summary[512];
  std::snprintf(summary, sizeof summary,
                "Method <b>%s</b>, lens model %s, image %d × %d px; %d of %zu views used, %d "
                "circles; rms %.5f px, residual σ %s px per coordinate; mean board distance %.0f "
                "mm; status %s.",
                ToString(r.method).c_str(), r.camera.info().name, r.camera.width(),
                r.camera.height(), r.views_used(), r.views.size(), circles, r.rms_px,
                r.uncertainty.ok() ? Fmt("%.5f", r.uncertainty.sigma_px).c_str() : "–",
                r.mean_board_distance_mm(), ToString(r.status).c_str());
  h << "<p id=\"summary\">" << summary << "</p>\n";  // method and model names, numbers
  h << WarningsSection(warnings);

  h << "<section id=\"coverage-section\">\n<h2>1. Coverage of the image</h2>\n"
    << Figure("fig-coverage", CoverageFigure(r, grid), "observed circle centres over the image")
    << "<p>Every circle centre the calibration used, coloured by view, on the image plane. "
       "Distortion is only measured where there are observations: shaded cells of the "
    << grid.cols << " × " << grid.rows
    << " grid hold none, and the model is extrapolated there. "
       "Empty corner cells are warned about.</p>\n</section>\n";

  h << "<section id=\"residuals-section\">\n<h2>2. Residual vectors</h2>\n"
    << Figure("fig-residuals", ResidualFigure(r, scale), "residual vectors of all views")
    << "<p>Observed − predicted centre of every circle, magnified "
    << fig::TickLabel(scale.magnification, 1) << "× for all views alike (the scale bar is "
    << fig::TickLabel(scale.bar_px, scale.bar_px)
    << " px). Noise gives short arrows in random directions; arrows that line up — radially, "
       "along an edge, or all in one view — mean the model does not fit (a lens model too "
       "simple, a board that is not flat, a misdetection).</p>\n</section>\n";

  h << "<section id=\"histogram-section\">\n<h2>3. Residual distribution and per-view rms</h2>\n"
    << "<div class=\"row\">\n"
    << Figure("fig-histogram", ResidualHistogram(r), "histogram of the residual coordinates")
    << Figure("fig-view-rms", ViewRmsChart(r, outlier_limit), "per-view rms, worst first")
    << "</div>\n<p>Left: the residual coordinates against the normal density of the estimated "
       "σ; heavy tails or a skew mean outliers or a misfit. Right: every used view's rms, worst "
       "first; red views exceed the outlier limit (median + "
    << Fmt("%g", options.warnings.outlier_mad_factor) << "·1.4826·MAD, at least "
    << Fmt("%g", options.warnings.outlier_min_ratio) << " × the median).</p>\n</section>\n";

  h << "<section id=\"uncertainty-section\">\n<h2>4. Projection uncertainty over the image</h2>\n";
  // A result read back from a file has no pose covariance: the page says so instead of failing.
  std::string no_map = r.uncertainty.ok() ? "" : r.uncertainty.message;
  if (r.uncertainty.ok()) {
    const double depth = options.uncertainty_depth_mm > 0 ? options.uncertainty_depth_mm
                                                          : r.mean_board_distance_mm();
    try {
      const ProjectionUncertaintyMap map = ProjectionUncertaintyOnGrid(
          r, depth, options.uncertainty_grid_cols, options.uncertainty_grid_rows);
      h << Figure("fig-uncertainty", UncertaintyFigure(r, map), "projection uncertainty heat map")
        << "<p>1σ of where a point at z = " << Fmt("%.0f", depth) << " mm on each pixel's ray "
        << "projects (the largest standard deviation of its 2-D covariance), evaluated at the "
        << map.cols << " × " << map.rows << " pixels from corner to corner and interpolated; "
        << "white lines are "
        << "contours labelled in px. By mrcal's rule: the point is held fixed relative to the "
        << "calibration boards, so the uncertainty of the poses and its coupling with the "
        << "intrinsics are included (uncertainty.h). The intrinsics-only rule (the point held "
        << "fixed in the camera frame) gives " << IntrinsicsOnlyRange(map) << " px here. "
        << "It grows where there are no observations and away from the board distance.</p>\n";
    } catch (const InputError& e) {
      no_map = e.what();
    }
  }
  if (!no_map.empty() || !r.uncertainty.ok()) {
    h << "<p class=\"missing\">No uncertainty map: " << Escape(no_map) << "</p>\n";
  }
  h << "</section>\n";

  h << "<section id=\"comparison-section\">\n<h2>5. Methods compared</h2>\n"
    << ComparisonTable(results, options.warnings) << "<p>Value, σ and the difference from "
    << Escape(ToString(r.method))
    << " of every parameter. Red cells are not determined by the data (see the warnings).</p>\n";
  for (const CalibrationResult& other : results) {
    if (other.unseeded_opencv.note.empty()) continue;
    // The zhang column is OpenCV's model solved to its minimum from our start; whether a user's
    // plain cv::calibrateCamera call would have got there is a separate question.
    h << "<p id=\"unseeded-opencv\" class=\""
      << (other.unseeded_opencv.run && !other.unseeded_opencv.reached_minimum ? "missing" : "note")
      << "\">" << Escape(ToString(other.method)) << ": " << Escape(other.unseeded_opencv.note)
      << ".</p>\n";
  }
  h << "</section>\n";

  h << "<section id=\"views-section\">\n<h2>6. Views</h2>\n"
    << ViewTable(r, detection, outlier_limit, options.warnings.min_tilt_deg)
    << "<p>Tilt is the angle between the board normal and the optical axis (grey: below "
    << Fmt("%g", options.warnings.min_tilt_deg)
    << "°); distance is the board origin's z.</p>\n"
       "</section>\n";
  h << "</body>\n</html>\n";
  return h.str();
}

void HtmlReportOptions::Validate() const {
  warnings.Validate();
  const OptionChecks check("report options");
  check.NonNegative(uncertainty_depth_mm, "uncertainty_depth_mm");
  check.IntWithin(uncertainty_grid_cols, 2, 1000, "uncertainty_grid_cols");
  check.IntWithin(uncertainty_grid_rows, 2, 1000, "uncertainty_grid_rows");
  check.NonNegative(residual_scale, "residual_scale");
}

}  // namespace circlemetry
