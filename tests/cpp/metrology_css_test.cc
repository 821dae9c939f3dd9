// CSS corners, edge tracing and sub-pixel corner refinement on analytic curves and exactly
// rendered shapes (synth raster: exact area coverage, Gaussian blur, noise).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "circlemetry/metrology/css_corners.h"
#include "circlemetry/metrology/edge_contours.h"
#include "circlemetry/metrology/subpixel_corner.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/raster.h"

namespace circlemetry {
namespace {

constexpr double kPi = 3.14159265358979323846;

// 8-connected digital boundary of a polygon: the polygon edges sampled at 1 px and rounded.
std::vector<Eigen::Vector2d> DigitalPolygon(const std::vector<Eigen::Vector2d>& vertices) {
  std::vector<Eigen::Vector2d> out;
  for (size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector2d a = vertices[i], b = vertices[(i + 1) % vertices.size()];
    const int steps = static_cast<int>(std::ceil((b - a).lpNorm<Eigen::Infinity>()));
    for (int k = 0; k < steps; ++k) {
      const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(k) / steps);
      const Eigen::Vector2d q(std::round(p.x()), std::round(p.y()));
      if (out.empty() || (out.back() - q).norm() > 0.5) out.push_back(q);
    }
  }
  return out;
}

// A blurred, noisy 8-bit image of the polygon (dark on light), formed as a camera does: exact
// area coverage at 4× resolution, the optical blur there (a well-sampled Gaussian), then pixel
// integration by 4×4 box averaging (u_fine = (u + 0.5)·4 − 0.5), noise and quantisation.
cv::Mat RenderPolygon(int w, int h, const std::vector<Eigen::Vector2d>& poly, double blur,
                      double noise, uint64_t seed = 1) {
  constexpr int kS = 4;
  std::vector<Eigen::Vector2d> fine;
  for (const auto& p : poly) fine.push_back((p.array() + 0.5) * kS - 0.5);
  const cv::Mat cov = synth::RasterizeCoverage(w * kS, h * kS, {fine});
  cv::Mat ideal = 220.0 - 180.0 * cov;
  if (blur > 0)
    cv::GaussianBlur(ideal, ideal, cv::Size(), blur * kS, blur * kS, cv::BORDER_REPLICATE);
  cv::Mat small;
  cv::resize(ideal, small, cv::Size(w, h), 0, 0, cv::INTER_AREA);
  synth::NormalStream rng(seed);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) small.at<float>(y, x) += static_cast<float>(noise * rng.Next());
  cv::Mat out;
  small.convertTo(out, CV_8U);  // rounds and saturates
  return out;
}

TEST(CssCorners, CurvatureOfACircleIsOneOverRadius) {
  std::vector<Eigen::Vector2d> circle;
  const double r = 80.0;
  const int n = static_cast<int>(2 * kPi * r);  // ≈ 1 px spacing, like a chain
  for (int i = 0; i < n; ++i)
    circle.emplace_back(1000 + r * std::cos(2 * kPi * i / n), 500 + r * std::sin(2 * kPi * i / n));
  const std::vector<double> k = CurveCurvature(circle, true, 3.0);
  ASSERT_EQ(k.size(), circle.size());
  // Geometric curvature, independent of the parametrisation; Gaussian smoothing shrinks the
  // circle by exp(−σ²Δθ²/2), 0.2 % here.
  for (double v : k) EXPECT_NEAR(std::abs(v), 1.0 / r, 4e-3 / r);
}

