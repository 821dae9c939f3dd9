#include "circlemetry/synth/imaging.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "circlemetry/core/parallel.h"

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

// ∫ √(R² − x²) dx, an antiderivative valid on [−R, R] (x is clamped there).
double HalfChordIntegral(double x, double r) {
  x = std::clamp(x, -r, r);
  return 0.5 * (x * std::sqrt(std::max(0.0, r * r - x * x)) + r * r * std::asin(x / r));
}

// Exact area of the disc |p| ≤ r inside the rectangle [x0, x1] × [y0, y1]. Between the
// breakpoints (where the circle crosses y = y0 or y = y1) the covered chord is one fixed
// combination of the rectangle's sides and the circle, integrated in closed form.
double DiscRectangleArea(double r, double x0, double x1, double y0, double y1) {
  const double a = std::max(x0, -r), b = std::min(x1, r);
  if (!(b > a)) return 0.0;
  std::vector<double> cuts = {a, b};
  for (double y : {y0, y1}) {
    if (std::abs(y) < r) {
      const double x = std::sqrt(r * r - y * y);
      for (double c : {-x, x}) {
        if (c > a && c < b) cuts.push_back(c);
      }
    }
  }
  std::sort(cuts.begin(), cuts.end());
  double area = 0.0;
  for (size_t i = 0; i + 1 < cuts.size(); ++i) {
    const double s = cuts[i], t = cuts[i + 1];
    if (!(t > s)) continue;
    const double m = 0.5 * (s + t), h = std::sqrt(std::max(0.0, r * r - m * m));
    const bool top_is_side = y1<h, bottom_is_side = y0> - h;
    if ((top_is_side ? y1 : h) <= (bottom_is_side ? y0 : -h)) continue;
    const double arc = HalfChordIntegral(t, r) - HalfChordIntegral(s, r);
    area += (top_is_side ? y1 * (t - s) : arc) - (bottom_is_side ? y0 * (t - s) : -arc);
  }
  return area;
}

// Length of the segment p(t) = t·d, t ∈ [t0, t1] (|d| = 1), inside [x0, x1] × [y0, y1]
// (Liang–Barsky clipping).
double SegmentInRectangle(const cv::Point2d& d, double t0, double t1, double x0, double x1,
                          double y0, double y1) {
  auto clip = [&](double dir, double lo, double hi) {
    if (dir == 0.0) {
      if (!(0.0 >= lo && 0.0 <= hi)) t1 = t0 - 1.0;  // the line runs outside this slab
      return;
    }
    double ta = lo / dir, tb = hi / dir;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  };
  clip(d.x, x0, x1);
  clip(d.y, y0, y1);
  return std::max(0.0, t1 - t0);
}

// A kernel of taps f(x0, x1, y0, y1) over the pixel squares of a (2n+1)² grid centred on the
// origin, normalised to sum 1 (the taps are exact masses; the division only removes rounding).
template <typename TapMass>
cv::Mat PixelIntegratedKernel(int n, TapMass&& mass) {
  cv::Mat k64(2 * n + 1, 2 * n + 1, CV_64F);
  for (int i = -n; i <= n; ++i) {
    for (int j = -n; j <= n; ++j) {
      k64.at<double>(i + n, j + n) = mass(j - 0.5, j + 0.5, i - 0.5, i + 0.5);
    }
  }
  k64 /= cv::sum(k64)[0];
  cv::Mat k;
  k64.convertTo(k, CV_32F);
  return k;
}

// The tiles of `edge_map` that are not flat, grown by the kernel radius: the only ones a
// filter with that radius can change.
cv::Mat TilesToFilter(const cv::Mat& edge_map, int radius, int tile_size) {
  const int tiles_x = (edge_map.cols + tile_size - 1) / tile_size;
  const int tiles_y = (edge_map.rows + tile_size - 1) / tile_size;
  cv::Mat non_flat(tiles_y, tiles_x, CV_8U, cv::Scalar(0));
  for (int ty = 0; ty < tiles_y; ++ty) {
    for (int tx = 0; tx < tiles_x; ++tx) {
      const int x0 = tx * tile_size, y0 = ty * tile_size;
      const int x1 = std::min(edge_map.cols, x0 + tile_size);
      const int y1 = std::min(edge_map.rows, y0 + tile_size);
      non_flat.at<uint8_t>(ty, tx) = TileIsFlat(edge_map, x0, y0, x1, y1) ? 0 : 1;
    }
  }
  // A flat tile changes under the blur only if a non-flat tile lies within the kernel radius.
  const int reach = (radius + tile_size - 1) / tile_size;
  cv::Mat needs;
  cv::dilate(non_flat, needs,
             cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * reach + 1, 2 * reach + 1)));
  return needs;
}

