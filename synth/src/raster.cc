#include "circlemetry/synth/raster.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace circlemetry::synth {
namespace {

struct Edge {
  double y_lo, y_hi;  // y_lo < y_hi
  double x_at_lo;
  double dx_dy;
  int polygon;
};

struct Crossing {
  int polygon;
  double x;
  bool operator<(const Crossing& o) const {
    return polygon != o.polygon ? polygon < o.polygon : x < o.x;
  }
};

std::vector<Edge> BuildEdges(const std::vector<Polygon>& polygons) {
  std::vector<Edge> edges;
  size_t total = 0;
  for (const auto& p : polygons) total += p.size();
  edges.reserve(total);
  for (size_t k = 0; k < polygons.size(); ++k) {
    const Polygon& poly = polygons[k];
    const size_t n = poly.size();
    if (n < 3) continue;
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector2d& a = poly[i];
      const Eigen::Vector2d& b = poly[(i + 1) % n];
      if (!a.allFinite() || !b.allFinite()) {
        throw std::invalid_argument("rasterizer: polygon " + std::to_string(k) +
                                    " has a non-finite vertex");
      }
      if (a.y() == b.y()) continue;  // horizontal edges never cross a scanline
      const Eigen::Vector2d& lo = a.y() < b.y() ? a : b;
      const Eigen::Vector2d& hi = a.y() < b.y() ? b : a;
      edges.push_back(
          {lo.y(), hi.y(), lo.x(), (hi.x() - lo.x()) / (hi.y() - lo.y()), static_cast<int>(k)});
    }
  }
  std::sort(edges.begin(), edges.end(),
            [](const Edge& a, const Edge& b) { return a.y_lo < b.y_lo; });
  return edges;
}

// Adds weight · coverage of one layer to `image`.
void AccumulateLayer(const CoverageLayer& layer, int subrows, cv::Mat* image) {
  const std::vector<Edge> edges = BuildEdges(layer.polygons);
  if (edges.empty()) return;
  const int width = image->cols, height = image->rows;
  double y_min = edges.front().y_lo, y_max = y_min;
  for (const Edge& e : edges) y_max = std::max(y_max, e.y_hi);
  const int row_begin = std::max(0, static_cast<int>(std::floor(y_min + 0.5)));
  const int row_end = std::min(height - 1, static_cast<int>(std::floor(y_max + 0.5)));

  std::vector<double> partial(width + 1, 0.0);  // covered length of boundary pixels, per subrow
  std::vector<int> full_diff(width + 2, 0);     // difference array of fully covered pixels
  std::vector<const Edge*> active;
  std::vector<Crossing> crossings;
  std::vector<std::pair<double, double>> intervals;
  size_t next_edge = 0;
  const double inv_subrows = 1.0 / subrows;
  const double x_left = -0.5, x_right = width - 0.5;

  for (int row = row_begin; row <= row_end; ++row) {
    int touched_lo = width, touched_hi = -1;
    for (int s = 0; s < subrows; ++s) {
      const double y = row - 0.5 + (s + 0.5) * inv_subrows;
      // Half-open rule y_lo <= y < y_hi: every closed polygon gets an even number of crossings.
      while (next_edge < edges.size() && edges[next_edge].y_lo <= y) {
        active.push_back(&edges[next_edge++]);
      }
      crossings.clear();
      size_t kept = 0;
      for (size_t i = 0; i < active.size(); ++i) {
        const Edge* e = active[i];
        if (e->y_hi <= y) continue;
        active[kept++] = e;
        if (e->y_lo <= y) crossings.push_back({e->polygon, e->x_at_lo + (y - e->y_lo) * e->dx_dy});
      }
      active.resize(kept);
      if (crossings.empty()) continue;
      std::sort(crossings.begin(), crossings.end());
      intervals.clear();
      for (size_t i = 0; i + 1 < crossings.size(); i += 2) {
        intervals.emplace_back(crossings[i].x, crossings[i + 1].x);
      }
      std::sort(intervals.begin(), intervals.end());
      // Union of the polygons' intervals, then exact horizontal coverage of each merged run.
      size_t i = 0;
      while (i < intervals.size()) {
        double a = intervals[i].first, b = intervals[i].second;
        ++i;
        while (i < intervals.size() && intervals[i].first <= b)
          b = std::max(b, intervals[i++].second);
        a = std::max(a, x_left);
        b = std::min(b, x_right);
        if (!(b > a)) continue;
        const int ia = std::min(width - 1, static_cast<int>(std::floor(a + 0.5)));
        const int ib = std::min(width - 1, static_cast<int>(std::floor(b + 0.5)));
        touched_lo = std::min(touched_lo, ia);
        touched_hi = std::max(touched_hi, ib);
        if (ia == ib) {
          partial[ia] += b - a;
        } else {
          partial[ia] += (ia + 0.5) - a;
          partial[ib] += b - (ib - 0.5);
          full_diff[ia + 1] += 1;
          full_diff[ib] -= 1;
        }
      }
    }
    if (touched_hi < touched_lo) continue;
    float* out = image->ptr<float>(row);
    int full = 0;
    for (int x = touched_lo; x <= touched_hi; ++x) {
      full += full_diff[x];
      const double coverage = (partial[x] + full) * inv_subrows;
      out[x] = static_cast<float>(out[x] + layer.weight * coverage);
      partial[x] = 0.0;
      full_diff[x] = 0;
    }
    full_diff[touched_hi + 1] = 0;
  }
}

}  // namespace

cv::Mat RasterizeLayers(int width, int height, double base_value,
                        const std::vector<CoverageLayer>& layers, const RasterOptions& options) {
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("rasterizer: image size must be positive, got " +
                                std::to_string(width) + "x" + std::to_string(height));
  }
  options.Validate();
  cv::Mat image(height, width, CV_32F, cv::Scalar(base_value));
  for (const CoverageLayer& layer : layers) {
    AccumulateLayer(layer, options.subrows_per_pixel, &image);
  }
  return image;
}

cv::Mat RasterizeCoverage(int width, int height, const std::vector<Polygon>& polygons,
                          const RasterOptions& options) {
  return RasterizeLayers(width, height, 0.0, {CoverageLayer{polygons, 1.0}}, options);
}

void RasterOptions::Validate() const {
  if (subrows_per_pixel < 1) {
    throw std::invalid_argument("rasterizer: subrows_per_pixel must be >= 1");
  }
}

}  // namespace circlemetry::synth