TEST(CssCorners, FindsTheFourCornersOfADigitalRectangleAndNoneOnACircle) {
  const std::vector<Eigen::Vector2d> rect =
      DigitalPolygon({{10, 10}, {90, 10}, {90, 60}, {10, 60}});
  const std::vector<CssCorner> corners = DetectCssCorners(rect, true);
  ASSERT_EQ(corners.size(), 4u);
  for (const Eigen::Vector2d& v : {Eigen::Vector2d(10, 10), Eigen::Vector2d(90, 10),
                                   Eigen::Vector2d(90, 60), Eigen::Vector2d(10, 60)}) {
    double best = 1e9;
    for (const auto& c : corners) best = std::min(best, (c.position - v).norm());
    EXPECT_LE(best, 1.5) << "vertex " << v.transpose();
  }
  for (const auto& c : corners) EXPECT_NEAR(c.angle_deg, 90.0, 15.0);

  std::vector<Eigen::Vector2d> circle;
  for (int i = 0; i < 360; ++i) {
    const double t = 2 * kPi * i / 360;
    const Eigen::Vector2d q(std::round(200 + 60 * std::cos(t)), std::round(200 + 60 * std::sin(t)));
    if (circle.empty() || (circle.back() - q).norm() > 0.5) circle.push_back(q);
  }
  EXPECT_TRUE(DetectCssCorners(circle, true).empty());
}

TEST(CssCorners, FlatAnglesAndGapFillingJointsAreRejected) {
  // An open polyline with a sharp 90° turn and a flat 170° bend.
  const std::vector<Eigen::Vector2d> pts = DigitalPolygon({{0, 0}, {60, 0}, {60, 60}});
  std::vector<Eigen::Vector2d> open(pts.begin(), pts.end() - 59);  // drop the closing edge
  std::vector<Eigen::Vector2d> bent;
  for (int i = 0; i <= 60; ++i) bent.emplace_back(i, 0);
  for (int i = 1; i <= 60; ++i)
    bent.emplace_back(std::round(60 + i * std::cos(10 * kPi / 180)),
                      std::round(i * std::sin(10 * kPi / 180)));
  const auto sharp = DetectCssCorners(open, false);
  ASSERT_EQ(sharp.size(), 1u);
  EXPECT_LE((sharp[0].position - Eigen::Vector2d(60, 0)).norm(), 1.5);
  EXPECT_TRUE(DetectCssCorners(bent, false).empty());
  // The same corner next to a gap-filling joint is an artefact (rule t2).
  EXPECT_TRUE(DetectCssCorners(open, false, {}, {Eigen::Vector2d(61, 1)}).empty());
}

TEST(EdgeContours, TracesChainsAndBridgesSmallGaps) {
  cv::Mat edges = cv::Mat::zeros(50, 120, CV_8UC1);
  for (int x = 5; x < 50; ++x) edges.at<uchar>(20, x) = 255;
  for (int x = 51; x < 109; ++x) edges.at<uchar>(20, x) = 255;  // 1 px gap at x = 50
  for (int x = 5; x < 30; ++x) edges.at<uchar>(40, x) = 255;    // separate, far away
  const EdgeChains chains = TraceEdgeChains(edges, {}, Eigen::Vector2d(100, 200));
  ASSERT_EQ(chains.chains.size(), 2u);
  size_t longest = chains.chains[0].points.size() > chains.chains[1].points.size() ? 0 : 1;
  EXPECT_EQ(chains.chains[longest].points.size(), 45u + 58u);
  ASSERT_EQ(chains.connection_points.size(), 1u);
  EXPECT_NEAR(chains.connection_points[0].x(), 100 + 50, 1e-9);
  EXPECT_NEAR(chains.connection_points[0].y(), 200 + 20, 1e-9);
  // Consecutive samples are 8-neighbours except across the bridged gap.
  const auto& c = chains.chains[longest].points;
  int jumps = 0;
  for (size_t i = 1; i < c.size(); ++i) jumps += (c[i] - c[i - 1]).norm() > 1.5;
  EXPECT_EQ(jumps, 1);
}

