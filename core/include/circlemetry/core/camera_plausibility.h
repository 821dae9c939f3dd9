// Is a camera model one a real lens and sensor could have? Every camera file is checked when it
// is read, so an absurd value is refused with the file and key named instead of surfacing later
// as "no gear found" on a frame that is fine.
#pragma once

#include <optional>
#include <string>

#include "circlemetry/core/camera.h"

namespace circlemetry {

enum class CameraPart { kImageSize, kFocalLength, kPrincipalPoint, kDistortion };

struct CameraImplausibility {
  CameraPart part;
  std::string reason;  // "fx 1e+300 px is ..." without the file name
};

// The first implausible part, or nullopt. The rules:
//  * image size: each side ≤ limits::kMaxImageSide, the area ≤ limits::kMaxImagePixels;
//  * focal lengths between 1/20 and 1000 times the longer image side (fields of view from
//    ~170° down to ~0.06°), and fx/fy within 1/4..4;
//  * principal point within one image width (height) of the image;
//  * distortion finite and monotonic over the image: along the ray towards each image corner the
//    distorted radius must grow until it reaches the corner, so every pixel has one ray (a model
//    that folds back inside the image maps two rays to one pixel and cannot be inverted there),
//    and the corner's distorted radius below 4 times its undistorted one (pincushion that strong
//    is a typo; strong barrel is a wide lens).
std::optional<CameraImplausibility> FindImplausibility(const Camera& camera);

}  // namespace circlemetry
