// Camera files with values no lens could have are refused when read, naming the file and key.
#include <gtest/gtest.h>

#include <string>

#include "circlemetry/core/camera_io.h"
#include "circlemetry/core/camera_plausibility.h"
#include "circlemetry/core/errors.h"

namespace circlemetry {
namespace {

std::string CameraJson(const std::string& size, const std::string& K, const std::string& dist) {
  return "{\"format\": \"circlemetry.camera/1\", \"image_size\": " + size +
         ", \"lens_model\": \"opencv5\", \"K\": " + K + ", \"distortion\": " + dist + "}";
}

const char* kSize = "[2304, 1750]";
const char* kK = "[[6972.5, 0, 1167.1], [0, 6972.5, 880.1], [0, 0, 1]]";
const char* kDist = "[-0.09, 0.07, -5e-4, -5e-4, 0.045]";

// The message of the InputError ParseCameraJson throws, or "" when it accepts the text.
std::string Refusal(const std::string& text) {
  try {
    ParseCameraJson(text, "cam.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(CameraPlausibility, RealisticCamerasAreAccepted) {
  EXPECT_EQ(Refusal(CameraJson(kSize, kK, kDist)), "");
  // A wide lens (fx about a third of the width, 60° to the corner) with barrel distortion.
  EXPECT_EQ(Refusal(CameraJson("[6016, 4016]", "[[2070, 0, 3008], [0, 2070, 2008], [0, 0, 1]]",
                               "[-0.05, 0.005, 0, 0, 0]")),
            "");
}

TEST(CameraPlausibility, AbsurdValuesNameTheFileAndKey) {
  struct Case {
    std::string size, K, dist, key;
  };
  const Case cases[] = {
      {kSize, "[[1e300, 0, 1167.1], [0, 6972.5, 880.1], [0, 0, 1]]", kDist, "'K'"},
      {kSize, "[[1e-300, 0, 1167.1], [0, 6972.5, 880.1], [0, 0, 1]]", kDist, "'K'"},
      {kSize, "[[6972.5, 0, 1e7], [0, 6972.5, 880.1], [0, 0, 1]]", kDist, "'K'"},
      {kSize, "[[6972.5, 0, 1167.1], [0, 500, 880.1], [0, 0, 1]]", kDist, "'K'"},  // fx/fy 14
      {kSize, kK, "[1e200, 0.07, -5e-4, -5e-4, 0.045]", "'distortion'"},
      {kSize, kK, "[-20, 0, 0, 0, 0]", "'distortion'"},  // folds back inside the image
      {"[2147483647, 2147483647]", kK, kDist, "'image_size'"},
      {"[70000, 10]", kK, kDist, "'image_size'"},
  };
  for (const Case& c : cases) {
    const std::string m = Refusal(CameraJson(c.size, c.K, c.dist));
    EXPECT_NE(m.find("cam.json"), std::string::npos) << c.K << c.dist << ": " << m;
    EXPECT_NE(m.find("key " + c.key), std::string::npos) << c.K << c.dist << ": " << m;
  }
}

TEST(CameraPlausibility, FoldingDistortionIsFoundAtTheRadiusItFolds) {
  // opencv5 with k1 < 0 alone: r(1 + k1 r²) turns at r = 1/√(−3 k1), distorted radius
  // (2/3)·r there. With k1 = −2 it folds at ρ = 0.272: corners 707.8 px from the centre stay
  // short of it with fx 3000 (ρ = 0.236), not with fx 1600 (ρ = 0.442).
  const Camera inside(LensModelId::kOpenCV5, 1000, 1000, {3000, 3000, 500, 500, -2, 0, 0, 0, 0});
  EXPECT_FALSE(FindImplausibility(inside).has_value());
  const Camera beyond(LensModelId::kOpenCV5, 1000, 1000, {1600, 1600, 500, 500, -2, 0, 0, 0, 0});
  const auto bad = FindImplausibility(beyond);
  ASSERT_TRUE(bad.has_value());
  EXPECT_EQ(bad->part, CameraPart::kDistortion);
  EXPECT_NE(bad->reason.find("folds back"), std::string::npos) << bad->reason;
}

}  // namespace
}  // namespace circlemetry