TEST(EdgeContours, OtsuThresholdsSeparateNoiseFromEdges) {
  const cv::Mat img =
      RenderPolygon(200, 200, {{50, 50}, {150, 50}, {150, 150}, {50, 150}}, 0.7, 2.0);
  cv::Mat dx, dy;
  cv::Sobel(img, dx, CV_16S, 1, 0);
  cv::Sobel(img, dy, CV_16S, 0, 1);
  GradientHistogram h;
  h.Add(dx, dy, cv::Mat());
  const CannyThresholds t = h.OtsuThresholds(0.5);
  // Noise: σ = 2 DN gives |Sobel| of a few tens at most; the 180 DN edge gives several hundred.
  EXPECT_GT(t.low, 40.0);
  EXPECT_LT(t.high, 500.0);
  EXPECT_NEAR(t.low, 0.5 * t.high, 1e-9);
  cv::Mat edges;
  cv::Canny(dx, dy, edges, t.low, t.high);
  const EdgeChains chains = TraceEdgeChains(edges);
  ASSERT_EQ(chains.chains.size(), 1u);
  EXPECT_TRUE(chains.chains[0].closed);
  EXPECT_EQ(DetectCssCorners(chains.chains[0].points, true).size(), 4u);
}

TEST(EdgeContours, SobelOnSpansCountsWhatTheGradientImagesDo) {
  // Noise and a blurred edge, spans touching every border: the same bins as the two gradient
  // images (replicated border) and a mask of the spans.
  cv::Mat img = RenderPolygon(61, 37, {{10, 5}, {50, 12}, {40, 33}, {3, 30}}, 0.7, 20.0);
  std::vector<PixelSpan> spans;
  cv::Mat mask = cv::Mat::zeros(img.size(), CV_8UC1);
  for (int y = 0; y < img.rows; ++y) {
    const int spans_in_row[][2] = {{0, 1}, {0, 7}, {3 + y % 5, 20 + y}, {41, 61}, {60, 61}};
    for (int k = (y % 3 == 0 ? 0 : 1); k < 5; k += 2) {
      const int b = spans_in_row[k][0], e = std::min(spans_in_row[k][1], img.cols);
      spans.push_back({y, b, e});
      mask(cv::Rect(b, y, e - b, 1)).setTo(255);
    }
  }
  cv::Mat dx, dy;
  cv::spatialGradient(img, dx, dy, 3, cv::BORDER_REPLICATE);
  GradientHistogram from_images, from_spans;
  from_images.Add(dx, dy, mask);
  from_spans.AddSobel(img, spans);
  EXPECT_EQ(from_spans.count(), from_images.count());
  EXPECT_GT(from_spans.count(), 800);
  EXPECT_TRUE(from_spans.bins() == from_images.bins());
  // One-pixel-wide images replicate on both sides.
  const cv::Mat column = img.col(5).clone();
  cv::spatialGradient(column, dx, dy, 3, cv::BORDER_REPLICATE);
  GradientHistogram a, b;
  a.Add(dx, dy, cv::Mat());
  std::vector<PixelSpan> all;
  for (int y = 0; y < column.rows; ++y) all.push_back({y, 0, 1});
  b.AddSobel(column, all);
  EXPECT_TRUE(a.bins() == b.bins());
}

TEST(SubpixelCorner, QuadraticPeakOfAnExactQuadraticIsItsMaximum) {
  // R = −(x − 0.3)² − 2(y + 0.2)² + 0.5(x − 0.3)(y + 0.2): maximum at (0.3, −0.2).
  double r[3][3];
  for (int row = 0; row < 3; ++row)
    for (int col = 0; col < 3; ++col) {
      const double x = col - 1 - 0.3, y = row - 1 + 0.2;
      r[row][col] = 5 - x * x - 2 * y * y + 0.5 * x * y;
    }
  const QuadraticPeak p = FitQuadraticPeak3x3(r);
  ASSERT_TRUE(p.ok());
  EXPECT_NEAR(p.offset.x(), 0.3, 1e-12);
  EXPECT_NEAR(p.offset.y(), -0.2, 1e-12);
  // A minimum is no peak.
  for (auto& row : r)
    for (double& v : row) v = -v;
  EXPECT_FALSE(FitQuadraticPeak3x3(r).ok());
}

