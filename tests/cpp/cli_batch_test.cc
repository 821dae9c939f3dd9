// The batch tools with and without the prefetch (core/frame_pipeline.h): the same output line for
// line, a bad frame in the middle reported as that frame's failure, 8- and 16-bit frames alike.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/metrology/gear_spec.h"
#include "circlemetry/synth/gear_scene.h"
#include "circlemetry/synth/presets.h"
#include "test_support.h"

namespace circlemetry {
namespace {

namespace fs = std::filesystem;

std::string Tool(const std::string& name) {
  return std::string(CIRCLEMETRY_BINARY_DIR) + "/bin/" + name;
}

int RunCommand(const std::string& command) {
  const int rc = std::system(command.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// The result lines without their timings, which differ from run to run.
std::vector<std::string> ResultLines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) {
    nlohmann::json j = nlohmann::json::parse(line);
    j.erase("timing_ms");
    lines.push_back(j.dump());
  }
  return lines;
}

TEST(BatchCli, MeasureGearGivesTheSameLinesWithAndWithoutPrefetch) {
  const std::string exe = Tool("measure_gear");
  if (!fs::exists(exe)) GTEST_SKIP() << exe << " not built";
  const std::string dir = testing::ScratchDir("batch_measure_gear");
  const Camera camera = synth::PresetCamera(synth::CameraPreset::kPaperMildQuarter);
  GearSpec gear;
  gear.addendum_diameter_mm = 60.0;
  gear.teeth = 24;
  gear.face_width_mm = 10.0;
  synth::GearRenderOptions render;
  render.imaging.blur_sigma_px = 0.7;
  render.imaging.read_noise_dn = 2.0;
  std::vector<std::string> frames;
  for (int k = 0; k < 3; ++k) {
    const synth::RigidPose pose =
        synth::GearPose(4.0 + k, 30.0 + 50.0 * k, 7.0 * k, Eigen::Vector3d(1.5, -2.0, 275.0 + k));
    const cv::Mat image = synth::RenderGearFrame(camera, gear, pose, {}, render, k).image;
    const std::string p8 = dir + "/f" + std::to_string(2 * k) + ".png";
    ASSERT_TRUE(cv::imwrite(p8, image));
    frames.push_back(p8);
    if (k == 1) {
      // The middle of the batch: an unreadable frame, then a 16-bit one.
      const std::string broken = dir + "/f" + std::to_string(2 * k + 1) + "_broken.png";
      std::ofstream(broken) << "not a png";
      frames.push_back(broken);
      cv::Mat deep;
      image.convertTo(deep, CV_16U, 257.0);
      const std::string p16 = dir + "/f" + std::to_string(2 * k + 1) + "_deep.png";
      ASSERT_TRUE(cv::imwrite(p16, deep));
      frames.push_back(p16);
    }
  }
  CameraFile cam;
  cam.camera = camera;
  WriteCameraJson(dir + "/camera.json", cam);
  WriteGearYaml(dir + "/gear.yaml", gear);
  std::string inputs;
  for (const std::string& f : frames) inputs += " " + f;
  std::vector<std::vector<std::string>> outputs;
  for (const std::string mode : {"off", "on", "auto"}) {
    const std::string out = dir + "/results_" + mode + ".jsonl";
    const std::string cmd = exe + " -q --threads 2 --prefetch " + mode + " --camera " + dir +
                            "/camera.json --gear " + dir + "/gear.yaml --out " + out + inputs;
    EXPECT_EQ(RunCommand(cmd), 1) << cmd;  // the broken frame failed, the others did not stop
    outputs.push_back(ResultLines(out));
  }
  ASSERT_EQ(outputs[0].size(), frames.size());
  EXPECT_EQ(outputs[1], outputs[0]);
  EXPECT_EQ(outputs[2], outputs[0]);
  for (size_t k = 0; k < frames.size(); ++k) {
    const nlohmann::json j = nlohmann::json::parse(outputs[0][k]);
    EXPECT_EQ(j["frame"].get<std::string>(), frames[k]);
    const bool broken = frames[k].find("broken") != std::string::npos;
    EXPECT_EQ(j["ok"].get<bool>(), !broken) << outputs[0][k];
    if (broken) {
      EXPECT_NE(j["error"].get<std::string>().find(frames[k]), std::string::npos) << outputs[0][k];
    }
  }
  // The 16-bit copy measures like its 8-bit original, to well within the measurement's noise.
  const nlohmann::json j8 = nlohmann::json::parse(outputs[0][1]);
  const nlohmann::json j16 = nlohmann::json::parse(outputs[0][3]);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(j16["center_mm"][a].get<double>(), j8["center_mm"][a].get<double>(), 1e-3);
  }
}

// camera.json without its provenance (the command line and the time differ between the runs).
nlohmann::json CameraWithoutProvenance(const std::string& path) {
  std::ifstream in(path);
  nlohmann::json j = nlohmann::json::parse(in);
  j.erase("provenance");
  return j;
}

TEST(BatchCli, CalibCirclesGivesTheSameCameraWithAndWithoutPrefetch) {
  const std::string synth = Tool("synth_board"), calib = Tool("calib_circles");
  if (!fs::exists(synth) || !fs::exists(calib)) GTEST_SKIP() << "tools not built";
  const std::string dir = testing::ScratchDir("batch_calib_circles");
  const std::string data = std::string(CIRCLEMETRY_SOURCE_DIR) + "/datasets/default";
  ASSERT_EQ(RunCommand(synth + " -q --camera " + data + "/camera.json --board " + data +
                       "/board.yaml --views 6 --seed 1 --noise-dn 1 --out " + dir + "/boards"),
            0);
  for (const std::string mode : {"off", "on"}) {
    const std::string cmd = calib + " -q --threads 2 --prefetch " + mode + " --method zhang " +
                            "--no-export --board " + data + "/board.yaml --out " + dir +
                            "/camera_" + mode + ".json " + dir + "/boards";
    ASSERT_EQ(RunCommand(cmd), 0) << cmd;
  }
  // calib_circles is not bit-identical from one run to the next even without the prefetch (the
  // solve's reductions run on several threads), and a poorly determined parameter moves most:
  // k3 (σ ~0.6 here) was seen 8e-8 apart between two runs. So each parameter is compared to
  // 1e-5 of its own σ from the file's uncertainty, far below anything a user could see.
  const nlohmann::json off = CameraWithoutProvenance(dir + "/camera_off.json");
  const nlohmann::json on = CameraWithoutProvenance(dir + "/camera_on.json");
  EXPECT_EQ(off["views_used"].get<int>(), 6) << off.dump();
  EXPECT_EQ(on["views_used"], off["views_used"]);
  EXPECT_EQ(on["lens_model"], off["lens_model"]);
  auto params = [](const nlohmann::json& cam) {
    std::vector<double> p = {cam["K"][0][0], cam["K"][1][1], cam["K"][0][2], cam["K"][1][2]};
    for (const auto& d : cam["distortion"]) p.push_back(d.get<double>());
    return p;
  };
  const std::vector<double> p_off = params(off), p_on = params(on);
  const auto sigma = off["uncertainty"]["intrinsics_stddev"].get<std::vector<double>>();
  ASSERT_EQ(p_on.size(), p_off.size());
  ASSERT_EQ(sigma.size(), p_off.size());
  for (size_t k = 0; k < p_off.size(); ++k) {
    ASSERT_GT(sigma[k], 0.0) << k;
    EXPECT_NEAR(p_on[k], p_off[k], 1e-5 * sigma[k]) << "parameter " << k;
  }
  EXPECT_NEAR(on["rms_px"].get<double>(), off["rms_px"].get<double>(), 1e-9);

  // An unreadable view in the middle ends the run naming it, as without the prefetch.
  std::vector<std::string> views;
  for (const auto& e : fs::directory_iterator(dir + "/boards")) {
    if (e.path().extension() == ".png") views.push_back(e.path().string());
  }
  ASSERT_GE(views.size(), 2u);
  const std::string broken = dir + "/broken.png";
  std::ofstream(broken) << "not a png";
  const std::string err = dir + "/stderr.txt";
  EXPECT_EQ(RunCommand(calib + " -q --prefetch on --method zhang --no-export --board " + data +
                       "/board.yaml --out " + dir + "/camera_broken.json " + views[0] + " " +
                       broken + " " + views[1] + " 2>" + err),
            2);
  std::ifstream in(err);
  const std::string message((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(message.find(broken), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir + "/camera_broken.json"));
}

TEST(BatchCli, PrefetchOptionIsValidated) {
  const std::string exe = Tool("measure_gear");
  if (!fs::exists(exe)) GTEST_SKIP() << exe << " not built";
  EXPECT_EQ(
      RunCommand(exe + " -q --prefetch sometimes --camera c.json --gear g.yaml x.png 2>/dev/null"),
      2);
}

}  // namespace
}  // namespace circlemetry
