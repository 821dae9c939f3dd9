// Image formation after rasterisation: optics blur, illumination fields, sensor noise and
// quantisation.
//
// The input is the ideal irradiance image in DN (CV_32F, from RasterizeLayers). The PSF is one of
// three families (PsfKind): a Gaussian (lens blur), a disc (a defocused lens: a pillbox of radius
// R) or a linear motion smear (length L along a direction). It is applied only in tiles where the
// image is not flat (flat regions stay exactly flat, so the work follows the edges, not the frame
// area). The disc and motion kernels are pixel-integrated: each tap is the exact fraction of the
// PSF's mass that falls in that pixel square (an area for the disc, a length for the smear), so
// they sum to 1 and a sub-pixel radius or length still blurs, which a 0/1 stencil would not.
//
// Noise is Gaussian read noise plus, optionally, shot noise (Gaussian approximation of Poisson
// statistics with a given gain). Every pixel row draws from its own counter-based random stream
// keyed by (seed, stream, row): equal seeds give byte-identical images whatever the thread count.
//
// Output: `bit_depth` significant bits (8, 10, 12, 14 or 16; DN, noise and levels are in units of
// that depth) stored in an 8- or 16-bit container, right-aligned (a 12-bit value 0..4095 as is)
// or left-aligned (shifted up to the container's top bits: 12-bit values become multiples of 16).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "circlemetry/core/enum_names.h"

namespace circlemetry::synth {

enum class PsfKind { kGaussian, kDisc, kMotion };
}  // namespace circlemetry::synth

namespace circlemetry {
template <>
struct EnumNameTable<synth::PsfKind> {
  static constexpr std::string_view kWhat = "psf";
  static constexpr std::array<std::pair<synth::PsfKind, std::string_view>, 3> kNames = {{
      {synth::PsfKind::kGaussian, "gaussian"},
      {synth::PsfKind::kDisc, "disc"},
      {synth::PsfKind::kMotion, "motion"},
  }};
};
}  // namespace circlemetry

namespace circlemetry::synth {
enum class BitAlign { kRight, kLeft };
}  // namespace circlemetry::synth

namespace circlemetry {
template <>
struct EnumNameTable<synth::BitAlign> {
  static constexpr std::string_view kWhat = "align";
  static constexpr std::array<std::pair<synth::BitAlign, std::string_view>, 2> kNames = {{
      {synth::BitAlign::kRight, "right"},
      {synth::BitAlign::kLeft, "left"},
  }};
};
}  // namespace circlemetry

namespace circlemetry::synth {

struct ImagingOptions {
  PsfKind psf = PsfKind::kGaussian;
  double blur_sigma_px = 0.7;       // kGaussian: σ; 0 = no blur
  double blur_radius_sigmas = 5.0;  // kGaussian: kernel truncated at this many σ (tail < 1e-6)
  double disc_radius_px = 1.5;      // kDisc: pillbox radius R (> 0)
  double motion_length_px = 3.0;    // kMotion: smear length L (> 0), centred on the pixel
  double motion_angle_deg = 0.0;    // kMotion: direction from +x towards +y (image rows go down)
  double read_noise_dn = 0.0;       // Gaussian σ in DN of bit_depth; 0 = noise-free
  // Shot noise: variance (value / electrons_per_dn) DN², i.e. Poisson in electrons. 0 = off.
  double electrons_per_dn = 0.0;
  int bit_depth = 8;                  // significant bits: 8, 10, 12, 14 or 16
  int container_bits = 0;             // 8 (CV_8U) or 16 (CV_16U); 0 = 8 for 8-bit depth, else 16
  BitAlign align = BitAlign::kRight;  // where the bit_depth bits sit in a wider container
  uint64_t seed = 0;
  int tile_size = 32;  // granularity of the flat/non-flat decision for the blur
  int threads = 0;     // noise rows on this many threads (0 = DefaultThreadCount());
                       // results do not depend on it

