#include "report_figures.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace circlemetry::figures {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

cv::Point Shifted(cv::Point2d p) {
  return {static_cast<int>(std::lround(p.x * (1 << kShift))),
          static_cast<int>(std::lround(p.y * (1 << kShift)))};
}

}  // namespace

cv::Scalar CategoricalColour(int index) {
  // tab20 as RGB, strong colours first so that up to ten views get the clearest ones.
  static const unsigned char rgb[20][3] = {
      {31, 119, 180},  {255, 127, 14},  {44, 160, 44},   {214, 39, 40},   {148, 103, 189},
      {140, 86, 75},   {227, 119, 194}, {127, 127, 127}, {188, 189, 34},  {23, 190, 207},
      {174, 199, 232}, {255, 187, 120}, {152, 223, 138}, {255, 152, 150}, {197, 176, 213},
      {196, 156, 148}, {247, 182, 210}, {199, 199, 199}, {219, 219, 141}, {158, 218, 229}};
  const auto& c = rgb[((index % 20) + 20) % 20];
  return cv::Scalar(c[2], c[1], c[0]);
}

cv::Mat WhiteCanvas(int width, int height) {
  return cv::Mat(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
}

cv::Point2d Plot::ToCanvas(double x, double y) const {
  return {area.x + (x - x_left) / (x_right - x_left) * area.width,
          area.y + (y - y_top) / (y_bottom - y_top) * area.height};
}

cv::Point Plot::Fixed(double x, double y) const { return Shifted(ToCanvas(x, y)); }

Plot ImagePlot(cv::Rect area, int image_width, int image_height, double pad) {
  Plot p;
  p.area = area;
  p.x_left = -0.5 - pad;
  p.x_right = image_width - 0.5 + pad;
  p.y_top = -0.5 - pad;
  p.y_bottom = image_height - 0.5 + pad;
  return p;
}

cv::Size FitImage(int image_width, int image_height, int max_width, int max_height) {
  const double s = std::min(static_cast<double>(max_width) / image_width,
                            static_cast<double>(max_height) / image_height);
  return {std::max(1, static_cast<int>(std::lround(image_width * s))),
          std::max(1, static_cast<int>(std::lround(image_height * s)))};
}

double NiceStep(double rough) {
  if (!(rough > 0) || !std::isfinite(rough)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(rough)));
  const double f = rough / p;
  const double nice = f <= 1.0 + 1e-9 ? 1 : f <= 2.0 + 1e-9 ? 2 : f <= 5.0 + 1e-9 ? 5 : 10;
  return nice * p;
}

double NiceFloor(double value) {
  if (!(value > 0) || !std::isfinite(value)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(value)));
  const double f = value / p;
  return (f >= 5.0 - 1e-9 ? 5 : f >= 2.0 - 1e-9 ? 2 : 1) * p;
}

std::vector<double> NiceTicks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return ticks;
  const double step = NiceStep((hi - lo) / std::max(1, target));
  for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + 1e-9 * step; k += 1) {
    const double v = k * step;
    ticks.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  }
  return ticks;
}

std::string TickLabel(double value, double step) {
  char buf[64];
  if (step >= 1e5 || (step < 1e-4 && step > 0)) {
    std::snprintf(buf, sizeof buf, "%.3g", value);
  } else {
    const int decimals =
        step > 0 ? std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9))) : 3;
    std::snprintf(buf, sizeof buf, "%.*f", decimals, value);
  }
  return buf;
}

int TextWidth(const std::string& text, double scale, int thickness) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, thickness, &baseline).width;
}

void Text(cv::Mat& canvas, const std::string& text, cv::Point anchor, double scale, Align align,
          const cv::Scalar& colour, int thickness) {
  const int w = TextWidth(text, scale, thickness);
  const int x = align == Align::kLeft     ? anchor.x
                : align == Align::kCenter ? anchor.x - w / 2
                                          : anchor.x - w;
  cv::putText(canvas, text, {x, anchor.y}, kFont, scale, colour, thickness, cv::LINE_AA);
}

