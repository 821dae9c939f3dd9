// Acceptance tests of the synthetic image model: the rendered images carry the exact geometry.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "circlemetry/calib/circle_edge_refiner.h"
#include "circlemetry/calib/circle_image.h"
#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/imaging.h"
#include "circlemetry/synth/presets.h"
#include "circlemetry/synth/projection.h"
#include "circlemetry/synth/raster.h"

namespace circlemetry::synth {
namespace {

// Intensity-weighted centroid of (background − I), i.e. of the dark region's coverage.
Eigen::Vector2d DarkCentroid(const cv::Mat& img, double background) {
  cv::Mat f;
  img.convertTo(f, CV_64F);
  double s = 0, sx = 0, sy = 0;
  for (int y = 0; y < f.rows; ++y) {
    for (int x = 0; x < f.cols; ++x) {
      const double w = background - f.at<double>(y, x);
      s += w;
      sx += w * x;
      sy += w * y;
    }
  }
  return {sx / s, sy / s};
}

Camera SmallPinhole(int w, int h, double cx, double cy) {
  return Camera(LensModelId::kPinhole, w, h, {6972.5, 6972.5, cx, cy});
}

BoardRenderOptions ExactOptions() {
  BoardRenderOptions o;
  o.imaging.bit_depth = 16;
  o.imaging.blur_sigma_px = 0.7;
  return o;
}

// A single dark disc on a light plate covering the whole image (the plate outline is outside).
cv::Mat RenderDisc(const Camera& cam, const Circle3d& c, const BoardRenderOptions& o, bool ideal) {
  const double fs = FullScaleDn(o.imaging.bit_depth);
  CoverageLayer disc{{ProjectCircle3d(cam, c.center, c.normal, c.radius, o.sampling)},
                     (o.levels.dark - o.levels.light) * fs};
  cv::Mat img = RasterizeLayers(cam.width(), cam.height(), o.levels.light * fs, {disc}, o.raster);
  if (ideal) return img;
  return FormImage(img, o.imaging);
}

TEST(SynthRender, FrontoParallelDiscCentroidAndEllipseCentreWithin2mpx) {
  const Camera cam = SmallPinhole(200, 200, 97.37, 104.81);
  Circle3d c;
  c.center = {0.0113, -0.0071, 400.0};  // off-axis, sub-pixel offset from the pixel grid
  c.normal = {0, 0, 1};
  c.radius = 4.0;  // ≈ 70 px image radius
  const Eigen::Vector2d truth = ProjectedCircleCenter(cam, c);
  const BoardRenderOptions o = ExactOptions();
  const double fs = FullScaleDn(16);
  const cv::Mat img = RenderDisc(cam, c, o, false);
  const Eigen::Vector2d centroid = DarkCentroid(img, std::round(o.levels.light * fs));
  EXPECT_LT((centroid - truth).norm(), 0.002)
      << centroid.transpose() << " vs " << truth.transpose();
  // The fitted-ellipse centre, with the project's own sub-pixel contour estimator at the default
  // blur: the renderer must be right to the accuracy the detector can see.
  EllipseParams guess;
  guess.cx = truth.x() + 0.8;
  guess.cy = truth.y() - 0.6;
  guess.a = guess.b = 6972.5 * 4.0 / 400.0 + 0.5;
  const CircleEdgeResult edge = RefineCircleEdge(img, guess);
  ASSERT_TRUE(edge.ok()) << edge.message;
  EXPECT_LT((edge.fit.ellipse.center() - truth).norm(), 0.002)
      << edge.fit.ellipse.center().transpose() << " vs " << truth.transpose();
  // The area is right too: π r² to the rasteriser's accuracy (not just a symmetric blob).
  const double r_px = 6972.5 * 4.0 / 400.0;
  const double area = cv::sum(o.levels.light * fs -
                              [&] {
                                cv::Mat f;
                                img.convertTo(f, CV_64F);
                                return f;
                              }())[0] /
                      ((o.levels.light - o.levels.dark) * fs);
  EXPECT_NEAR(area, M_PI * r_px * r_px, 1e-4 * M_PI * r_px * r_px);
}

TEST(SynthRender, TiltedCircleEccentricityMatchesClosedForm) {
  const Camera cam = SmallPinhole(240, 240, 60.2, 180.9);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(40.0 * M_PI / 180, Eigen::Vector3d(0.6, 0.8, 0).normalized())
          .toRotationMatrix();
  const Eigen::Vector3d t(2.3, -3.1, 300.0);
  const double r = 5.0;
  Circle3d c = CircleOnPlane(R, t, Eigen::Vector3d::Zero(), r);
  // docs/algorithms.md#ellipse-centre-versus-image-of-the-centre:
  // c_e ≅ r²(h31 h1 + h32 h2) − h33 h3, c_p = h3.
  Eigen::Matrix3d H;
  H << cam.K() * R.col(0), cam.K() * R.col(1), cam.K() * t;
  const Eigen::Vector3d ce_h =
      r * r * (H(2, 0) * H.col(0) + H(2, 1) * H.col(1)) - H(2, 2) * H.col(2);
  const Eigen::Vector2d ce = ce_h.hnormalized(), cp = H.col(2).hnormalized();
  const Eigen::Vector2d ecc = ce - cp;
  ASSERT_GT(ecc.norm(), 0.3);  // a real eccentricity to measure
  const BoardRenderOptions o = ExactOptions();
  const cv::Mat img = RenderDisc(cam, c, o, false);
  const Eigen::Vector2d rendered =
      DarkCentroid(img, std::round(o.levels.light * FullScaleDn(16))) - cp;
  EXPECT_LT((rendered - ecc).norm(), 0.002)
      << "rendered " << rendered.transpose() << " closed form " << ecc.transpose();
}

TEST(SynthRender, DistortedCircleTruthAgreesWithIndependentDenseComputation) {
  const Camera cam = PresetCamera(CameraPreset::kPaperSevereQuarter);
  BoardSpec board;
  const RigidPose pose = SampleBoardPoses(cam, board, 3, 11)[2];
  const BoardViewTruth truth = ComputeBoardTruth(cam, board, pose);
  const auto centers = board.CircleCenters();
  for (int idx : {0, 11, 53, 96, 107}) {
    const Circle3d c = CircleOnPlane(pose.R, pose.t, centers[idx], board.radius_mm());
    // Independent: dense adaptive polygon (a different sampler) and OpenCV's polygon moments.
    const Polygon poly = ProjectCircle3d(cam, c.center, c.normal, c.radius);
    std::vector<cv::Point2f> contour;
    const Eigen::Vector2d ref = poly.front();
    for (const auto& p : poly) contour.emplace_back(p.x() - ref.x(), p.y() - ref.y());
    const cv::Moments m = cv::moments(contour);
    const Eigen::Vector2d centroid = ref + Eigen::Vector2d(m.m10 / m.m00, m.m01 / m.m00);
    EXPECT_LT((centroid - truth.area_centroids_px[idx]).norm(), 1e-4) << "circle " << idx;
    // The conic-fit centre: OpenCV's direct fit on the dense polygon.
    std::vector<cv::Point2f> pts;
    for (const auto& p : poly) pts.emplace_back(p.x() - ref.x(), p.y() - ref.y());
    const cv::RotatedRect e = cv::fitEllipseDirect(pts);
    const Eigen::Vector2d ecv = ref + Eigen::Vector2d(e.center.x, e.center.y);
    EXPECT_LT((ecv - truth.ellipse_centers_px[idx]).norm(), 1e-3) << "circle " << idx;
    // The quasi-eccentricity is real at this distortion, and the truth keeps it.
    EXPECT_EQ(truth.centers_px[idx], ProjectedCircleCenter(cam, c));
  }
  // End to end: the rendered distorted circle's centroid is the truth's area centroid.
  BoardRenderOptions o = ExactOptions();
  const Circle3d c = CircleOnPlane(pose.R, pose.t, centers[0], board.radius_mm());
  const Eigen::Vector2d ac = truth.area_centroids_px[0];
  // A crop camera around circle 0: same intrinsics, principal point shifted.
  const int x0 = static_cast<int>(ac.x()) - 40, y0 = static_cast<int>(ac.y()) - 40;
  std::vector<double> p = cam.params();
  p[2] -= x0;
  p[3] -= y0;
  const Camera crop(cam.model(), 80, 80, p);
  const cv::Mat img = RenderDisc(crop, c, o, false);
  const Eigen::Vector2d rendered =
      DarkCentroid(img, std::round(o.levels.light * FullScaleDn(16))) + Eigen::Vector2d(x0, y0);
  EXPECT_LT((rendered - ac).norm(), 0.002) << rendered.transpose() << " vs " << ac.transpose();
  EXPECT_GT((ac - truth.centers_px[0]).norm(), 0.01);
}

TEST(SynthRender, AdaptiveSamplingBoundsPolygonErrorBelow1e4px) {
  const Camera cam = PresetCamera(CameraPreset::kPaperSevere);
  const Eigen::Vector3d center(90, -60, 500), normal = Eigen::Vector3d(0.3, 0.5, -1).normalized();
  const Eigen::Vector3d e1 = normal.unitOrthogonal(), e2 = normal.cross(e1);
  const double r = 30.0;
  const ImageCurve curve = [&](double s) {
    const double a = 2 * M_PI * s;
    return *cam.Project(center + r * (std::cos(a) * e1 + std::sin(a) * e2));
  };
  CurveSamplingOptions o;
  o.min_segments = 64;
  const std::vector<double> s = AdaptiveParameters({curve}, o);
  double worst = 0.0;
  for (size_t i = 0; i + 1 < s.size(); ++i) {
    const Eigen::Vector2d a = curve(s[i]), b = curve(s[i + 1]);
    const Eigen::Vector2d d = (b - a).normalized();
    for (int k = 1; k < 16; ++k) {
      const Eigen::Vector2d q = curve(s[i] + (s[i + 1] - s[i]) * k / 16.0) - a;
      worst = std::max(worst, std::abs(q.x() * d.y() - q.y() * d.x()));
    }
  }
  EXPECT_LT(worst, 1e-4);
  EXPECT_GT(s.size(), 1000u);  // a ~1700 px radius ellipse needs thousands of chords
}

TEST(SynthRender, RasterizerCoverageIsExactForAnAxisAlignedSquare) {
  // x is exact and a square's y-edges at sub-row boundaries are exact too: coverage sums to area.
  const Polygon square = {{2.3, 3.125}, {7.9, 3.125}, {7.9, 6.875}, {2.3, 6.875}};
  const cv::Mat cov = RasterizeCoverage(12, 10, {square});
  EXPECT_NEAR(cv::sum(cov)[0], 5.6 * 3.75, 1e-5);
  EXPECT_NEAR(cov.at<float>(4, 2), 0.2, 1e-6);    // pixel 2 covers [1.5, 2.5]: 0.2 of it
  EXPECT_NEAR(cov.at<float>(3, 4), 0.375, 1e-6);  // row 3 covers [2.5, 3.5]: 0.375
  EXPECT_EQ(cov.at<float>(5, 5), 1.0f);
  EXPECT_EQ(cov.at<float>(0, 0), 0.0f);
  // The union of overlapping polygons is counted once.
  const cv::Mat twice = RasterizeCoverage(12, 10, {square, square});
  EXPECT_EQ(cv::norm(cov, twice, cv::NORM_INF), 0.0);
}

TEST(SynthRender, BlurKeepsFlatRegionsFlatAndEqualsFullBlurNearEdges) {
  const Polygon tri = {{10.2, 5.5}, {50.7, 12.3}, {22.1, 40.9}};
  const cv::Mat ideal = RasterizeLayers(64, 48, 200.0, {CoverageLayer{{tri}, -150.0}});
  const cv::Mat ours = BlurNearEdges(ideal, 0.7, 5.0, 8);
  cv::Mat full;
  cv::GaussianBlur(ideal, full, cv::Size(9, 9), 0.7, 0.7, cv::BORDER_REPLICATE);
  EXPECT_LT(cv::norm(ours, full, cv::NORM_INF), 1e-3);
  EXPECT_EQ(ours.at<float>(47, 63), 200.0f);  // far from the triangle: untouched
}

// ---- PSF families and output containers -------------------------------------------------------

struct KernelMoments {
  double sum = 0, mean_x = 0, mean_y = 0, along = 0, across = 0;
};

// Moments of a centred kernel about its centre tap, `along` / `across` the direction angle_deg.
KernelMoments MomentsOf(const cv::Mat& k, double angle_deg) {
  const int n = k.rows / 2;
  const double c = std::cos(angle_deg * M_PI / 180), s = std::sin(angle_deg * M_PI / 180);
  KernelMoments m;
  for (int i = -n; i <= n; ++i) {
    for (int j = -n; j <= n; ++j) {
      const double w = k.at<float>(i + n, j + n);
      EXPECT_GE(w, 0.0f);
      const double u = j * c + i * s, v = -j * s + i * c;
      m.sum += w;
      m.mean_x += w * j;
      m.mean_y += w * i;
      m.along += w * u * u;
      m.across += w * v * v;
    }
  }
  return m;
}

// The kernels are the PSF integrated over each pixel square: mass and centroid are exact, and the
// second moment is the PSF's plus the pixel aperture's 1/12 px², up to the error of binning the
// PSF into pixels (< 0.07 px² for a disc; for a thin line up to ¼ px², a point of it moves by at
// most ½ px per axis to its pixel centre).
TEST(SynthPsf, DiscAndMotionKernelsIntegrateToOneWithTheirSecondMoments) {
  for (double r : {0.8, 1.0, 1.5, 2.0, 2.7, 4.3}) {
    const cv::Mat k = DiscPsfKernel(r);
    const KernelMoments m = MomentsOf(k, 0.0);
    EXPECT_NEAR(m.sum, 1.0, 1e-6) << "R " << r;
    EXPECT_NEAR(m.mean_x, 0.0, 1e-9);
    EXPECT_NEAR(m.mean_y, 0.0, 1e-9);
    EXPECT_NEAR(m.along, r * r / 4 + 1.0 / 12, 0.07) << "R " << r;
    EXPECT_NEAR(m.across, m.along, 1e-6) << "R " << r;  // isotropic
    EXPECT_GT(k.at<float>(k.rows / 2, k.rows / 2), 0.0f);
    // Pixel-integrated, not a 0/1 stencil: the rim taps are fractions of the inner ones.
    const float inner = k.at<float>(k.rows / 2, k.rows / 2);
    int partial = 0;
    for (int i = 0; i < k.rows * k.cols; ++i) {
      const float w = k.at<float>(i / k.cols, i % k.cols);
      partial += w > 0.0f && w < 0.999f * inner;
    }
    EXPECT_GT(partial, 0) << "R " << r;
  }
  for (double len : {3.0, 4.0, 5.5, 8.0}) {
    for (double a : {0.0, 30.0, 45.0, 90.0, 160.0}) {
      const KernelMoments m = MomentsOf(MotionPsfKernel(len, a), a);
      EXPECT_NEAR(m.sum, 1.0, 1e-6);
      EXPECT_NEAR(m.mean_x, 0.0, 1e-9);
      EXPECT_NEAR(m.mean_y, 0.0, 1e-9);
      EXPECT_NEAR(m.along, len * len / 12 + 1.0 / 12, 0.26) << "L " << len << " at " << a;
      EXPECT_LT(m.across, 0.13) << "L " << len << " at " << a;
    }
  }
  // The Gaussian family's 2-D kernel keeps σ² per axis.
  ImagingOptions g;
  g.blur_sigma_px = 1.3;
  const KernelMoments mg = MomentsOf(PsfKernel(g), 0.0);
  EXPECT_NEAR(mg.sum, 1.0, 1e-6);
  EXPECT_NEAR(mg.along, 1.69, 1e-3);
}

// Near-edge filtering equals filtering the whole image, for the 2-D families too.
TEST(SynthPsf, DiscAndMotionNearEdgesEqualTheFullFilter) {
  const Polygon tri = {{20.2, 15.5}, {70.7, 22.3}, {32.1, 60.9}};
  const cv::Mat ideal = RasterizeLayers(96, 80, 200.0, {CoverageLayer{{tri}, -150.0}});
  for (const cv::Mat& k : {DiscPsfKernel(2.3), MotionPsfKernel(6.0, 35.0)}) {
    const cv::Mat ours = FilterNearEdges(ideal, k, 8);
    cv::Mat full;
    cv::filter2D(ideal, full, CV_32F, k, cv::Point(-1, -1), 0.0, cv::BORDER_REPLICATE);
    EXPECT_LT(cv::norm(ours, full, cv::NORM_INF), 1e-3);
    EXPECT_EQ(ours.at<float>(79, 95), 200.0f);  // far from the triangle: untouched
    EXPECT_NEAR(cv::sum(ours)[0], cv::sum(ideal)[0], 1e-6 * cv::sum(ideal)[0]);  // mass kept
  }
}

// With an edge map (the scene without its smooth illumination), a linear backlight ramp passes
// the PSF unchanged where the scene is flat and is blurred with the scene near its edges.
TEST(SynthPsf, EdgeMapLeavesALinearRampAsTheFullBlurDoes) {
  const Polygon tri = {{30.2, 25.5}, {70.7, 32.3}, {42.1, 60.9}};
  const cv::Mat structure = RasterizeLayers(128, 96, 200.0, {CoverageLayer{{tri}, -150.0}});
  const cv::Mat lit = structure.mul(BacklightRampField(128, 96, 0.3, 20.0));
  ImagingOptions o;
  o.psf = PsfKind::kDisc;
  o.disc_radius_px = 2.0;
  o.tile_size = 8;
  const cv::Mat ours = ApplyPsfNearEdges(lit, o, structure);
  cv::Mat full;
  cv::filter2D(lit, full, CV_32F, PsfKernel(o), cv::Point(-1, -1), 0.0, cv::BORDER_REPLICATE);
  const cv::Rect interior(4, 4, 120, 88);  // replication at the border bends the ramp
  EXPECT_LT(cv::norm(ours(interior), full(interior), cv::NORM_INF), 2e-3);
  EXPECT_GT(cv::norm(lit, ours, cv::NORM_INF), 10.0);  // the edges were blurred
}

TEST(SynthOutput, BitDepthContainersHoldTheValuesTheyShould) {
  const Polygon square = {{10.3, 10.3}, {40.6, 10.3}, {40.6, 30.8}, {10.3, 30.8}};
  ImagingOptions o;
  o.read_noise_dn = 3.0;
  o.seed = 9;
  auto render = [&](int depth, int container, BitAlign align) {
    ImagingOptions q = o;
    q.bit_depth = depth;
    q.container_bits = container;
    q.align = align;
    const double fs = FullScaleDn(depth);
    // Background at full scale: the noise pushes values over it, quantisation must clip them.
    const cv::Mat ideal = RasterizeLayers(64, 48, fs, {CoverageLayer{{square}, -0.9 * fs}});
    return FormImage(ideal, q);
  };
  double max_v = 0;
  const cv::Mat right12 = render(12, 16, BitAlign::kRight);
  ASSERT_EQ(right12.type(), CV_16U);
  cv::minMaxLoc(right12, nullptr, &max_v);
  EXPECT_EQ(max_v, 4095.0);  // clipped at the depth's full scale, not the container's
  const cv::Mat left12 = render(12, 16, BitAlign::kLeft);
  cv::Mat low_bits;
  cv::bitwise_and(left12, cv::Scalar(15), low_bits);
  EXPECT_EQ(cv::countNonZero(low_bits), 0);  // multiples of 16
  cv::Mat shifted;
  right12.convertTo(shifted, CV_16U, 16.0);
  EXPECT_EQ(cv::norm(shifted, left12, cv::NORM_INF), 0.0);  // same values, moved up 4 bits
  const cv::Mat right10 = render(10, 0, BitAlign::kRight);  // container 0: automatic (16)
  ASSERT_EQ(right10.type(), CV_16U);
  cv::minMaxLoc(right10, nullptr, &max_v);
  EXPECT_EQ(max_v, 1023.0);
  const cv::Mat left14 = render(14, 16, BitAlign::kLeft);
  cv::bitwise_and(left14, cv::Scalar(3), low_bits);
  EXPECT_EQ(cv::countNonZero(low_bits), 0);
  const cv::Mat eight_in_16 = render(8, 16, BitAlign::kRight);
  ASSERT_EQ(eight_in_16.type(), CV_16U);
  cv::minMaxLoc(eight_in_16, nullptr, &max_v);
  EXPECT_EQ(max_v, 255.0);
  EXPECT_EQ(render(8, 0, BitAlign::kRight).type(), CV_8U);
  EXPECT_EQ(render(16, 0, BitAlign::kLeft).type(), CV_16U);
  // Bad combinations name the option.
  ImagingOptions bad;
  bad.bit_depth = 12;
  bad.container_bits = 8;
  try {
    bad.Validate();
    ADD_FAILURE() << "a 12-bit depth in an 8-bit container was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("container_bits"), std::string::npos) << e.what();
  }
  bad = ImagingOptions{};
  bad.bit_depth = 11;
  EXPECT_THROW(bad.Validate(), std::invalid_argument);
  bad = ImagingOptions{};
  bad.psf = PsfKind::kDisc;
  bad.disc_radius_px = 0.0;
  try {
    bad.Validate();
    ADD_FAILURE() << "a zero disc radius was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("disc_radius_px"), std::string::npos) << e.what();
  }
  EXPECT_EQ(PsfKindFromName(PsfKindName(PsfKind::kMotion)), PsfKind::kMotion);
  EXPECT_THROW(PsfKindFromName("box"), std::invalid_argument);
}

}  // namespace
}  // namespace circlemetry::synth
