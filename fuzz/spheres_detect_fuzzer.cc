// Sphere-target detection and the tracker link from it (LinkTrackerFromImage: DetectSpheres,
// sphere centres, matching, absolute orientation) on a small image. Input: an encoded image (PNG,
// JPEG, PNM or BMP; at most 512 x 512, fuzz_util.h), seen by SmallCamera of its size; the targets
// are those of the seed images (fuzz/make_corpus.sh).
#include <cmath>

#include "circlemetry/metrology/tracker_link.h"
#include "fuzz_util.h"

using namespace circlemetry;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<TrackerTarget> targets = fuzz::SmallGearTargets();
  const cv::Mat image = fuzz::DecodeSmallImage(data, size);
  if (image.empty()) return 0;
  // The sphere centres' covariance refits each silhouette once per edge coordinate, and a fit is
  // over every ray: quadratic in the rays, 10 s an input with the default 180 under the
  // sanitizers. 36 rays still give every stage of the link its work, at 0.4 s; and 8 blobs at
  // most (3 make a link) keep a mutated image full of blobs well inside the 10 s timeout.
  LinkTrackerOptions options;
  options.detector.num_rays = 36;
  options.detector.max_targets = 8;
  fuzz::RunExpectingRejection([&] {
    const Camera camera = fuzz::SmallCamera(image.cols, image.rows);
    const LinkTrackerResult r = LinkTrackerFromImage(image, camera, targets, options);
    if (fuzz::Verbose()) {
      std::fprintf(stderr, "%dx%d type %d: ok %d, %zu spheres: %s\n", image.cols, image.rows,
                   image.type(), r.ok(), r.detections.size(), r.message.c_str());
    }
    if (r.ok()) {
      const Eigen::Matrix3d& R = r.link.tracker_from_camera.R;
      fuzz::CheckOrDie(R.allFinite() && r.link.tracker_from_camera.t.allFinite() &&
                           (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6,
                       "LinkTrackerFromImage: ok without a finite rigid transform");
    }
  });
  return 0;
}
