#include "circlemetry/synth/imaging.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace circlemetry::synth {
namespace {

uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// True when every pixel of the tile and its one-pixel ring equals the tile's first pixel.
bool TileIsFlat(const cv::Mat& img, int x0, int y0, int x1, int y1) {
  const int xa = std::max(0, x0 - 1), xb = std::min(img.cols, x1 + 1);
  const int ya = std::max(0, y0 - 1), yb = std::min(img.rows, y1 + 1);
  const float v = img.at<float>(y0, x0);
  for (int y = ya; y < yb; ++y) {
    const float* row = img.ptr<float>(y);
    for (int x = xa; x < xb; ++x) {
      if (row[x] != v) return false;
    }
  }
  return true;
}

template <typename F>
void ParallelRows(int rows, int threads, F&& body) {
  threads = std::max(1, std::min(threads, rows));
  if (threads == 1) {
    body(0, rows);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    const int a = rows * t / threads, b = rows * (t + 1) / threads;
    pool.emplace_back([&body, a, b] { body(a, b); });
  }
  for (auto& th : pool) th.join();
}

}  // namespace

uint64_t MixKeys(uint64_t a, uint64_t b, uint64_t c) {
  return SplitMix(SplitMix(SplitMix(a) ^ b) ^ c);
}

uint64_t NormalStream::NextBits() {
  state_ += 0x9E3779B97F4A7C15ull;
  uint64_t z = state_;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

double NormalStream::Uniform() { return (NextBits() >> 11) * (1.0 / 9007199254740992.0); }

double NormalStream::Next() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  double u, v, s;
  do {
    u = 2.0 * Uniform() - 1.0;
    v = 2.0 * Uniform() - 1.0;
    s = u * u + v * v;
  } while (s >= 1.0 || s == 0.0);
  const double m = std::sqrt(-2.0 * std::log(s) / s);
  spare_ = v * m;
  has_spare_ = true;
  return u * m;
}

double FullScaleDn(int bit_depth) {
  if (bit_depth == 8) return 255.0;
  if (bit_depth == 16) return 65535.0;
  throw std::invalid_argument("bit depth must be 8 or 16, got " + std::to_string(bit_depth));
}

cv::Mat BlurNearEdges(const cv::Mat& ideal, double sigma_px, double radius_sigmas, int tile_size) {
  if (ideal.type() != CV_32F) throw std::invalid_argument("BlurNearEdges: image must be CV_32F");
  if (!(sigma_px >= 0.0) || !std::isfinite(sigma_px)) {
    throw std::invalid_argument("blur sigma must be finite and >= 0");
  }
  if (tile_size < 4) throw std::invalid_argument("tile size must be >= 4");
  cv::Mat out = ideal.clone();
  if (sigma_px == 0.0) return out;
  const int radius = std::max(1, static_cast<int>(std::ceil(radius_sigmas * sigma_px)));
  const cv::Mat kernel = cv::getGaussianKernel(2 * radius + 1, sigma_px, CV_32F);

  const int tiles_x = (ideal.cols + tile_size - 1) / tile_size;
  const int tiles_y = (ideal.rows + tile_size - 1) / tile_size;
  cv::Mat non_flat(tiles_y, tiles_x, CV_8U, cv::Scalar(0));
  for (int ty = 0; ty < tiles_y; ++ty) {
    for (int tx = 0; tx < tiles_x; ++tx) {
      const int x0 = tx * tile_size, y0 = ty * tile_size;
      const int x1 = std::min(ideal.cols, x0 + tile_size), y1 = std::min(ideal.rows, y0 + tile_size);
      non_flat.at<uint8_t>(ty, tx) = TileIsFlat(ideal, x0, y0, x1, y1) ? 0 : 1;
    }
  }
  // A flat tile changes under the blur only if a non-flat tile lies within the kernel radius.
  const int reach = (radius + tile_size - 1) / tile_size;
  cv::Mat needs_blur;
  cv::dilate(non_flat, needs_blur,
             cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * reach + 1, 2 * reach + 1)));

  for (int ty = 0; ty < tiles_y; ++ty) {
    const uint8_t* mask = needs_blur.ptr<uint8_t>(ty);
    int tx = 0;
    while (tx < tiles_x) {
      if (!mask[tx]) {
        ++tx;
        continue;
      }
      int tx_end = tx;
      while (tx_end < tiles_x && mask[tx_end]) ++tx_end;  // one call per horizontal run of tiles
      const cv::Rect run(tx * tile_size, ty * tile_size,
                         std::min(ideal.cols, tx_end * tile_size) - tx * tile_size,
                         std::min(ideal.rows, (ty + 1) * tile_size) - ty * tile_size);
      // Source window: the run plus the kernel radius, replicated where it leaves the image.
      const cv::Rect want(run.x - radius, run.y - radius, run.width + 2 * radius,
                          run.height + 2 * radius);
      const cv::Rect have = want & cv::Rect(0, 0, ideal.cols, ideal.rows);
      cv::Mat window;
      cv::copyMakeBorder(ideal(have), window, have.y - want.y, want.br().y - have.br().y,
                         have.x - want.x, want.br().x - have.br().x, cv::BORDER_REPLICATE);
      cv::Mat filtered;
      cv::sepFilter2D(window, filtered, CV_32F, kernel, kernel, cv::Point(-1, -1), 0.0,
                      cv::BORDER_CONSTANT);
      filtered(cv::Rect(radius, radius, run.width, run.height)).copyTo(out(run));
      tx = tx_end;
    }
  }
  return out;
}

