// Board views: pose sampling, truth and determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "circlemetry/core/errors.h"
#include "circlemetry/synth/board_scene.h"
#include "circlemetry/synth/presets.h"

namespace circlemetry::synth {
namespace {

TEST(SynthBoard, SampledPosesAreSpreadTiltedAndInside) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  BoardSpec board;
  const std::vector<RigidPose> poses = SampleBoardPoses(cam, board, 24, 3);
  ASSERT_EQ(poses.size(), 24u);
  double max_tilt = 0, min_tilt = 90;
  Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
  for (const RigidPose& p : poses) {
    EXPECT_TRUE(BoardCirclesInside(cam, board, p, 8.0));
    const double tilt = std::acos(p.R(2, 2)) * 180 / M_PI;
    max_tilt = std::max(max_tilt, tilt);
    min_tilt = std::min(min_tilt, tilt);
    const Eigen::Vector2d c = *cam.Project(p * Eigen::Vector3d(55, 40, 0));
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  EXPECT_LE(max_tilt, 45.0 + 1e-9);
  EXPECT_GT(max_tilt, 40.0);
  EXPECT_LT(min_tilt, 8.0);
  // Board centres spread over a good part of the frame.
  EXPECT_GT(hi.x() - lo.x(), 0.25 * cam.width());
  EXPECT_GT(hi.y() - lo.y(), 0.25 * cam.height());
}

TEST(SynthBoard, EqualSeedsGiveByteIdenticalImagesAndOthersDiffer) {
  const Camera full = PresetCamera(CameraPreset::kPaperMildQuarter);
  BoardSpec board;
  board.pattern = BoardPattern::kAsymmetricCircles;
  board.rows = 5;
  board.cols = 4;
  board.polarity = Polarity::kLightOnDark;
  const RigidPose pose = SampleBoardPoses(full, board, 1, 9)[0];
  BoardRenderOptions o;
  o.imaging.read_noise_dn = 2.0;
  o.imaging.seed = 42;
  const BoardView a = RenderBoardView(full, board, pose, o, 3);
  o.imaging.threads = 1;
  const BoardView b = RenderBoardView(full, board, pose, o, 3);
  ASSERT_EQ(a.image.type(), CV_8U);
  EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0) << "thread count changed the image";
  o.imaging.seed = 43;
  const BoardView c = RenderBoardView(full, board, pose, o, 3);
  EXPECT_GT(cv::norm(a.image, c.image, cv::NORM_L1), 0.0);
  const BoardView d = RenderBoardView(full, board, pose, o, 4);  // another view index, other noise
  EXPECT_GT(cv::norm(c.image, d.image, cv::NORM_L1), 0.0);
  // Noise statistics: σ ≈ 2 DN in a flat region (the image corner, outside the board).
  cv::Mat patch;
  a.image(cv::Rect(0, 0, 64, 64)).convertTo(patch, CV_64F);
  cv::Scalar mean, sd;
  cv::meanStdDev(patch, mean, sd);
  EXPECT_NEAR(sd[0], 2.0, 0.15);
  EXPECT_NEAR(mean[0], 0.30 * 255, 0.3);
}

TEST(SynthBoard, PolarityAndOutlineAreRendered) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  BoardSpec board;
  const RigidPose pose = SampleBoardPoses(cam, board, 1, 5)[0];
  BoardRenderOptions o;
  o.imaging.blur_sigma_px = 0.0;
  const BoardViewTruth truth = ComputeBoardTruth(cam, board, pose);
  const cv::Mat dark = RenderBoardView(cam, board, pose, o).image;
  board.polarity = Polarity::kLightOnDark;
  const cv::Mat light = RenderBoardView(cam, board, pose, o).image;
  const Eigen::Vector2d c = truth.centers_px[50];
  EXPECT_EQ(dark.at<uint8_t>(std::lround(c.y()), std::lround(c.x())), std::lround(0.12 * 255));
  EXPECT_EQ(light.at<uint8_t>(std::lround(c.y()), std::lround(c.x())), std::lround(0.85 * 255));
  // Between circles 0 and 1 lies the plate; outside the outline the background.
  const Eigen::Vector2d mid = 0.5 * (truth.centers_px[0] + truth.centers_px[1]);
  EXPECT_EQ(dark.at<uint8_t>(std::lround(mid.y()), std::lround(mid.x())), std::lround(0.85 * 255));
  const Eigen::Vector2d outside = *cam.Project(pose * Eigen::Vector3d(-15, -15, 0));
  EXPECT_NEAR(dark.at<uint8_t>(std::lround(outside.y()), std::lround(outside.x())), 0.30 * 255,
              0.5);
}

