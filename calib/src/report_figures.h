// Plotting helpers for the HTML calibration report (calibration_report_html.cc): axes with tick
// labels, legends, colour bars, heat maps with labelled contours, histograms, ranked bar charts
// and PNG data URIs. Drawn with OpenCV only, so calib_circles needs nothing at run time.
//
// Canvases are 8-bit BGR, white. A Plot maps data coordinates onto a rectangle of a canvas; an
// image-plane plot shows image pixels with y down, a chart y up (y_top > y_bottom).
// Hershey fonts are ASCII only: labels say "sigma", "x", "um".
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace circlemetry::figures {

constexpr int kShift = 4;  // sub-pixel drawing: canvas coordinates × 16

const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGray(150, 150, 150);
const cv::Scalar kLightGray(225, 225, 225);
const cv::Scalar kRed(40, 40, 214);
const cv::Scalar kBlue(180, 119, 31);

// Distinct colours for up to 20 categories (matplotlib's tab20 order: ten strong, ten light);
// the index wraps around beyond that.
cv::Scalar CategoricalColour(int index);

cv::Mat WhiteCanvas(int width, int height);

struct Plot {
  cv::Rect area;                   // canvas pixels
  double x_left = 0, x_right = 1;  // data x at the left and right edge
  double y_top = 1, y_bottom = 0;  // data y at the top and bottom edge

  cv::Point2d ToCanvas(double x, double y) const;
  // ToCanvas in kShift fixed point, for cv::line / cv::circle with shift = kShift.
  cv::Point Fixed(double x, double y) const;
  // Data length of one canvas pixel along x.
  double DataPerPixelX() const { return (x_right - x_left) / area.width; }
};

// A plot of an image's pixel plane (x right, y down) inside `area`: the data range is the image,
// x ∈ [−½, W − ½], y ∈ [−½, H − ½], widened by `pad` image pixels on every side.
Plot ImagePlot(cv::Rect area, int image_width, int image_height, double pad);
// Canvas size (width, height) of an image's plane fitted into max_width × max_height, aspect kept.
cv::Size FitImage(int image_width, int image_height, int max_width, int max_height);

// The step 1, 2 or 5 × 10^k nearest above `rough`.
double NiceStep(double rough);
// The largest 1, 2 or 5 × 10^k not above `value` (> 0).
double NiceFloor(double value);
// Multiples of a nice step inside [lo, hi], about `target` of them.
std::vector<double> NiceTicks(double lo, double hi, int target);
// A tick value with as many decimals as the step needs.
std::string TickLabel(double value, double step);

enum class Align { kLeft, kCenter, kRight };
constexpr double kTickFont = 0.5;
constexpr double kLabelFont = 0.55;
constexpr double kTitleFont = 0.7;

// Text whose baseline starts, centres or ends at `anchor`.
void Text(cv::Mat& canvas, const std::string& text, cv::Point anchor, double scale, Align align,
          const cv::Scalar& colour = kBlack, int thickness = 1);
// Text read bottom to top, centred on `center` (y-axis labels).
void VerticalText(cv::Mat& canvas, const std::string& text, cv::Point center, double scale);
// Text with a filled box behind it, so it stays legible over data.
void BoxedText(cv::Mat& canvas, const std::string& text, cv::Point anchor, double scale,
               Align align, const cv::Scalar& text_colour, const cv::Scalar& box_colour);
int TextWidth(const std::string& text, double scale, int thickness = 1);
// Centred at the top of the canvas.
void Title(cv::Mat& canvas, const std::string& title, int baseline_y = 28);

// The plot's frame, ticks and tick labels on the left and bottom, light grid lines inside when
// `grid`, and the axis labels.
void DrawAxes(cv::Mat& canvas, const Plot& plot, const std::string& x_label,
              const std::string& y_label, bool grid, int x_ticks = 8, int y_ticks = 6);

void DashedLine(cv::Mat& canvas, cv::Point2d a, cv::Point2d b, const cv::Scalar& colour,
                int thickness = 1, double dash_px = 7);

struct LegendEntry {
  enum class Mark { kDot, kLine, kDashedLine, kBox };
  cv::Scalar colour;
  std::string label;
  Mark mark = Mark::kDot;
};
// Rows of mark + label in a framed box from `top_left`; beyond `max_rows` a last row says how
// many were left out. Returns the box.
cv::Rect DrawLegend(cv::Mat& canvas, cv::Point top_left, const std::vector<LegendEntry>& entries,
                    int max_rows);

// How values map onto a colour map: linearly, or by their logarithm (a field whose values span
// several times its minimum, so that the low part is not one colour).
struct ColourScale {
  double lo = 0, hi = 1;
  bool log = false;
  // 0 at lo, 1 at hi (not clamped).
  double Fraction(double v) const;
};

// Contour levels strictly inside (lo, hi): 1-2-5 steps for a linear scale; 1, 1.5, 2, 3, 5, 7
// × 10^k for a log scale (1, 2, 5 when those are more than `max_levels`).
std::vector<double> ContourLevels(const ColourScale& scale, int max_levels = 8);

// A vertical colour bar in `area`, lo at the bottom, with labelled ticks at `ticks`, a label at
// its top, and a short white mark at each of `marks` (the contour levels).
void DrawColourBar(cv::Mat& canvas, cv::Rect area, const ColourScale& scale, int colormap,
                   const std::string& label, const std::vector<double>& ticks,
                   const std::vector<double>& marks);

// `field` (CV_64F, one value per canvas pixel of `area`) drawn with `colormap` over the scale.
void DrawHeatMap(cv::Mat& canvas, cv::Rect area, const cv::Mat& field, const ColourScale& scale,
                 int colormap);
// The iso-lines field = level for every level, in `colour`, each labelled with its value (3
// significant digits) once on its longest piece (the plot's border is not part of any line).
void DrawContours(cv::Mat& canvas, cv::Rect area, const cv::Mat& field,
                  const std::vector<double>& levels, const cv::Scalar& colour);

// A histogram of `values` with `bins` bins over [lo, hi] (values outside are counted in the note
// under the title), and when gaussian_sigma > 0 the normal density N(0, σ²) scaled to the counts.
struct HistogramSpec {
  std::vector<double> values;
  int bins = 40;
  double lo = -1, hi = 1;
  double gaussian_sigma = 0.0;
  std::string title, x_label, bar_label, gaussian_label;
  cv::Size size{660, 460};
};
cv::Mat HistogramFigure(const HistogramSpec& spec);

// One horizontal bar per entry, in the given order from the top, from 0 to its value; highlighted
// bars in red. Vertical reference lines (dashed) at given values. At most `max_bars` are drawn; a
// note names how many were left out.
struct Bar {
  std::string label;
  double value = 0.0;
  bool highlight = false;
};
struct ReferenceLine {
  double value = 0.0;
  std::string label;
  cv::Scalar colour;
};
struct BarChartSpec {
  std::vector<Bar> bars;
  std::vector<ReferenceLine> lines;
  std::string title, x_label, bar_label, highlight_label;
  int width = 660;
  int max_bars = 60;
};
cv::Mat RankedBarChart(const BarChartSpec& spec);

// "data:image/png;base64,…" of the image (lossless).
std::string PngDataUri(const cv::Mat& image);
std::string Base64(const std::vector<unsigned char>& bytes);

}  // namespace circlemetry::figures
