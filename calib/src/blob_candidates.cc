#include "circlemetry/calib/blob_candidates.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>

#include "circlemetry/core/option_checks.h"
#include "circlemetry/core/parallel.h"

namespace circlemetry {
namespace {

struct LevelBlob {
  Eigen::Vector2d center;  // reduced-image pixels
  Eigen::Matrix2d cov;     // reduced-image px²
  double area;
  double radius() const { return std::sqrt(area / M_PI); }
};

struct BlobGroup {
  std::vector<LevelBlob> members;  // one per level, in increasing threshold order
  int last_level = -1;
};

// Offsets inside a block of `factor` source pixels that are averaged into one reduced pixel. Their
// mean is exactly (factor − 1)/2, so that the reduced pixel sits at u_full = (u_s + 0.5)·f − 0.5 as
// for a full box average. Beyond 4 only 3–4 evenly spread columns of a block are read, in two of
// its rows (RowTaps): the image is memory-bound there, and the candidates only need blobs, not the
// noise reduction of a full box.
std::vector<int> BlockTaps(int factor) {
  if (factor <= 4) {
    std::vector<int> all(factor);
    for (int i = 0; i < factor; ++i) all[i] = i;
    return all;
  }
  const int mid2 = factor - 1;  // twice the block centre
  if (factor % 2 == 1) {
    const int d = (factor + 1) / 3;
    return {mid2 / 2 - d, mid2 / 2, mid2 / 2 + d};
  }
  // Even blocks: two symmetric pairs around the half-integer centre.
  const int inner = std::max(1, factor / 6), outer = std::max(inner + 2, factor / 2 - 1);
  return {(mid2 - (2 * outer - 1)) / 2, (mid2 - (2 * inner - 1)) / 2, (mid2 + (2 * inner - 1)) / 2,
          (mid2 + (2 * outer - 1)) / 2};
}

// The rows read of each block: beyond 4, two of BlockTaps' offsets, symmetric about the centre like
// all of them. A row read costs a whole row of cache lines while the column taps within it are
// nearly free, so this halves what the reduction reads (one row in 9 of a 64-Mpx frame at 1/18);
// the 6–8 taps left per block still average the noise far below the blobs' contrast. On the
// 9216×7000 view of bench_calib_speed (4 rows before) the refined centres moved by < 2e-6 px.
std::vector<int> RowTaps(int factor) {
  const std::vector<int> t = BlockTaps(factor);
  if (factor <= 4) return t;
  if (t.size() == 4) return {t[1], t[2]};
  return {t[0], t[2]};
}

template <typename Pixel>
void SparseBoxReduce(const cv::Mat& gray, int factor, cv::Mat* out) {
  const std::vector<int> taps = BlockTaps(factor);
  const std::vector<int> row_taps = RowTaps(factor);
  const int n = taps.size();
  const int rows = gray.rows / factor, cols = gray.cols / factor;
  out->create(rows, cols, CV_32F);
  const float inv = 1.0f / (n * row_taps.size());
  // Rows in bands of 16: one pool index per band keeps the hand-out cost below the work.
  constexpr int kBand = 16;
  // Integer sums (at most 16 taps of 16 bits) are exact and need no conversion per tap.
  ParallelFor(0, (rows + kBand - 1) / kBand, [&](int band) {
    std::vector<int32_t> acc(cols);
    for (int y = band * kBand; y < std::min(rows, (band + 1) * kBand); ++y) {
      std::fill(acc.begin(), acc.end(), 0);
      for (int ty : row_taps) {
        const Pixel* src = gray.ptr<Pixel>(y * factor + ty);
        if (n == 4) {  // the usual case (even factors, and 4): taps held in registers
          const int t0 = taps[0], t1 = taps[1], t2 = taps[2], t3 = taps[3];
          for (int x = 0; x < cols; ++x) {
            const Pixel* block = src + x * factor;
            acc[x] += int32_t(block[t0]) + block[t1] + block[t2] + block[t3];
          }
          continue;
        }
        for (int x = 0; x < cols; ++x) {
          const Pixel* block = src + x * factor;
          int32_t sum = 0;
          for (int tx : taps) sum += block[tx];
          acc[x] += sum;
        }
      }
      float* dst = out->ptr<float>(y);
      for (int x = 0; x < cols; ++x) dst[x] = float(acc[x]) * inv;
    }
  });
}

cv::Mat ReducedEightBit(const cv::Mat& gray, int factor) {
  if (factor <= 1) {
    if (gray.depth() == CV_8U) return gray;
    cv::Mat eight;
    cv::normalize(gray, eight, 0, 255, cv::NORM_MINMAX, CV_8U);
    return eight;
  }
  // Partial blocks at the right and bottom edges are dropped: every reduced pixel is a whole block.
  cv::Mat reduced;
  if (gray.depth() == CV_8U)
    SparseBoxReduce<uint8_t>(gray, factor, &reduced);
  else
    SparseBoxReduce<uint16_t>(gray, factor, &reduced);
  cv::Mat eight;
  if (gray.depth() == CV_8U)
    reduced.convertTo(eight, CV_8U);
  else
    cv::normalize(reduced, eight, 0, 255, cv::NORM_MINMAX, CV_8U);
  return eight;
}

// Intensity below which a fraction `p` of the pixels lie.
int Percentile(const std::array<int, 256>& hist, long long total, double p) {
  long long acc = 0;
  for (int v = 0; v < 256; ++v) {
    acc += hist[v];
    if (acc >= p * total) return v;
  }
  return 255;
}

void BlobsAtLevel(const cv::Mat& bright, int level, const BlobCandidateOptions& opt,
                  std::vector<LevelBlob>* out) {
  cv::Mat binary, labels, stats, centroids;
  cv::threshold(bright, binary, level, 255, cv::THRESH_BINARY);
  const int n = cv::connectedComponentsWithStats(binary, labels, stats, centroids, 8, CV_32S);
  const double max_area = opt.max_area_fraction * bright.total();
  for (int l = 1; l < n; ++l) {
    const int x0 = stats.at<int>(l, cv::CC_STAT_LEFT), y0 = stats.at<int>(l, cv::CC_STAT_TOP);
    const int w = stats.at<int>(l, cv::CC_STAT_WIDTH), h = stats.at<int>(l, cv::CC_STAT_HEIGHT);
    const int area = stats.at<int>(l, cv::CC_STAT_AREA);
    if (area < opt.min_area_coarse_px || area > max_area) continue;
    if (x0 == 0 || y0 == 0 || x0 + w == bright.cols || y0 + h == bright.rows) continue;  // cut off
    if (area < 0.3 * w * h) continue;  // far from a filled ellipse: skip the moment pass
    double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
    for (int y = 0; y < h; ++y) {
      const int* row = labels.ptr<int>(y0 + y) + x0;
      for (int x = 0; x < w; ++x) {
        if (row[x] != l) continue;
        sx += x;
        sy += y;
        sxx += double(x) * x;
        sxy += double(x) * y;
        syy += double(y) * y;
      }
    }
    const double mx = sx / area, my = sy / area;
    Eigen::Matrix2d cov;
    // + 1/12: each pixel is a unit square, not a point.
    cov << sxx / area - mx * mx + 1.0 / 12, sxy / area - mx * my, sxy / area - mx * my,
        syy / area - my * my + 1.0 / 12;
    const double det = cov.determinant();
    if (!(det > 0)) continue;
    const double ratio = area / (4 * M_PI * std::sqrt(det));
    if (ratio < opt.min_ellipse_area_ratio || ratio > opt.max_ellipse_area_ratio) continue;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
    if (eig.eigenvalues()(1) > opt.max_axis_ratio * opt.max_axis_ratio * eig.eigenvalues()(0)) {
      continue;
    }
    out->push_back({Eigen::Vector2d(x0 + mx, y0 + my), cov, double(area)});
  }
}

}  // namespace

double BlobCandidate::semi_major() const {
  return 2.0 *
         std::sqrt(Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(covariance).eigenvalues()(1));
}
double BlobCandidate::semi_minor() const {
  return 2.0 *
         std::sqrt(std::max(
             0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(covariance).eigenvalues()(0)));
}
double BlobCandidate::angle_rad() const {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(covariance);
  const Eigen::Vector2d v = eig.eigenvectors().col(1);
  double a = std::atan2(v.y(), v.x());
  if (a <= -M_PI / 2) a += M_PI;
  if (a > M_PI / 2) a -= M_PI;
  return a;
}

std::vector<BlobCandidate> FindBlobCandidates(const cv::Mat& gray, Polarity polarity,
                                              const BlobCandidateOptions& opt,
                                              BlobCandidateStats* stats) {
  opt.Validate();
  CV_Assert(gray.type() == CV_8UC1 || gray.type() == CV_16UC1);
  const int long_side = std::max(gray.cols, gray.rows);
  const int factor = opt.downscale > 0
                         ? opt.downscale
                         : std::max(1, long_side / std::max(1, opt.coarse_target_size));
  cv::Mat bright = ReducedEightBit(gray, factor);
  if (polarity == Polarity::kDarkOnLight) {  // objects bright from here on
    cv::Mat inverted;                        // a new buffer: `bright` may share the caller's pixels
    cv::bitwise_not(bright, inverted);
    bright = inverted;
  }

  std::array<int, 256> hist{};
  for (int y = 0; y < bright.rows; ++y) {
    const uint8_t* row = bright.ptr<uint8_t>(y);
    for (int x = 0; x < bright.cols; ++x) ++hist[row[x]];
  }
  const int lo = Percentile(hist, bright.total(), 0.02);
  const int hi = Percentile(hist, bright.total(), 0.98);

  const int num_levels = std::max(1, opt.num_threshold_levels);
  std::vector<BlobGroup> groups;
  int max_per_level = 0;
  // The levels are independent (most of the cost: one labelling each), so they run in parallel;
  // grouping across levels below is sequential.
  std::vector<std::vector<LevelBlob>> level_blobs(num_levels);
  ParallelFor(0, num_levels, [&](int k) {
    const int level = lo + int(std::lround((hi - lo) * (k + 0.5) / num_levels));
    BlobsAtLevel(bright, level, opt, &level_blobs[k]);
  });
  for (int k = 0; k < num_levels; ++k) {
    const std::vector<LevelBlob>& blobs = level_blobs[k];
    max_per_level = std::max<int>(max_per_level, blobs.size());
    // Groups stay sorted by x so that matching is a short window scan.
    std::sort(groups.begin(), groups.end(), [](const BlobGroup& a, const BlobGroup& b) {
      return a.members.back().center.x() < b.members.back().center.x();
    });
    std::vector<BlobGroup> fresh;
    for (const LevelBlob& blob : blobs) {
      const double r = blob.radius();
      auto it = std::lower_bound(
          groups.begin(), groups.end(), blob.center.x() - 2 * r,
          [](const BlobGroup& g, double x) { return g.members.back().center.x() < x; });
      BlobGroup* match = nullptr;
      for (; it != groups.end() && it->members.back().center.x() < blob.center.x() + 2 * r; ++it) {
        const LevelBlob& last = it->members.back();
        const double tol = 0.5 * std::min(r, last.radius());
        if (it->last_level == k || (last.center - blob.center).norm() > tol) continue;
        if (blob.area > 4 * last.area || last.area > 4 * blob.area) continue;
        match = &*it;
        break;
      }
      if (match) {
        match->members.push_back(blob);
        match->last_level = k;
      } else {
        fresh.push_back({{blob}, k});
      }
    }
    groups.insert(groups.end(), fresh.begin(), fresh.end());
  }

  std::vector<BlobCandidate> out;
  const int min_rep = std::min(std::max(1, opt.min_repeatability), num_levels);
  for (const BlobGroup& g : groups) {
    if (int(g.members.size()) < min_rep) continue;
    // The middle member: its boundary is nearest the half-contrast level.
    const LevelBlob& m = g.members[g.members.size() / 2];
    BlobCandidate c;
    c.center = (m.center.array() + 0.5) * factor - 0.5;
    c.covariance = m.cov * double(factor) * factor;
    c.area_px = m.area * factor * factor;
    c.num_levels = g.members.size();
    out.push_back(c);
  }
  if (stats) {
    stats->downscale = factor;
    stats->blobs_per_level_max = max_per_level;
    stats->groups = groups.size();
  }
  return out;
}

void BlobCandidateOptions::Validate() const {
  const OptionChecks check("blob candidate options");
  check.IntWithin(downscale, 0, 64, "downscale");
  check.IntWithin(coarse_target_size, 16, 100000, "coarse_target_size");
  check.IntWithin(num_threshold_levels, 1, 255, "num_threshold_levels");
  check.IntWithin(min_repeatability, 1, num_threshold_levels, "min_repeatability");
  check.Positive(min_area_coarse_px, "min_area_coarse_px");
  check.Within(max_area_fraction, 0.0, 1.0, "max_area_fraction");
  check.Positive(min_ellipse_area_ratio, "min_ellipse_area_ratio");
  check.Within(max_ellipse_area_ratio, min_ellipse_area_ratio, 1e3, "max_ellipse_area_ratio");
  check.Within(max_axis_ratio, 1.0, 1e3, "max_axis_ratio");
}

}  // namespace circlemetry
