// Image formation after rasterisation: optics blur, sensor noise and quantisation.
//
// The input is the ideal irradiance image in DN (CV_32F, from RasterizeLayers). The Gaussian PSF is
// applied only in tiles where the image is not flat (flat regions stay exactly flat, so the work
// follows the edges, not the frame area). Noise is Gaussian read noise plus, optionally, shot noise
// (Gaussian approximation of Poisson statistics with a given gain). Every pixel row draws from its
// own counter-based random stream keyed by (seed, stream, row): equal seeds give byte-identical
// images whatever the thread count.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

namespace circlemetry::synth {

struct ImagingOptions {
  double blur_sigma_px = 0.7;      // Gaussian PSF σ; 0 = no blur
  double blur_radius_sigmas = 5.0; // kernel truncated at this many σ (tail mass < 1e-6)
  double read_noise_dn = 0.0;      // Gaussian σ in output DN; 0 = noise-free
  // Shot noise: variance (value / electrons_per_dn) DN², i.e. Poisson in electrons. 0 = off.
  double electrons_per_dn = 0.0;
  int bit_depth = 8;               // 8 → CV_8U, 16 → CV_16U
  uint64_t seed = 0;
  int tile_size = 32;              // granularity of the flat/non-flat decision for the blur
  int threads = 2;                 // rows are split between threads; results do not depend on it
};

// Full scale of the output depth: 255 or 65535. Throws std::invalid_argument for other depths.
double FullScaleDn(int bit_depth);

// Gaussian blur restricted to non-flat tiles (plus the kernel radius), on a CV_32F image.
cv::Mat BlurNearEdges(const cv::Mat& ideal, double sigma_px, double radius_sigmas = 5.0,
                      int tile_size = 32);

// Blur, noise, quantisation. `stream` separates the noise of several images rendered with one seed
// (e.g. the view index). Throws std::invalid_argument for bad options.
cv::Mat FormImage(const cv::Mat& ideal, const ImagingOptions& options, uint64_t stream = 0);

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
