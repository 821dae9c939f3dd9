// Gear measurement (MeasureGear: addendum corners, robust ellipse, pose, root-circle cue,
// integrity checks) on a small image of the small gear below. Input: an encoded image (PNG,
// JPEG, PNM or BMP; at most 512 x 512, fuzz_util.h). The camera follows the image's size
// (SmallCamera), so every decodable size is measured; the seed images are rendered with it
// (fuzz/make_corpus.sh).
#include "circlemetry/metrology/gear_measurement.h"
#include "fuzz_util.h"

using namespace circlemetry;

namespace {

GearSpec SmallGear() {
  GearSpec g;
  g.addendum_diameter_mm = 100.0;
  g.teeth = 10;
  g.pressure_angle_deg = 20.0;
  g.face_width_mm = 10.0;
  g.boss_diameter_mm = 60.0;
  g.boss_height_mm = 5.0;
  return g;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const GearSpec gear = SmallGear();
  const cv::Mat image = fuzz::DecodeSmallImage(data, size);
  if (image.empty()) return 0;
  GearMeasurementOptions options;
  options.detector.threads = 1;  // reproducible, and libFuzzer runs one input at a time
  fuzz::RunExpectingRejection([&] {
    const Camera camera = fuzz::SmallCamera(image.cols, image.rows);
    const GearMeasurement m = MeasureGear(image, camera, gear, options);
    if (fuzz::Verbose()) {
      std::fprintf(stderr, "%dx%d type %d: ok %d, %d/%d corners, %s%s\n", image.cols, image.rows,
                   image.type(), m.ok(), m.corners_used, m.corners_detected, m.message.c_str(),
                   m.refused_by.c_str());
    }
    if (m.ok()) {
      fuzz::CheckOrDie(m.center_mm.allFinite() && m.normal.allFinite() && m.center_px.allFinite(),
                       "MeasureGear: ok with a non-finite centre or normal");
      fuzz::CheckOrDie(std::abs(m.normal.norm() - 1.0) < 1e-6 && m.normal.z() > 0,
                       "MeasureGear: ok with a normal that is not a unit vector away from the "
                       "camera");
    }
  });
  return 0;
}