// Runs `filter` (window → filtered window, same size) over every horizontal run of tiles that
// needs it, on the run plus `radius` (replicated beyond the image), and copies the run back.
template <typename Filter>
cv::Mat FilterTiles(const cv::Mat& ideal, const cv::Mat& edge_map, int radius, int tile_size,
                    Filter&& filter) {
  if (ideal.type() != CV_32F) throw std::invalid_argument("blur: image must be CV_32F");
  if (tile_size < 4) throw std::invalid_argument("blur: tile size must be >= 4");
  const cv::Mat& map = edge_map.empty() ? ideal : edge_map;
  if (map.size() != ideal.size() || map.type() != CV_32F) {
    throw std::invalid_argument("blur: edge map must be CV_32F and the size of the image");
  }
  cv::Mat out = ideal.clone();
  const cv::Mat needs_blur = TilesToFilter(map, radius, tile_size);
  for (int ty = 0; ty < needs_blur.rows; ++ty) {
    const uint8_t* mask = needs_blur.ptr<uint8_t>(ty);
    int tx = 0;
    while (tx < needs_blur.cols) {
      if (!mask[tx]) {
        ++tx;
        continue;
      }
      int tx_end = tx;
      while (tx_end < needs_blur.cols && mask[tx_end]) ++tx_end;  // one call per run of tiles
      const cv::Rect run(tx * tile_size, ty * tile_size,
                         std::min(ideal.cols, tx_end * tile_size) - tx * tile_size,
                         std::min(ideal.rows, (ty + 1) * tile_size) - ty * tile_size);
      const cv::Rect want(run.x - radius, run.y - radius, run.width + 2 * radius,
                          run.height + 2 * radius);
      const cv::Rect have = want & cv::Rect(0, 0, ideal.cols, ideal.rows);
      cv::Mat window;
      cv::copyMakeBorder(ideal(have), window, have.y - want.y, want.br().y - have.br().y,
                         have.x - want.x, want.br().x - have.br().x, cv::BORDER_REPLICATE);
      const cv::Mat filtered = filter(window);
      filtered(cv::Rect(radius, radius, run.width, run.height)).copyTo(out(run));
      tx = tx_end;
    }
  }
  return out;
}

void RequireFiniteAtLeast(double v, double lo, bool strict, const std::string& name) {
  if (!std::isfinite(v) || (strict ? !(v > lo) : !(v >= lo))) {
    throw std::invalid_argument(name + " must be finite and " + (strict ? "> " : ">= ") +
                                std::to_string(lo) + ", got " + std::to_string(v));
  }
}

// Stores a quantised value v ∈ [0, full scale] of the bit depth in the container.
template <typename T>
void StoreValue(double v, int shift, T* dst) {
  *dst = static_cast<T>(static_cast<uint32_t>(v) << shift);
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
  if (bit_depth == 8 || bit_depth == 10 || bit_depth == 12 || bit_depth == 14 || bit_depth == 16) {
    return static_cast<double>((1u << bit_depth) - 1u);
  }
  throw std::invalid_argument("bit_depth must be 8, 10, 12, 14 or 16, got " +
                              std::to_string(bit_depth));
}

int ContainerBits(const ImagingOptions& o) {
  FullScaleDn(o.bit_depth);
  const int bits = o.container_bits == 0 ? (o.bit_depth == 8 ? 8 : 16) : o.container_bits;
  if (bits != 8 && bits != 16) {
    throw std::invalid_argument("container_bits must be 8 or 16 (0: automatic), got " +
                                std::to_string(o.container_bits));
  }
  if (bits < o.bit_depth) {
    throw std::invalid_argument("container_bits " + std::to_string(bits) +
                                " cannot hold bit_depth " + std::to_string(o.bit_depth));
  }
  return bits;
}