// A dark wedge with its vertex at a sub-pixel position: tip land along `a`, flank along `b`.
struct Wedge {
  Eigen::Vector2d vertex, a, b;
  cv::Mat image;
};
Wedge RenderWedge(double angle_a_deg, double angle_b_deg, double noise, uint64_t seed) {
  Wedge w;
  w.vertex = {60.37, 55.81};
  w.a = {std::cos(angle_a_deg * kPi / 180), std::sin(angle_a_deg * kPi / 180)};
  w.b = {std::cos(angle_b_deg * kPi / 180), std::sin(angle_b_deg * kPi / 180)};
  w.image = RenderPolygon(
      120, 120,
      {w.vertex, w.vertex + 200 * w.a, w.vertex + 200 * (w.a + w.b), w.vertex + 200 * w.b}, 0.7,
      noise, seed);
  return w;
}

TEST(SubpixelCorner, EdgeIntersectionRecoversTheVertexFarBetterThanTheQuadratic) {
  double worst_edge = 0, sum_quad = 0;
  int n = 0;
  for (double base : {3.0, 31.0, 77.0, 128.0, 200.0, 290.0}) {
    const Wedge w = RenderWedge(base, base + 105.0, 2.0, 10 + n);
    CornerArm a, b;
    a.direction = w.a;
    a.length_px = 25;
    b.direction = w.b;
    b.length_px = 25;
    const Eigen::Vector2d start = w.vertex + Eigen::Vector2d(0.6, -0.7);  // CSS-like pixel error
    const EdgeIntersectionResult e = RefineCornerByEdgeIntersection(w.image, start, a, b);
    ASSERT_TRUE(e.ok()) << e.message;
    worst_edge = std::max(worst_edge, (e.position - w.vertex).norm());
    const QuadraticRefineResult q = RefineCornerQuadratic(w.image, start);
    ASSERT_TRUE(q.ok());
    sum_quad += (q.position - w.vertex).norm();
    ++n;
  }
  EXPECT_LT(worst_edge, 0.05);
  EXPECT_GT(sum_quad / n, 4 * worst_edge);  // the paper's step is biased into the corner
}

TEST(SubpixelCorner, EdgeIntersectionUsesAKnownArmCurvature) {
  // A disc sector: the "tip land" is an arc of radius 300 px; with its curvature known the
  // vertex is exact even though the arc is not a line.
  const Eigen::Vector2d c(-200.0, 60.0);
  const double r = 300.0, t0 = -0.05;
  std::vector<Eigen::Vector2d> poly{c};
  for (int i = 0; i <= 400; ++i) {
    const double t = t0 + 0.2 * i / 400;
    poly.push_back(c + r * Eigen::Vector2d(std::cos(t), std::sin(t)));
  }
  const cv::Mat img = RenderPolygon(160, 160, poly, 0.7, 0.0);
  const Eigen::Vector2d vertex = c + r * Eigen::Vector2d(std::cos(t0), std::sin(t0));
  CornerArm tip, flank;
  tip.direction = Eigen::Vector2d(-std::sin(t0), std::cos(t0));
  tip.length_px = 30;
  const Eigen::Vector2d n(-tip.direction.y(), tip.direction.x());
  tip.curvature = (c - vertex).dot(n) > 0 ? 1.0 / r : -1.0 / r;
  flank.direction = (c - vertex).normalized();
  flank.length_px = 30;
  const EdgeIntersectionResult e =
      RefineCornerByEdgeIntersection(img, vertex + Eigen::Vector2d(0.5, 0.5), tip, flank);
  ASSERT_TRUE(e.ok()) << e.message;
  EXPECT_LT((e.position - vertex).norm(), 0.01);
}