cv::Mat FormImage(const cv::Mat& ideal, const ImagingOptions& options, uint64_t stream) {
  const double full_scale = FullScaleDn(options.bit_depth);
  if (!(options.read_noise_dn >= 0.0) || !std::isfinite(options.read_noise_dn)) {
    throw std::invalid_argument("read noise must be finite and >= 0 DN");
  }
  if (!(options.electrons_per_dn >= 0.0) || !std::isfinite(options.electrons_per_dn)) {
    throw std::invalid_argument("electrons_per_dn must be finite and >= 0");
  }
  const cv::Mat blurred =
      BlurNearEdges(ideal, options.blur_sigma_px, options.blur_radius_sigmas, options.tile_size);
  cv::Mat out(ideal.rows, ideal.cols, options.bit_depth == 8 ? CV_8U : CV_16U);
  const bool noisy = options.read_noise_dn > 0.0 || options.electrons_per_dn > 0.0;
  if (!noisy) {
    blurred.convertTo(out, out.type());  // saturating round to nearest
    return out;
  }
  const double read_var = options.read_noise_dn * options.read_noise_dn;
  const double inv_gain = options.electrons_per_dn > 0.0 ? 1.0 / options.electrons_per_dn : 0.0;
  ParallelRows(ideal.rows, options.threads, [&](int row_a, int row_b) {
    for (int y = row_a; y < row_b; ++y) {
      const float* in = blurred.ptr<float>(y);
      NormalStream rng(MixKeys(options.seed, stream, static_cast<uint64_t>(y)));
      for (int x = 0; x < ideal.cols; ++x) {
        double v = in[x];
        const double sigma = inv_gain > 0.0 ? std::sqrt(read_var + std::max(0.0, v) * inv_gain)
                                            : options.read_noise_dn;
        v = std::clamp(std::floor(v + sigma * rng.Next() + 0.5), 0.0, full_scale);
        if (options.bit_depth == 8) {
          out.ptr<uint8_t>(y)[x] = static_cast<uint8_t>(v);
        } else {
          out.ptr<uint16_t>(y)[x] = static_cast<uint16_t>(v);
        }
      }
    }
  });
  return out;
}

}  // namespace circlemetry::synth