void ImagingOptions::Validate() const {
  const ImagingOptions& o = *this;
  ContainerBits(o);
  RequireFiniteAtLeast(o.read_noise_dn, 0.0, false, "read_noise_dn");
  RequireFiniteAtLeast(o.electrons_per_dn, 0.0, false, "electrons_per_dn");
  if (o.tile_size < 4) throw std::invalid_argument("tile_size must be >= 4");
  if (o.threads < 0) throw std::invalid_argument("threads must be >= 0 (0 = the default count)");
  switch (o.psf) {
    case PsfKind::kGaussian:
      RequireFiniteAtLeast(o.blur_sigma_px, 0.0, false, "blur_sigma_px");
      RequireFiniteAtLeast(o.blur_radius_sigmas, 0.0, true, "blur_radius_sigmas");
      break;
    case PsfKind::kDisc:
      RequireFiniteAtLeast(o.disc_radius_px, 0.0, true, "disc_radius_px");
      if (o.disc_radius_px > 200.0) throw std::invalid_argument("disc_radius_px must be <= 200");
      break;
    case PsfKind::kMotion:
      RequireFiniteAtLeast(o.motion_length_px, 0.0, true, "motion_length_px");
      if (o.motion_length_px > 400.0) {
        throw std::invalid_argument("motion_length_px must be <= 400");
      }
      if (!std::isfinite(o.motion_angle_deg)) {
        throw std::invalid_argument("motion_angle_deg must be finite");
      }
      break;
  }
}

std::string PsfKindName(PsfKind kind) { return EnumName(kind); }

PsfKind PsfKindFromName(const std::string& name) { return EnumFromName<PsfKind>(name); }

std::string BitAlignName(BitAlign align) { return EnumName(align); }

BitAlign BitAlignFromName(const std::string& name) { return EnumFromName<BitAlign>(name); }

cv::Mat DiscPsfKernel(double radius_px) {
  RequireFiniteAtLeast(radius_px, 0.0, true, "disc_radius_px");
  const int n = static_cast<int>(std::ceil(radius_px + 0.5));
  return PixelIntegratedKernel(n, [&](double x0, double x1, double y0, double y1) {
    return DiscRectangleArea(radius_px, x0, x1, y0, y1);
  });
}

cv::Mat MotionPsfKernel(double length_px, double angle_deg) {
  RequireFiniteAtLeast(length_px, 0.0, true, "motion_length_px");
  const double a = angle_deg * M_PI / 180.0;
  const cv::Point2d d(std::cos(a), std::sin(a));
  const int n = static_cast<int>(std::ceil(0.5 * length_px + 0.5));
  return PixelIntegratedKernel(n, [&](double x0, double x1, double y0, double y1) {
    return SegmentInRectangle(d, -0.5 * length_px, 0.5 * length_px, x0, x1, y0, y1);
  });
}

namespace {
cv::Mat GaussianKernel1d(double sigma_px, double radius_sigmas, int* radius) {
  *radius = std::max(1, static_cast<int>(std::ceil(radius_sigmas * sigma_px)));
  return cv::getGaussianKernel(2 * *radius + 1, sigma_px, CV_32F);
}
}  // namespace

cv::Mat PsfKernel(const ImagingOptions& o) {
  o.Validate();
  switch (o.psf) {
    case PsfKind::kDisc:
      return DiscPsfKernel(o.disc_radius_px);
    case PsfKind::kMotion:
      return MotionPsfKernel(o.motion_length_px, o.motion_angle_deg);
    case PsfKind::kGaussian:
      break;
  }
  if (o.blur_sigma_px == 0.0) return cv::Mat(1, 1, CV_32F, cv::Scalar(1.0f));
  int radius = 0;
  const cv::Mat g = GaussianKernel1d(o.blur_sigma_px, o.blur_radius_sigmas, &radius);
  return g * g.t();
}

cv::Mat BlurNearEdges(const cv::Mat& ideal, double sigma_px, double radius_sigmas, int tile_size,
                      const cv::Mat& edge_map) {
  if (ideal.type() != CV_32F) throw std::invalid_argument("BlurNearEdges: image must be CV_32F");
  if (!(sigma_px >= 0.0) || !std::isfinite(sigma_px)) {
    throw std::invalid_argument("blur sigma must be finite and >= 0");
  }
  if (tile_size < 4) throw std::invalid_argument("tile size must be >= 4");
  if (sigma_px == 0.0) return ideal.clone();
  int radius = 0;
  const cv::Mat kernel = GaussianKernel1d(sigma_px, radius_sigmas, &radius);
  return FilterTiles(ideal, edge_map, radius, tile_size, [&](const cv::Mat& window) {
    cv::Mat filtered;
    cv::sepFilter2D(window, filtered, CV_32F, kernel, kernel, cv::Point(-1, -1), 0.0,
                    cv::BORDER_CONSTANT);
    return filtered;
  });
}