void VerticalText(cv::Mat& canvas, const std::string& text, cv::Point center, double scale) {
  int baseline = 0;
  const cv::Size s = cv::getTextSize(text, kFont, scale, 1, &baseline);
  cv::Mat strip(s.height + baseline + 4, s.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(strip, text, {2, s.height + 2}, kFont, scale, kBlack, 1, cv::LINE_AA);
  cv::Mat up;
  cv::rotate(strip, up, cv::ROTATE_90_COUNTERCLOCKWISE);
  cv::Rect dst(center.x - up.cols / 2, center.y - up.rows / 2, up.cols, up.rows);
  dst &= cv::Rect(0, 0, canvas.cols, canvas.rows);
  if (dst.empty()) return;
  cv::Mat roi = canvas(dst);
  // Dark text on a light canvas: the darker of the two keeps whatever was drawn there.
  cv::min(roi,
          up(cv::Rect(dst.x - (center.x - up.cols / 2), dst.y - (center.y - up.rows / 2), dst.width,
                      dst.height)),
          roi);
}

void BoxedText(cv::Mat& canvas, const std::string& text, cv::Point anchor, double scale,
               Align align, const cv::Scalar& text_colour, const cv::Scalar& box_colour) {
  int baseline = 0;
  const cv::Size s = cv::getTextSize(text, kFont, scale, 1, &baseline);
  const int x = align == Align::kLeft     ? anchor.x
                : align == Align::kCenter ? anchor.x - s.width / 2
                                          : anchor.x - s.width;
  cv::rectangle(canvas,
                cv::Rect(x - 3, anchor.y - s.height - 3, s.width + 6, s.height + baseline + 5),
                box_colour, cv::FILLED);
  cv::putText(canvas, text, {x, anchor.y}, kFont, scale, text_colour, 1, cv::LINE_AA);
}

void Title(cv::Mat& canvas, const std::string& title, int baseline_y) {
  Text(canvas, title, {canvas.cols / 2, baseline_y}, kTitleFont, Align::kCenter, kBlack, 1);
}

void DrawAxes(cv::Mat& canvas, const Plot& plot, const std::string& x_label,
              const std::string& y_label, bool grid, int x_ticks, int y_ticks) {
  const cv::Rect& a = plot.area;
  const double xlo = std::min(plot.x_left, plot.x_right), xhi = std::max(plot.x_left, plot.x_right);
  const double ylo = std::min(plot.y_top, plot.y_bottom), yhi = std::max(plot.y_top, plot.y_bottom);
  const auto xt = NiceTicks(xlo, xhi, x_ticks);
  const auto yt = NiceTicks(ylo, yhi, y_ticks);
  const double xstep = xt.size() > 1 ? xt[1] - xt[0] : 1.0;
  const double ystep = yt.size() > 1 ? yt[1] - yt[0] : 1.0;
  for (double x : xt) {
    const double cx = plot.ToCanvas(x, 0).x;
    if (grid) {
      cv::line(canvas, Shifted({cx, double(a.y)}), Shifted({cx, double(a.y + a.height)}),
               kLightGray, 1, cv::LINE_AA, kShift);
    }
    cv::line(canvas, Shifted({cx, double(a.y + a.height)}),
             Shifted({cx, double(a.y + a.height + 5)}), kBlack, 1, cv::LINE_AA, kShift);
    Text(canvas, TickLabel(x, xstep), {static_cast<int>(std::lround(cx)), a.y + a.height + 20},
         kTickFont, Align::kCenter);
  }
  int widest = 0;
  for (double y : yt) {
    const double cy = plot.ToCanvas(0, y).y;
    if (grid) {
      cv::line(canvas, Shifted({double(a.x), cy}), Shifted({double(a.x + a.width), cy}), kLightGray,
               1, cv::LINE_AA, kShift);
    }
    cv::line(canvas, Shifted({double(a.x - 5), cy}), Shifted({double(a.x), cy}), kBlack, 1,
             cv::LINE_AA, kShift);
    const std::string label = TickLabel(y, ystep);
    widest = std::max(widest, TextWidth(label, kTickFont));
    Text(canvas, label, {a.x - 8, static_cast<int>(std::lround(cy)) + 5}, kTickFont, Align::kRight);
  }
  cv::rectangle(canvas, a, kBlack, 1);
  if (!x_label.empty()) {
    Text(canvas, x_label, {a.x + a.width / 2, a.y + a.height + 44}, kLabelFont, Align::kCenter);
  }
  if (!y_label.empty())
    VerticalText(canvas, y_label, {a.x - widest - 24, a.y + a.height / 2}, kLabelFont);
}

void DashedLine(cv::Mat& canvas, cv::Point2d a, cv::Point2d b, const cv::Scalar& colour,
                int thickness, double dash_px) {
  const cv::Point2d d = b - a;
  const double len = std::hypot(d.x, d.y);
  if (len <= 0) return;
  for (double s = 0; s < len; s += 2 * dash_px) {
    const double e = std::min(len, s + dash_px);
    cv::line(canvas, Shifted(a + d * (s / len)), Shifted(a + d * (e / len)), colour, thickness,
             cv::LINE_AA, kShift);
  }
}

cv::Rect DrawLegend(cv::Mat& canvas, cv::Point top_left, const std::vector<LegendEntry>& entries,
                    int max_rows) {
  constexpr int kRow = 19;
  const bool cut = static_cast<int>(entries.size()) > max_rows;
  const int shown = cut ? std::max(0, max_rows - 1) : static_cast<int>(entries.size());
  std::string more;
  if (cut) more = "... and " + std::to_string(entries.size() - shown) + " more";
  int width = TextWidth(more, kTickFont);
  for (int i = 0; i < shown; ++i)
    width = std::max(width, TextWidth(entries[i].label, kTickFont) + 30);
  const int rows = shown + (cut ? 1 : 0);
  const cv::Rect box(top_left.x, top_left.y, width + 16, rows * kRow + 10);
  cv::rectangle(canvas, box, cv::Scalar(255, 255, 255), cv::FILLED);
  cv::rectangle(canvas, box, kGray, 1);
  for (int i = 0; i < shown; ++i) {
    const LegendEntry& e = entries[i];
    const int y = top_left.y + 5 + i * kRow + kRow / 2;
    const int x = top_left.x + 8;
    switch (e.mark) {
      case LegendEntry::Mark::kDot:
        cv::circle(canvas, {x + 9, y}, 4, e.colour, cv::FILLED, cv::LINE_AA);
        break;
      case LegendEntry::Mark::kLine:
        cv::line(canvas, {x, y}, {x + 20, y}, e.colour, 2, cv::LINE_AA);
        break;
      case LegendEntry::Mark::kDashedLine:
        DashedLine(canvas, {double(x), double(y)}, {x + 22.0, double(y)}, e.colour, 2, 4);
        break;
      case LegendEntry::Mark::kBox:
        cv::rectangle(canvas, cv::Rect(x + 2, y - 6, 15, 12), e.colour, cv::FILLED);
        cv::rectangle(canvas, cv::Rect(x + 2, y - 6, 15, 12), kGray, 1);
        break;
    }
    Text(canvas, e.label, {x + 30, y + 5}, kTickFont, Align::kLeft);
  }
  if (cut)
    Text(canvas, more, {top_left.x + 8, top_left.y + 5 + shown * kRow + kRow / 2 + 5}, kTickFont,
         Align::kLeft);
  return box;
}

double ColourScale::Fraction(double v) const {
  if (log) {
    return (std::log(std::max(v, 1e-300)) - std::log(lo)) / (std::log(hi) - std::log(lo));
  }
  return (v - lo) / (hi - lo);
}

std::vector<double> ContourLevels(const ColourScale& scale, int max_levels) {
  std::vector<double> levels;
  if (!(scale.hi > scale.lo)) return levels;
  if (!scale.log) {
    for (double t : NiceTicks(scale.lo, scale.hi, max_levels)) {
      if (t > scale.lo && t < scale.hi) levels.push_back(t);
    }
    return levels;
  }
  for (const std::vector<double>& mantissas :
       {std::vector<double>{1, 1.5, 2, 3, 5, 7}, std::vector<double>{1, 2, 5}}) {
    levels.clear();
    for (int k = static_cast<int>(std::floor(std::log10(scale.lo)));
         k <= static_cast<int>(std::ceil(std::log10(scale.hi))); ++k) {
      for (double m : mantissas) {
        const double v = m * std::pow(10.0, k);
        if (v > scale.lo && v < scale.hi) levels.push_back(v);
      }
    }
    if (static_cast<int>(levels.size()) <= max_levels) break;
  }
  return levels;
}

void DrawColourBar(cv::Mat& canvas, cv::Rect area, const ColourScale& scale, int colormap,
                   const std::string& label, const std::vector<double>& ticks,
                   const std::vector<double>& marks) {
  cv::Mat ramp(area.height, 1, CV_8U);
  for (int r = 0; r < area.height; ++r) {
    ramp.at<unsigned char>(r) = static_cast<unsigned char>(
        std::lround(255.0 * (area.height - 1 - r) / std::max(1, area.height - 1)));
  }
  cv::Mat colours;
  cv::applyColorMap(ramp, colours, colormap);
  cv::Mat wide;
  cv::repeat(colours, 1, area.width, wide);
  wide.copyTo(canvas(area));
  cv::rectangle(canvas, area, kBlack, 1);
  auto y_of = [&](double v) { return area.y + (1.0 - scale.Fraction(v)) * area.height; };
  for (double t : ticks) {
    const double y = y_of(t);
    if (y < area.y - 0.5 || y > area.y + area.height + 0.5) continue;
    cv::line(canvas, Shifted({double(area.x + area.width), y}),
             Shifted({area.x + area.width + 5.0, y}), kBlack, 1, cv::LINE_AA, kShift);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", t);
    Text(canvas, buf, {area.x + area.width + 8, static_cast<int>(std::lround(y)) + 5}, kTickFont,
         Align::kLeft);
  }
  for (double m : marks) {
    const double y = y_of(m);
    cv::line(canvas, Shifted({double(area.x), y}), Shifted({double(area.x + area.width), y}),
             cv::Scalar(255, 255, 255), 1, cv::LINE_AA, kShift);
  }
  Text(canvas, label, {area.x + area.width / 2, area.y - 20}, kTickFont, Align::kCenter);
  if (scale.log) {
    Text(canvas, "(log scale)", {area.x + area.width / 2, area.y + area.height + 22}, kTickFont,
         Align::kCenter);
  }
}

void DrawHeatMap(cv::Mat& canvas, cv::Rect area, const cv::Mat& field, const ColourScale& scale,
                 int colormap) {
  cv::Mat u8(field.size(), CV_8U);
  for (int y = 0; y < field.rows; ++y) {
    for (int x = 0; x < field.cols; ++x) {
      const double f = std::clamp(scale.Fraction(field.at<double>(y, x)), 0.0, 1.0);
      u8.at<unsigned char>(y, x) = static_cast<unsigned char>(std::lround(255.0 * f));
    }
  }
  cv::Mat colours;
  cv::applyColorMap(u8, colours, colormap);
  colours.copyTo(canvas(area));
}

void DrawContours(cv::Mat& canvas, cv::Rect area, const cv::Mat& field,
                  const std::vector<double>& levels, const cv::Scalar& colour) {
  const int w = field.cols, h = field.rows;
  auto on_border = [&](const cv::Point& p) {
    return p.x <= 0 || p.y <= 0 || p.x >= w - 1 || p.y >= h - 1;
  };
  struct Label {
    cv::Point at;
    std::string text;
  };
  std::vector<Label> labels;
  std::vector<cv::Rect> taken;
  // A label goes at the middle of its level's longest line, or at a quarter or three quarters
  // of it when that spot would cover another label; failing all three it is left out.
  auto place = [&](const std::vector<cv::Point>& line, const std::string& text) {
    const int tw = TextWidth(text, kTickFont) + 8, th = 20;
    for (double f : {0.5, 0.25, 0.75}) {
      const cv::Point at = line[static_cast<size_t>(f * (line.size() - 1))] + area.tl();
      const cv::Rect box(at.x - tw / 2, at.y - th / 2, tw, th);
      bool free = true;
      for (const cv::Rect& t : taken) free &= (box & t).empty();
      if (!free) continue;
      taken.push_back(box);
      labels.push_back({at, text});
      return;
    }
  };
  for (double level : levels) {
    cv::Mat mask = field >= level;
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(mask, contours, cv::RETR_LIST, cv::CHAIN_APPROX_NONE);
    // The mask's outline along the plot's border is where the plot ends, not an iso-line; what is
    // left are runs of interior points.
    std::vector<cv::Point> longest;
    for (const auto& c : contours) {
      std::vector<cv::Point> run;
      auto flush = [&] {
        if (run.size() >= 2) {
          cv::polylines(canvas(area), std::vector<std::vector<cv::Point>>{run}, false, colour, 1,
                        cv::LINE_AA);
        }
        if (run.size() > longest.size()) longest = run;
        run.clear();
      };
      for (const cv::Point& p : c) {
        if (on_border(p)) {
          flush();
        } else {
          run.push_back(p);
        }
      }
      flush();
    }
    char text[32];
    std::snprintf(text, sizeof text, "%.3g", level);
    if (longest.size() >= 20) place(longest, text);
  }
  // Labels last, so no line crosses one.
  for (const Label& l : labels) {
    BoxedText(canvas, l.text, l.at + cv::Point(0, 5), kTickFont, Align::kCenter, kBlack,
              cv::Scalar(255, 255, 255));
  }
}

cv::Mat HistogramFigure(const HistogramSpec& spec) {
  cv::Mat canvas = WhiteCanvas(spec.size.width, spec.size.height);
  const int bins = std::max(1, spec.bins);
  const double width = (spec.hi - spec.lo) / bins;
  std::vector<int> counts(bins, 0);
  int outside = 0;
  for (double v : spec.values) {
    const double k = std::floor((v - spec.lo) / width);
    if (!(k >= 0 && k < bins)) {
      ++outside;
      continue;
    }
    ++counts[static_cast<size_t>(k)];
  }
  const int most = *std::max_element(counts.begin(), counts.end());
  const double n = static_cast<double>(spec.values.size());
  double top = std::max(1, most);
  if (spec.gaussian_sigma > 0) {
    top = std::max(top, n * width / (spec.gaussian_sigma * std::sqrt(2 * M_PI)));
  }
  Plot p;
  // Title, then the legend in one row above the plot, where it hides no bar.
  p.area = cv::Rect(80, 80, spec.size.width - 80 - 20, spec.size.height - 80 - 70);
  p.x_left = spec.lo;
  p.x_right = spec.hi;
  p.y_top = 1.08 * top;
  p.y_bottom = 0;
  for (int k = 0; k < bins; ++k) {
    if (counts[k] == 0) continue;
    const cv::Point a = p.Fixed(spec.lo + k * width, counts[k]);
    const cv::Point b = p.Fixed(spec.lo + (k + 1) * width, 0);
    cv::rectangle(canvas, a, b, cv::Scalar(220, 170, 110), cv::FILLED, cv::LINE_8, kShift);
    cv::rectangle(canvas, a, b, kBlue, 1, cv::LINE_8, kShift);
  }
  if (spec.gaussian_sigma > 0) {
    std::vector<cv::Point> curve;
    for (int i = 0; i <= 400; ++i) {
      const double x = spec.lo + (spec.hi - spec.lo) * i / 400.0;
      const double z = x / spec.gaussian_sigma;
      const double y =
          n * width * std::exp(-0.5 * z * z) / (spec.gaussian_sigma * std::sqrt(2 * M_PI));
      curve.push_back(p.Fixed(x, y));
    }
    cv::polylines(canvas, std::vector<std::vector<cv::Point>>{curve}, false, kRed, 2, cv::LINE_AA,
                  kShift);
  }
  DrawAxes(canvas, p, spec.x_label, "count", false, 8, 5);
  Title(canvas, spec.title);
  if (outside > 0) {
    Text(canvas,
         std::to_string(outside) + " of " + std::to_string(spec.values.size()) +
             " values outside the axis range",
         {p.area.x + p.area.width, canvas.rows - 8}, kTickFont, Align::kRight, kRed);
  }
  std::vector<LegendEntry> legend = {
      {cv::Scalar(220, 170, 110), spec.bar_label, LegendEntry::Mark::kBox}};
  if (spec.gaussian_sigma > 0) {
    legend.push_back({kRed, spec.gaussian_label, LegendEntry::Mark::kLine});
  }
  int x = p.area.x;
  for (const LegendEntry& e : legend) x += DrawLegend(canvas, {x, 40}, {e}, 1).width + 8;
  return canvas;
}

cv::Mat RankedBarChart(const BarChartSpec& spec) {
  constexpr int kRow = 20;
  const int total = static_cast<int>(spec.bars.size());
  const int shown = std::min(total, std::max(1, spec.max_bars));
  int label_width = 40;
  for (int i = 0; i < shown; ++i) {
    label_width = std::max(label_width, TextWidth(spec.bars[i].label, kTickFont));
  }
  label_width = std::min(label_width, spec.width / 3);
  // The legend in rows above the plot, wrapped at the canvas width.
  std::vector<LegendEntry> legend = {{kBlue, spec.bar_label, LegendEntry::Mark::kBox}};
  if (!spec.highlight_label.empty()) {
    legend.push_back({kRed, spec.highlight_label, LegendEntry::Mark::kBox});
  }
  for (const ReferenceLine& l : spec.lines) {
    if (std::isfinite(l.value))
      legend.push_back({l.colour, l.label, LegendEntry::Mark::kDashedLine});
  }
  std::vector<cv::Point> legend_at;
  int lx = label_width + 20, ly = 40;
  for (const LegendEntry& e : legend) {
    const int w = TextWidth(e.label, kTickFont) + 46;
    if (lx + w > spec.width - 10 && lx > label_width + 20) {
      lx = label_width + 20;
      ly += 30;
    }
    legend_at.push_back({lx, ly});
    lx += w + 8;
  }
  const int top = ly + 30 + 12;
  const int height = top + shown * kRow + 80;
  cv::Mat canvas = WhiteCanvas(spec.width, height);
  for (size_t i = 0; i < legend.size(); ++i) DrawLegend(canvas, legend_at[i], {legend[i]}, 1);
  double most = 0;
  for (const Bar& b : spec.bars) most = std::max(most, b.value);
  for (const ReferenceLine& l : spec.lines) {
    if (std::isfinite(l.value) && l.value < 3 * std::max(most, 1e-300))
      most = std::max(most, l.value);
  }
  Plot p;
  p.area = cv::Rect(label_width + 20, top, spec.width - label_width - 20 - 30, shown * kRow);
  p.x_left = 0;
  p.x_right = most > 0 ? 1.08 * most : 1.0;
  p.y_top = 0;
  p.y_bottom = shown;
  for (int i = 0; i < shown; ++i) {
    const Bar& b = spec.bars[i];
    const cv::Point a = p.Fixed(0, i + 0.15), e = p.Fixed(b.value, i + 0.85);
    cv::rectangle(canvas, a, e, b.highlight ? kRed : kBlue, cv::FILLED, cv::LINE_8, kShift);
    std::string label = b.label;
    while (label.size() > 4 && TextWidth(label, kTickFont) > label_width) {
      label = "..." + label.substr(4);
    }
    Text(canvas, label, {p.area.x - 6, static_cast<int>(std::lround(p.ToCanvas(0, i + 0.5).y)) + 5},
         kTickFont, Align::kRight, b.highlight ? kRed : kBlack);
  }
  // Ticks along x only: the bars are named by their labels.
  const auto xt = NiceTicks(p.x_left, p.x_right, 7);
  const double step = xt.size() > 1 ? xt[1] - xt[0] : 1.0;
  for (double x : xt) {
    const double cx = p.ToCanvas(x, 0).x;
    cv::line(canvas, Shifted({cx, double(p.area.y)}),
             Shifted({cx, double(p.area.y + p.area.height)}), kLightGray, 1, cv::LINE_AA, kShift);
    cv::line(canvas, Shifted({cx, double(p.area.y + p.area.height)}),
             Shifted({cx, p.area.y + p.area.height + 5.0}), kBlack, 1, cv::LINE_AA, kShift);
    Text(canvas, TickLabel(x, step),
         {static_cast<int>(std::lround(cx)), p.area.y + p.area.height + 20}, kTickFont,
         Align::kCenter);
  }
  cv::rectangle(canvas, p.area, kBlack, 1);
  for (const ReferenceLine& l : spec.lines) {
    if (!std::isfinite(l.value) || l.value > p.x_right) continue;
    DashedLine(canvas, p.ToCanvas(l.value, 0), p.ToCanvas(l.value, shown), l.colour, 2);
  }
  Text(canvas, spec.x_label, {p.area.x + p.area.width / 2, p.area.y + p.area.height + 44},
       kLabelFont, Align::kCenter);
  if (shown < total) {
    Text(canvas, std::to_string(total - shown) + " more not shown (all smaller)",
         {p.area.x + p.area.width / 2, p.area.y + p.area.height + 66}, kTickFont, Align::kCenter);
  }
  Title(canvas, spec.title);
  return canvas;
}

std::string Base64(const std::vector<unsigned char>& bytes) {
  static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = bytes[i] << 16 | bytes[i + 1] << 8 | bytes[i + 2];
    out += table[v >> 18 & 63];
    out += table[v >> 12 & 63];
    out += table[v >> 6 & 63];
    out += table[v & 63];
  }
  if (i < bytes.size()) {
    const unsigned v = bytes[i] << 16 | (i + 1 < bytes.size() ? bytes[i + 1] << 8 : 0);
    out += table[v >> 18 & 63];
    out += table[v >> 12 & 63];
    out += i + 1 < bytes.size() ? table[v >> 6 & 63] : '=';
    out += '=';
  }
  return out;
}

std::string PngDataUri(const cv::Mat& image) {
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png))
    throw std::runtime_error("PNG encoding of a figure failed");
  return "data:image/png;base64," + Base64(png);
}

}  // namespace circlemetry::figures