// A straight-flanked tooth tip with a 50 px land under a 7 px linear smear, rendered on an 8×
// grid (the smear a segment sampled densely there) and averaged down to pixels. Across an edge
// the smear is a ramp up to 7 px wide, wider than the default ±2.5 px band: fitted inside the
// ramp, the erf model has no plateau to place it and stays near where its band was started
// (here 1 px inside the corner, the arms 1° off). With bands and starts sized from each arm's
// fitted width (blur_sigmas) the vertex comes back, for every direction of the smear.
TEST(SubpixelCorner, EdgeIntersectionSizesItsBandsFromTheBlurOfASmear) {
  const int W = 112, S = 8;
  const double L = 7.0, lean = 0.3;
  const Eigen::Vector2d cl(30.3, 40.6), cr(80.1, 41.9);
  const Eigen::Vector2d t = (cr - cl).normalized(), n(-t.y(), t.x());  // n points into the part
  const Eigen::Vector2d fl = Eigen::Rotation2Dd(lean) * n, fr = Eigen::Rotation2Dd(-lean) * n;
  cv::Mat fine(W * S, W * S, CV_32F);
  for (int y = 0; y < W * S; ++y)
    for (int x = 0; x < W * S; ++x) {
      const Eigen::Vector2d q((x + 0.5) / S - 0.5, (y + 0.5) / S - 0.5);
      const bool below = (q - cl).dot(n) > 0;
      const bool in_l = (q - cl).x() * fl.y() - (q - cl).y() * fl.x() > 0;
      const bool in_r = (q - cr).x() * fr.y() - (q - cr).y() * fr.x() < 0;
      fine.at<float>(y, x) = below && in_l && in_r ? 20.f : 220.f;
    }
  double worst_fixed = 0, worst_sized = 0;
  for (double angle_deg = 0; angle_deg < 180; angle_deg += 15) {
    const double a = angle_deg * kPi / 180;
    const int r = static_cast<int>(std::ceil(0.5 * L * S)) + 1;
    cv::Mat segment = cv::Mat::zeros(2 * r + 1, 2 * r + 1, CV_32F);
    for (int i = 0; i <= 400; ++i) {
      const double u = (i / 400.0 - 0.5) * L * S;
      segment.at<float>(static_cast<int>(std::lround(r + u * std::sin(a))),
                        static_cast<int>(std::lround(r + u * std::cos(a)))) += 1.f;
    }
    cv::Mat blurred, img;
    cv::filter2D(fine, blurred, CV_32F, segment / cv::sum(segment)[0], cv::Point(-1, -1), 0,
                 cv::BORDER_REPLICATE);
    cv::resize(blurred, img, cv::Size(W, W), 0, 0, cv::INTER_AREA);
    img.convertTo(img, CV_8U);
    for (double sigmas : {0.0, 3.0}) {
      EdgeIntersectionOptions options;
      options.blur_sigmas = sigmas;
      for (int c = 0; c < 2; ++c) {
        const Eigen::Vector2d vertex = c == 0 ? cl : cr;
        CornerArm land, flank;
        land.direction = c == 0 ? t : Eigen::Vector2d(-t);
        land.length_px = 30;
        land.curvature = 0;
        flank.direction = c == 0 ? fl : fr;
        flank.length_px = 30;
        const Eigen::Vector2d start = vertex + 0.8 * n + 0.6 * land.direction;
        land.direction = Eigen::Rotation2Dd(0.017) * land.direction;
        flank.direction = Eigen::Rotation2Dd(-0.017) * flank.direction;
        const EdgeIntersectionResult e =
            RefineCornerByEdgeIntersection(img, start, land, flank, options);
        ASSERT_TRUE(e.ok()) << e.message << " at " << angle_deg << " deg";
        double& worst = sigmas > 0 ? worst_sized : worst_fixed;
        worst = std::max(worst, (e.position - vertex).norm());
      }
    }
  }
  std::printf(
      "7 px smear, 12 directions: vertex within %.3f px (bands sized from the blur), "
      "%.3f px (the fixed ±2.5 px band)\n",
      worst_sized, worst_fixed);
  EXPECT_LT(worst_sized, 0.06);
  EXPECT_GT(worst_fixed, 0.3);
}

}  // namespace
}  // namespace circlemetry