TEST(SynthBoard, PoseFilesRoundTripAndBadOnesNameTheProblem) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  const std::vector<RigidPose> poses = SampleBoardPoses(cam, BoardSpec{}, 3, 1);
  const std::vector<RigidPose> back = ParsePosesJson(PosesToJson(poses), "poses.json");
  ASSERT_EQ(back.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_LT((back[i].R - poses[i].R).norm(), 1e-12);
    EXPECT_LT((back[i].t - poses[i].t).norm(), 1e-9);
  }
  EXPECT_EQ(ParsePosesJson(R"([{"rvec":[0,0,0],"tvec":[0,0,500]}])", "p").size(), 1u);
  try {
    ParsePosesJson(R"({"poses":[{"rvec":[0,0],"tvec":[0,0,500]}]})", "my.json");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("my.json: poses[0].rvec"), std::string::npos) << e.what();
  }
}

TEST(SynthBoard, TruthJsonFollowsTheDesignContract) {
  const Camera cam = PresetCamera(CameraPreset::kPaperMildQuarter);
  BoardSpec board;
  board.rows = 4;
  board.cols = 5;
  const RigidPose pose = SampleBoardPoses(cam, board, 1, 2)[0];
  const BoardViewTruth truth = ComputeBoardTruth(cam, board, pose);
  const std::string camera_json =
      R"({"format": "circlemetry.camera/1", "image_size": [2304, 1750], "lens_model": "opencv5"})";
  const nlohmann::json j = nlohmann::json::parse(
      BoardTruthJson(camera_json, board, BoardRenderOptions{}, {{"view_0000.png", truth}}));
  EXPECT_EQ(j["camera"]["lens_model"], "opencv5");
  EXPECT_EQ(j["board"]["rows"], 4);
  EXPECT_EQ(j["board"]["pattern"], "symmetric_circles");
  const auto& v = j["views"][0];
  EXPECT_EQ(v["file"], "view_0000.png");
  ASSERT_EQ(v["centers_px"].size(), 20u);
  ASSERT_EQ(v["ellipse_centers_px"].size(), 20u);
  ASSERT_EQ(v["area_centroids_px"].size(), 20u);
  auto vec3 = [](const nlohmann::json& a) {
    return Eigen::Vector3d(a[0].get<double>(), a[1].get<double>(), a[2].get<double>());
  };
  const RigidPose back = RigidPose::FromRvecTvec(vec3(v["rvec"]), vec3(v["tvec"]));
  EXPECT_LT((back.R - pose.R).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(v["centers_px"][7][0].get<double>(), truth.centers_px[7].x());
  // The recorded quasi-eccentricity is what a test has to remove: non-zero, sub-pixel here.
  const double ecc = (truth.ellipse_centers_px[7] - truth.centers_px[7]).norm();
  EXPECT_GT(ecc, 1e-4);
  EXPECT_LT(ecc, 1.0);
}

TEST(SynthBoard, ShotNoiseVarianceFollowsTheSignal) {
  cv::Mat flat(256, 256, CV_32F, cv::Scalar(0));
  flat(cv::Rect(0, 0, 128, 256)).setTo(50.0);
  flat(cv::Rect(128, 0, 128, 256)).setTo(200.0);
  ImagingOptions o;
  o.blur_sigma_px = 0.0;
  o.electrons_per_dn = 0.5;  // variance = value / 0.5 DN²
  o.read_noise_dn = 1.0;
  o.seed = 3;
  cv::Mat img;
  FormImage(flat, o).convertTo(img, CV_64F);
  cv::Scalar m1, s1, m2, s2;
  cv::meanStdDev(img(cv::Rect(0, 0, 128, 256)), m1, s1);
  cv::meanStdDev(img(cv::Rect(128, 0, 128, 256)), m2, s2);
  EXPECT_NEAR(s1[0] * s1[0], 1.0 + 100.0 + 1.0 / 12, 5.0);
  EXPECT_NEAR(s2[0] * s2[0], 1.0 + 400.0 + 1.0 / 12, 20.0);
  EXPECT_NEAR(m1[0], 50.0, 0.2);
}

}  // namespace
}  // namespace circlemetry::synth
