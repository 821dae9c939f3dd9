// OptionChecks: each check passes in range, and outside it throws InputError naming the options
// struct, the field and the value, so every Validate() reports a bad option the same way.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "circlemetry/core/camera_exports.h"
#include "circlemetry/core/ellipse_fit.h"
#include "circlemetry/core/errors.h"
#include "circlemetry/core/frame_pipeline.h"
#include "circlemetry/core/option_checks.h"

namespace circlemetry {
namespace {

std::string MessageOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(OptionChecks, PassInRangeAndNameTheFieldOutsideIt) {
  const OptionChecks check("demo options");
  EXPECT_NO_THROW(check.Positive(1e-9, "a"));
  EXPECT_NO_THROW(check.NonNegative(0.0, "a"));
  EXPECT_NO_THROW(check.Within(1.0, 0.0, 1.0, "a"));
  EXPECT_NO_THROW(check.AtLeast(3, 3, "a"));
  EXPECT_NO_THROW(check.IntWithin(0, 0, 0, "a"));
  EXPECT_NO_THROW(check.Require(true, "never"));

  EXPECT_EQ(MessageOf([&] { check.Positive(0.0, "sigma_px"); }),
            "demo options: sigma_px must be a positive number, got 0");
  EXPECT_EQ(MessageOf([&] { check.Within(1.5, 0.0, 1.0, "fraction"); }),
            "demo options: fraction must be in [0, 1], got 1.5");
  EXPECT_EQ(MessageOf([&] { check.AtLeast(2, 6, "min_points"); }),
            "demo options: min_points must be at least 6, got 2");
  EXPECT_EQ(MessageOf([&] { check.IntWithin(-1, 0, 1024, "threads"); }),
            "demo options: threads must be in [0, 1024], got -1");
  EXPECT_EQ(MessageOf([&] { check.Require(false, "a must not exceed b"); }),
            "demo options: a must not exceed b");
  // NaN and infinity are out of every range.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_NE(MessageOf([&] { check.Positive(nan, "x"); }).find("x must be"), std::string::npos);
  EXPECT_NE(MessageOf([&] { check.Positive(inf, "x"); }).find("got inf"), std::string::npos);
  EXPECT_NE(MessageOf([&] { check.NonNegative(nan, "x"); }).find("got nan"), std::string::npos);
  EXPECT_NE(MessageOf([&] { check.Within(nan, 0, 1, "x"); }).find("x must be in"),
            std::string::npos);
}

TEST(OptionChecks, CoreOptionsValidateTheirDefaultsAndNameTheField) {
  EXPECT_NO_THROW(EllipseFitOptions{}.Validate());
  EXPECT_NO_THROW(FramePipelineOptions{}.Validate());
  EXPECT_NO_THROW(CameraExportOptions{}.Validate());

  EllipseFitOptions fit;
  fit.max_iterations = 0;
  EXPECT_NE(MessageOf([&] { fit.Validate(); }).find("ellipse fit options: max_iterations"),
            std::string::npos);
  // The entry point calls it: a bad option is an input error, not a failed fit.
  EXPECT_THROW(FitEllipse({{0, 0}, {1, 0}, {0, 1}, {1, 1}, {2, 1}, {1, 2}}, fit), InputError);

  FramePipelineOptions pipeline;
  pipeline.retry_every = 1;
  EXPECT_NE(MessageOf([&] { pipeline.Validate(); }).find("retry_every must be at least 2"),
            std::string::npos);

  CameraExportOptions exports;
  exports.colmap_camera_id = 0;
  EXPECT_NE(MessageOf([&] { exports.Validate(); }).find("colmap_camera_id"), std::string::npos);
}

}  // namespace
}  // namespace circlemetry