cv::Mat FilterNearEdges(const cv::Mat& ideal, const cv::Mat& kernel, int tile_size,
                        const cv::Mat& edge_map) {
  if (kernel.type() != CV_32F || kernel.rows != kernel.cols || kernel.rows % 2 != 1) {
    throw std::invalid_argument("FilterNearEdges: kernel must be CV_32F, square, of odd size");
  }
  const int radius = kernel.rows / 2;
  // cv::filter2D correlates; for a point-symmetric kernel that is the convolution.
  return FilterTiles(ideal, edge_map, std::max(1, radius), tile_size, [&](const cv::Mat& window) {
    cv::Mat filtered;
    cv::filter2D(window, filtered, CV_32F, kernel, cv::Point(-1, -1), 0.0, cv::BORDER_CONSTANT);
    return filtered;
  });
}

cv::Mat ApplyPsfNearEdges(const cv::Mat& ideal, const ImagingOptions& o, const cv::Mat& edge_map) {
  o.Validate();
  if (o.psf == PsfKind::kGaussian) {
    return BlurNearEdges(ideal, o.blur_sigma_px, o.blur_radius_sigmas, o.tile_size, edge_map);
  }
  return FilterNearEdges(ideal, PsfKernel(o), o.tile_size, edge_map);
}

cv::Mat FormImage(const cv::Mat& ideal, const ImagingOptions& options, uint64_t stream,
                  const cv::Mat& edge_map) {
  options.Validate();
  const double full_scale = FullScaleDn(options.bit_depth);
  const int container = ContainerBits(options);
  const int shift = options.align == BitAlign::kLeft ? container - options.bit_depth : 0;
  const cv::Mat blurred = ApplyPsfNearEdges(ideal, options, edge_map);
  cv::Mat out(ideal.rows, ideal.cols, container == 8 ? CV_8U : CV_16U);
  const bool noisy = options.read_noise_dn > 0.0 || options.electrons_per_dn > 0.0;
  if (!noisy && container == options.bit_depth) {
    blurred.convertTo(out, out.type());  // saturating round to nearest
    return out;
  }
  const double read_var = options.read_noise_dn * options.read_noise_dn;
  const double inv_gain = options.electrons_per_dn > 0.0 ? 1.0 / options.electrons_per_dn : 0.0;
  // One row per index: each row draws from its own stream, so no row depends on another.
  ParallelFor(
      0, ideal.rows,
      [&](int y) {
        const float* in = blurred.ptr<float>(y);
        NormalStream rng(MixKeys(options.seed, stream, static_cast<uint64_t>(y)));
        for (int x = 0; x < ideal.cols; ++x) {
          double v = in[x];
          if (noisy) {
            const double sigma = inv_gain > 0.0 ? std::sqrt(read_var + std::max(0.0, v) * inv_gain)
                                                : options.read_noise_dn;
            v += sigma * rng.Next();
          }
          v = std::clamp(std::floor(v + 0.5), 0.0, full_scale);
          if (container == 8) {
            StoreValue(v, shift, out.ptr<uint8_t>(y) + x);
          } else {
            StoreValue(v, shift, out.ptr<uint16_t>(y) + x);
          }
        }
      },
      options.threads);
  return out;
}

cv::Mat BacklightRampField(int width, int height, double fraction, double angle_deg) {
  if (!std::isfinite(fraction) || !(std::abs(fraction) < 2.0)) {
    throw std::invalid_argument("backlight ramp fraction must be in (-2, 2)");
  }
  const double a = angle_deg * M_PI / 180.0, dx = std::cos(a), dy = std::sin(a);
  // Extent of the frame along the direction: the pixel centres' projections span it.
  const double cx = 0.5 * (width - 1), cy = 0.5 * (height - 1);
  const double half_extent = std::abs(dx) * cx + std::abs(dy) * cy;
  cv::Mat field(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    float* row = field.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const double s = half_extent > 0.0 ? ((x - cx) * dx + (y - cy) * dy) / half_extent : 0.0;
      row[x] = static_cast<float>(1.0 + 0.5 * fraction * s);  // s ∈ [−1, 1]: t − ½ = s/2
    }
  }
  return field;
}

cv::Mat VignettingField(int width, int height, double fraction) {
  if (!std::isfinite(fraction) || !(fraction >= 0.0 && fraction < 1.0)) {
    throw std::invalid_argument("vignetting must be in [0, 1)");
  }
  const double cx = 0.5 * (width - 1), cy = 0.5 * (height - 1);
  const double corner2 = std::max(1e-12, cx * cx + cy * cy);
  cv::Mat field(height, width, CV_32F);
  for (int y = 0; y < height; ++y) {
    float* row = field.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const double rho2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / corner2;
      row[x] = static_cast<float>(1.0 - fraction * rho2);
    }
  }
  return field;
}

}  // namespace circlemetry::synth
