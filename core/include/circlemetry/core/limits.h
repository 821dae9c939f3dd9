// Upper bounds on every count and size an input can ask for. A spec, camera file or option past
// one of them is refused with an InputError naming the key, so that no input can ask for hours
// of work or gigabytes of memory (docs/conventions.md, "Limits"). Each bound is far beyond any
// real use and says why it is where it is.
#pragma once

namespace circlemetry::limits {

// Image side in pixels: the largest sensors made are about 20 000 px across; PNG and TIFF
// decoders stop at 2^16 or below.
inline constexpr int kMaxImageSide = 65536;
// Pixels in one image: 1 Gpx is 2 GB at 16 bit, more than one frame may sensibly take.
inline constexpr double kMaxImagePixels = 1.0e9;
// Circles along one side of a board, and on the whole board: a circle must cover a few pixels
// to be measured, so even a 65536 px image holds far fewer.
inline constexpr int kMaxBoardSide = 500;
inline constexpr int kMaxBoardCircles = 20000;
// Teeth on a gear: the largest spur gears made have a few hundred; more than 1000 would put the
// tooth pitch below the detector's floor on any sensor.
inline constexpr int kMaxTeeth = 1000;
// Images in one calibration and frames one synth run renders.
inline constexpr int kMaxViews = 10000;
inline constexpr int kMaxSynthFrames = 100000;
// PSF size in the renderer (px): beyond this nothing of a circle or tooth edge remains, and the
// kernel alone would need gigabytes.
inline constexpr double kMaxBlurPx = 50.0;

}  // namespace circlemetry::limits