  // Checks every option (PSF parameters, noise, depth, container); std::invalid_argument naming
  // the offending field.
  void Validate() const;
};

// Full scale of a depth: 2^bits − 1 (255, 1023, 4095, 16383, 65535). Throws std::invalid_argument
// naming the bit depth for other values.
double FullScaleDn(int bit_depth);
// The container actually used (resolves container_bits = 0). Throws std::invalid_argument, naming
// the option, for a container other than 8/16 or narrower than the bit depth.
int ContainerBits(const ImagingOptions& options);

// Names used on command lines and in truth files: "gaussian", "disc", "motion"; "left", "right".
std::string PsfKindName(PsfKind kind);
PsfKind PsfKindFromName(const std::string& name);  // std::invalid_argument for other names
std::string BitAlignName(BitAlign align);
BitAlign BitAlignFromName(const std::string& name);

// Pixel-integrated PSF kernels (CV_32F, odd square size, centred, summing to 1 to float accuracy).
// Disc: tap (i, j) = area of the disc of radius R inside pixel (i, j) / πR². Motion: tap = length
// of the centred segment of length L at `angle_deg` inside the pixel / L.
cv::Mat DiscPsfKernel(double radius_px);
cv::Mat MotionPsfKernel(double length_px, double angle_deg);
// The 2-D kernel of any family (the Gaussian as the outer product of its separable 1-D kernel);
// for inspection: the blur below uses the separable form for the Gaussian.
cv::Mat PsfKernel(const ImagingOptions& options);

// Gaussian blur restricted to non-flat tiles (plus the kernel radius), on a CV_32F image.
// `edge_map` (optional, same size): decide flatness on it instead of on `ideal` (see FormImage).
cv::Mat BlurNearEdges(const cv::Mat& ideal, double sigma_px, double radius_sigmas = 5.0,
                      int tile_size = 32, const cv::Mat& edge_map = cv::Mat());
// Any centred, point-symmetric 2-D kernel (CV_32F, odd size), restricted the same way.
cv::Mat FilterNearEdges(const cv::Mat& ideal, const cv::Mat& kernel, int tile_size = 32,
                        const cv::Mat& edge_map = cv::Mat());
// The PSF of `options`, restricted the same way.
cv::Mat ApplyPsfNearEdges(const cv::Mat& ideal, const ImagingOptions& options,
                          const cv::Mat& edge_map = cv::Mat());

// Blur, noise, quantisation. `stream` separates the noise of several images rendered with one seed
// (e.g. the view index). `edge_map`: when `ideal` carries a smooth illumination field (a backlight
// ramp, vignetting) no tile of it is flat; pass the same scene without that field and the PSF runs
// only near its edges. That is exact for a linear field (a symmetric PSF leaves it unchanged) and
// within ~1e-4 DN for a quadratic falloff. Throws std::invalid_argument for bad options.
cv::Mat FormImage(const cv::Mat& ideal, const ImagingOptions& options, uint64_t stream = 0,
                  const cv::Mat& edge_map = cv::Mat());

// Smooth multiplicative illumination fields (CV_32F, width × height), for the ideal irradiance.
// Backlight ramp: 1 + fraction·(t − ½), t ∈ [0, 1] the position across the frame along the
// direction `angle_deg` (from +x towards +y): the level changes by `fraction` of itself from one
// side of the frame to the other, unchanged at the centre.
cv::Mat BacklightRampField(int width, int height, double fraction, double angle_deg);
// Vignetting: 1 − fraction·(ρ / ρ_corner)², ρ the distance from the frame centre: `fraction` of the
// light lost in the corners.
cv::Mat VignettingField(int width, int height, double fraction);

// A deterministic standard-normal generator (splitmix64 + Marsaglia polar method), so noise does
// not depend on the standard library's distribution implementation.
class NormalStream {
 public:
  explicit NormalStream(uint64_t key) : state_(key) {}
  double Next();
  double Uniform();  // in [0, 1)

 private:
  uint64_t NextBits();
  uint64_t state_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// Mixes several 64-bit keys into one well-distributed key.
uint64_t MixKeys(uint64_t a, uint64_t b, uint64_t c = 0);

}  // namespace circlemetry::synth
